"""MPC iteration and QP time on the Mt. Adams flight, beside the thesis' figure.

    python -m benchmarks.flight_bench [--scenario FILE] [--seconds S] [--json]

Flies the scenario (default scenarios/mt_adams.toml, 10 kts, 5 Laguerre
functions) for S seconds of simulated time twice in this process:

- ``warm``: the default DAQP adapter, its workspace reused and warm-started
  from the previous working set;
- ``cold``: the same flight with a fresh DAQP workspace every update (the
  baseline measured in the same run).

It prints median / p95 / max of the whole MPC iteration and of the QP alone,
the thesis' 0.0812 s per iteration (optimizer time, 5 Laguerre bases, SQOPT,
Pentium 4 2.2 GHz) and the ratio thesis / ours, plus the closed-loop speed as
a multiple of real time.  Not a timed test: the figures depend on the machine.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from noe.bench.flight import DEFAULT_SCENARIO, THESIS_BASIS_MPC_S
from noe.bench.machine import machine_name
from noe.control.qp import make_solver
from noe.mission import prepare_flight
from noe.scenario import load_scenario
from noe.sim import run_closed_loop
from noe.sim.metrics import stats
from noe.text import plural


def fly_timed(prepared, seconds: float, warm_start: bool) -> dict:
    """One flight limited to ``seconds`` of sim time; timing stats in ms and the real-time factor."""
    solver = make_solver("daqp", warm_start=warm_start)
    wall = time.perf_counter()
    result = run_closed_loop(prepared.terrain, prepared.route, prepared.mpc, prepared.params,
                             solver=solver, time_limit_s=seconds)
    wall = time.perf_counter() - wall
    return {
        "status": result.status.value,
        "updates": int(len(result.mpc["t"])),
        "iteration_ms": stats(result.mpc["iteration_ms"]),
        "qp_ms": stats(result.mpc["qp_ms"]),
        "qp_iterations": stats(result.mpc["qp_iterations"]),
        "sim_time_s": float(result.t[-1]),
        "wall_s": wall,
        "realtime_factor": float(result.t[-1]) / wall,
        "agl_error_mean_abs_m": result.summary["agl_error_mean_abs_m"],
    }


def run(scenario_path: Path = DEFAULT_SCENARIO, seconds: float = 120.0) -> dict:
    """Both runs and the ratios, as one JSON-ready dict."""
    prepared = prepare_flight(load_scenario(scenario_path))
    fly_timed(prepared, 1.0, warm_start=True)  # numba compile / cache load, BLAS warm-up: not timed
    warm = fly_timed(prepared, seconds, warm_start=True)
    cold = fly_timed(prepared, seconds, warm_start=False)
    thesis_ms = THESIS_BASIS_MPC_S * 1e3
    return {
        "machine": machine_name(),
        "scenario": str(scenario_path),
        "basis": prepared.mpc.basis.label(),
        "warm": warm,
        "cold": cold,
        "thesis_iteration_ms": thesis_ms,
        "thesis_over_ours_iteration": thesis_ms / warm["iteration_ms"]["median"],
        "thesis_over_ours_qp": thesis_ms / warm["qp_ms"]["median"],
        "cold_over_warm_qp": cold["qp_ms"]["median"] / warm["qp_ms"]["median"],
    }


def report(fig: dict) -> str:
    """Human-readable table of ``run``'s figures."""
    lines = [f"flight benchmark — {fig['scenario']} ({fig['basis']}), {fig['machine']}",
             f"{'':28s}{'median':>10s}{'p95':>10s}{'max':>10s}   (ms)"]
    for label in ("warm", "cold"):
        for key in ("iteration_ms", "qp_ms"):
            st = fig[label][key]
            lines.append(f"{label + ' ' + key:28s}{st['median']:10.3f}{st['p95']:10.3f}{st['max']:10.3f}")
    w = fig["warm"]
    lines += [
        f"thesis (SQOPT, P4 2.2 GHz)  {fig['thesis_iteration_ms']:10.1f} ms per iteration (optimizer only)",
        f"ratio thesis / noe: {fig['thesis_over_ours_qp']:.0f}x on the QP, "
        f"{fig['thesis_over_ours_iteration']:.1f}x on the whole iteration (rollout + linearisation + QP)",
        f"cold / warm QP (same run): {fig['cold_over_warm_qp']:.2f}x",
        f"closed loop: {w['sim_time_s']:.0f} s simulated in {w['wall_s']:.1f} s = "
        f"{w['realtime_factor']:.1f}x real time ({plural(w['updates'], 'update')}, status {w['status']})",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", type=Path, default=DEFAULT_SCENARIO)
    parser.add_argument("--seconds", type=float, default=120.0, help="simulated seconds per run")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    args = parser.parse_args()
    fig = run(args.scenario, args.seconds)
    print(json.dumps(fig, indent=2) if args.json else report(fig))


if __name__ == "__main__":
    main()
