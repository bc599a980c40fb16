"""The world the controller flies in, as distinct from the model it predicts with.

:class:`TruthPlant` (``noe.world.truth``) is a plant with the same
``step(x, u) -> x_next`` interface as :class:`noe.sim.plant.HelicopterPlant`
whose vehicle differs from the MPC's: other parameters (e.g. the mass), a
steady wind and first-order actuator lags.
"""

from noe.world.truth import TruthPlant, mass_scaled

__all__ = ["TruthPlant", "mass_scaled"]
