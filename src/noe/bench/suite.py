"""``run``: every figure of ``noe bench``, measured one after the other, as one JSON-ready dict."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from noe.bench import peers as peer_bench
from noe.bench.campaign import run_campaign_bench
from noe.bench.flight import DEFAULT_SCENARIO, THESIS_BASIS_MPC_S, THESIS_STANDARD_MPC_S, fly, prepare, replay
from noe.bench.machine import load_average, machine_name
from noe.bench.sensing import run_sensing
from noe.bench.world import run_world
from noe.control.qp import installed_solvers
from noe.text import plural


def _ratio(a, b):
    return a / b if a and b else None


def run(scenario: Path = DEFAULT_SCENARIO, quick: bool = False, seconds: float | None = None,
        standard_seconds: float | None = None, peers: bool = True, progress=None,
        world_seconds: float | None = None) -> dict:
    """All figures (see ``noe.bench``).  ``seconds`` / ``standard_seconds``: simulated time of the
    basis-function and standard MPC flights (default 120 s / 30 s, quick 4 s / 1 s); ``world_seconds``:
    of the calm and ``moderate`` flights of the world's cost (``noe.bench.world``; default 60 s, quick
    2 s); ``progress``: called with a short message before each stage."""
    say = progress or (lambda msg: None)
    seconds = seconds or (4.0 if quick else 120.0)
    standard_seconds = standard_seconds or (1.0 if quick else 30.0)
    world_seconds = world_seconds or (2.0 if quick else 60.0)
    load_before = load_average()
    prepared = prepare(scenario)
    say("compiling / warming up")
    fly(prepared, "basis", seconds=1.0)  # numba compile or cache load, BLAS warm-up; not timed
    say(f"basis-function MPC, {seconds:g} s")
    basis = fly(prepared, "basis", seconds=seconds, record_qps=40 if quick else 200)
    say(f"basis-function MPC in the thesis' open-loop form, {seconds:g} s")
    basis_open = fly(prepared, "basis", seconds=seconds, form="thesis")
    say(f"standard MPC, {standard_seconds:g} s")
    standard = fly(prepared, "standard", seconds=standard_seconds, record_qps=3 if quick else 40)
    multistage = None
    if importlib.util.find_spec("piqp") is not None:
        say(f"standard MPC in multistage form, {standard_seconds:g} s")
        multistage = fly(prepared, "multistage", seconds=standard_seconds)
    say("reference (pure-Python) prediction")
    ref_s = min(seconds, 2.0 if quick else 20.0)
    basis_ref = fly(prepared, "basis", prediction="reference", seconds=ref_s)
    standard_ref = fly(prepared, "standard", prediction="reference",
                       seconds=min(standard_seconds, 0.5 if quick else 5.0))

    world = run_world(prepared, seconds=world_seconds, progress=say)
    sensing = run_sensing(seconds=2.0 if quick else 60.0, progress=say)

    solvers = {}
    for form, flight in (("basis", basis), ("standard", standard)):
        problems = flight.controller.inner.solver.problems
        say(f"solver table, {form} form ({plural(len(problems), 'recorded QP')})")
        names = installed_solvers()
        if quick and form == "standard":  # OSQP / ProxQP take seconds per 804-variable QP
            names = [n for n in names if n in ("daqp", "piqp")]
        solvers[form] = [replay(problems, name, budget_s=0.5 if quick else 20.0) for name in names]

    peer_figs = {}
    if peers:
        say("peers")
        peer_figs = peer_bench.run_peers(prepared, quick=quick, progress=say)

    thesis_b, thesis_s = THESIS_BASIS_MPC_S * 1e3, THESIS_STANDARD_MPC_S * 1e3
    std = multistage or standard
    fig = {
        "machine": machine_name(),
        "load_average_1min": {"before": load_before, "after": load_average()},
        "scenario": str(scenario),
        "basis": prepared.mpc.basis.label(),
        "quick": quick,
        "basis_mpc_iteration_ms": basis.iteration_ms,
        "basis_mpc_qp_ms": basis.qp_ms,
        "basis_mpc_form": prepared.mpc.inner_loop,
        # The same flight with the thesis' open-loop prediction, measured in this run.
        "basis_open_loop_iteration_ms": basis_open.iteration_ms,
        "basis_over_open_loop_iteration": _ratio(basis.iteration_ms["median"], basis_open.iteration_ms["median"]),
        # The standard MPC's problem (804 controls): solved in multistage form where PIQP is
        # installed (same solution, tests/perf/test_multistage.py), else the condensed form.
        "standard_mpc_iteration_ms": std.iteration_ms,
        "standard_mpc_qp_ms": std.qp_ms,
        "standard_mpc_form": "multistage/piqp-sparse" if multistage else "condensed/daqp",
        "standard_mpc_condensed_iteration_ms": standard.iteration_ms,
        "standard_mpc_condensed_qp_ms": standard.qp_ms,
        "thesis_basis_mpc_ms": thesis_b,
        "thesis_standard_mpc_ms": thesis_s,
        "thesis_over_ours": {
            "basis_iteration": _ratio(thesis_b, basis.iteration_ms["median"]),
            "basis_qp": _ratio(thesis_b, basis.qp_ms["median"]),
            "standard_iteration": _ratio(thesis_s, std.iteration_ms["median"]),
            "standard_qp": _ratio(thesis_s, std.qp_ms["median"]),
            "standard_condensed_iteration": _ratio(thesis_s, standard.iteration_ms["median"]),
            "standard_condensed_qp": _ratio(thesis_s, standard.qp_ms["median"]),
        },
        "sim_realtime_factor": basis.sim_time_s / basis.wall_s,
        "sim_realtime_factor_standard": std.sim_time_s / std.wall_s,
        "flights": {f.label: f.to_dict() for f in (basis, basis_open, standard, multistage, basis_ref, standard_ref)
                    if f},
        "compiled_over_reference_prediction": {
            "basis": _ratio(basis_ref.profile_ms["prediction"]["median"], basis.profile_ms["prediction"]["median"]),
            "standard": _ratio(standard_ref.profile_ms["prediction"]["median"],
                               standard.profile_ms["prediction"]["median"]),
        },
        "solvers": solvers,
        "peers": peer_figs,
        # The cost of the world (issue 12): truth plant and navigation per control step, and the closed
        # loop with the moderate preset beside the calm one and the >= 50x real-time target.
        "world": world,
        # The cost of sensing the terrain (issue 13): the LIDAR's cast and the fused map in the MPC update.
        "sensing": sensing,
        "campaign": run_campaign_bench(quick=quick, progress=say),  # issue 15: per-core and Dask 2-vs-1 throughput
    }
    for peer in peer_figs.values():  # against our iteration on the same (peer-length) flight
        med = (peer.get("iteration_ms") or {}).get("median")
        ours = (peer.get("ours_iteration_ms") or basis.iteration_ms)["median"]
        peer["peer_over_ours_iteration"] = _ratio(med, ours)
    return fig
