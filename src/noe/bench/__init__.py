"""The benchmark library behind ``noe bench``: MPC iteration, QP and closed-loop speed on the
Mt. Adams flight, beside the thesis and nonlinear-MPC peers.

Everything is measured in one process, one after the other (never in
parallel), so the ratios compare like with like on whatever machine and load
this runs:

* basis-function MPC (5 Laguerre functions, 20 weights) and standard MPC
  (804 weights) flying the Mt. Adams 10 kts scenario: median / p95 / max of
  the whole update (rollout + linearisation + condensing + rows + QP +
  bookkeeping) and of the QP alone, each beside the thesis' figure (Table 4-2:
  3.438 s and 0.0812 s per iteration, optimizer time only, SQOPT / Matlab on
  a 2.2 GHz Pentium 4) and as thesis / ours;
* the profile of one update by stage (``noe.control.mpc.PROFILE_STAGES``),
  for the compiled prediction and for the pure-Python reference;
* closed-loop speed: simulated seconds per wall second;
* the cost of the world (``noe.bench.world``): the truth plant with the
  ``moderate`` atmosphere and drawn vehicle against the model's plant, and the
  navigation (sensors + error-state KF), per control step; the closed loop's
  real-time factor with ``[world] preset = "moderate"`` beside the calm one
  and the issue's target (≥ 50×);
* the cost of sensing the terrain (``noe.bench.sensing``): a Mt. Adams flight
  with the ``dted0`` map error, the LIDAR and the fused map beside the same
  route map-only — the scan's cast, the update's fusion, the whole update on
  board and with the casts, against the issue's 5 ms budget;
* every installed QP solver on the same recorded QP sequence of both forms;
* peers (optional, ``pip install 'noe[peers]'``): nonlinear MPCs of the same
  helicopter, cost, horizon and constraints built with do-mpc and with CasADi
  (``noe.bench.peers``); the report says which could not run and why.

Modules, each importing only those above it:

    noe.bench.machine   where it runs: CPU, load, stdout / native-output redirection
    noe.bench.flight    the thesis' figures, one timed flight, recorded QPs and their replay
    noe.bench.peers     the do-mpc and CasADi nonlinear MPC peers
    noe.bench.world     the cost of the world: truth plant, navigation, closed loop with ``moderate``
    noe.bench.sensing   the cost of sensing the terrain: LIDAR cast, fusion, the whole update
    noe.bench.suite     ``run``: every figure, as one JSON-ready dict
    noe.bench.report    ``report`` (text) and ``markdown`` (the README's Performance tables)

``noe.cli.bench`` is the command around them.  Timings are never asserted in
tests; ``noe bench --quick`` is a smoke run of seconds.
"""

from noe.bench.flight import DEFAULT_SCENARIO, THESIS_BASIS_MPC_S, THESIS_STANDARD_MPC_S
from noe.bench.report import markdown, report
from noe.bench.suite import run

__all__ = ["DEFAULT_SCENARIO", "THESIS_BASIS_MPC_S", "THESIS_STANDARD_MPC_S", "markdown", "report", "run"]
