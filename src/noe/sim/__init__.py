"""Closed-loop simulation: composes terrain, plant, reference and controller."""

from noe.sim.closed_loop import (
    ENTRY_FORMS,
    PLANT_STARTS,
    Route,
    default_time_limit,
    initial_state,
    path_start,
    run_closed_loop,
)
from noe.sim.plant import HelicopterPlant
from noe.sim.result import RunResult
from noe.sim.status import RunStatus

__all__ = ["ENTRY_FORMS", "PLANT_STARTS", "Route", "default_time_limit", "initial_state", "path_start",
           "run_closed_loop", "HelicopterPlant", "RunResult", "RunStatus"]
