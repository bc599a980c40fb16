"""The cost of sensing the terrain (issue 13): the LIDAR's ray cast and the fused map in the MPC update.

Two flights of the benchmark's run, one after the other, down Mt. Adams' south flank (the embedded DTED0,
the route of ``scenarios/mt_adams.toml``) for ``seconds`` of flight:

* **map-only**: the map is the terrain, no LIDAR — the MPC update with nothing to sense;
* **sensed**: the truth is the map + the ``dted0`` error field (seed ``seed``), the LIDAR scans it at 10 Hz
  and every MPC update (2 Hz) first fuses the five scans since the last one into the fused map the
  reference, the speed adaptation and the MPC plan on (``noe fly --map-error dted0 --lidar``).

Medians (ms) from the sensed flight's ``summary["truth"]``: one simulated scan's cast; an update's fusion
(its scans, the spreading); the whole update on board (fusion + reference + MPC
iteration) against the issue's budget :data:`UPDATE_BUDGET_MS`; and that with the period's five casts (the
sensor's own work, simulated on the same core here).  The MPC iteration of both flights is given beside.
"""

from __future__ import annotations

import copy

from noe.studies.common import md_table

SENSING_ROUTE = ([46.1934, -121.4974], [46.1610, -121.4974])
"""Start and goal (lat, lon deg) of the flights: ``scenarios/mt_adams.toml``'s 3.6 km down the south flank."""
SENSING_SPEED_KTS = 20.0
SENSING_SEED = 1
UPDATE_BUDGET_MS = 5.0
"""Issue 13: the whole MPC update with the LIDAR on, median ≤ 5 ms on this machine."""


def _doc(seconds: float, speed_kts: float, seed: int) -> dict:
    return {"terrain": {"dem": ["embedded:mt_adams"]},
            "route": {"start": SENSING_ROUTE[0], "goal": SENSING_ROUTE[1], "speed_kts": speed_kts},
            "sim": {"time_limit_s": seconds}, "world": {"seed": seed}}


def run_sensing(seconds: float = 60.0, speed_kts: float = SENSING_SPEED_KTS, seed: int = SENSING_SEED,
                progress=None) -> dict:
    """The figures of the module docstring, after a 1 s sensed flight that compiles or loads the kernels."""
    from noe.mission import fly, prepare_flight
    from noe.scenario import scenario_from_dict

    say = progress or (lambda msg: None)
    plain_doc = _doc(seconds, speed_kts, seed)
    sensed_doc = copy.deepcopy(plain_doc)
    sensed_doc["terrain"].update({"map_error": "dted0", "lidar": True})
    warm = copy.deepcopy(sensed_doc)
    warm["sim"]["time_limit_s"] = 1.0
    fly(prepare_flight(scenario_from_dict(warm, name="bench-sensing-warm-up")))
    say(f"sensing: map-only flight, {seconds:g} s")
    plain = fly(prepare_flight(scenario_from_dict(plain_doc, name="bench-map-only")))
    say(f"sensing: dted0 map error + LIDAR + fused map, {seconds:g} s")
    sensed = fly(prepare_flight(scenario_from_dict(sensed_doc, name="bench-sensed")))
    t = sensed.summary["truth"]
    return {
        "seconds": seconds, "speed_kts": speed_kts, "seed": seed, "map_error": "dted0",
        "map_only_status": plain.status.value, "sensed_status": sensed.status.value,
        "map_only_mpc_iteration_ms": plain.summary["mpc_iteration_ms"],
        "sensed_mpc_iteration_ms": sensed.summary["mpc_iteration_ms"],
        "cast_ms_median": t["lidar_scan_ms_median"], "fusion_ms_median": t["fusion_ms_median"],
        "update_ms_median": t["update_ms_median"], "update_with_cast_ms_median": t["update_with_cast_ms_median"],
        "lidar_scans": t["lidar_scans"], "budget_ms": UPDATE_BUDGET_MS,
    }


def _sensing_rows(s: dict) -> list[tuple[str, float | None]]:
    return [("one scan's ray cast (simulated sensor)", s["cast_ms_median"]),
            ("fusion: the update's scans + spreading", s["fusion_ms_median"]),
            ("MPC iteration, sensed flight", s["sensed_mpc_iteration_ms"]["median"]),
            ("MPC iteration, map-only flight", s["map_only_mpc_iteration_ms"]["median"]),
            ("whole update on board (fusion + reference + MPC)", s["update_ms_median"]),
            ("  + the period's casts", s["update_with_cast_ms_median"])]


def _budget(s: dict) -> str:
    """The issue's budget against the update on board and against it with the period's casts (the issue counts
    the ray casting in)."""
    b = s["budget_ms"]

    def verdict(u):
        return "met" if u <= b else f"not met, {u / b:.2f}x over"

    return (f"budget {b:g} ms: on board {verdict(s['update_ms_median'])}; with the casts "
            f"{verdict(s['update_with_cast_ms_median'])}")


def sensing_lines(s: dict) -> list[str]:
    """The cost of sensing the terrain (``noe.bench.sensing``) as text lines."""
    out = [f"the cost of sensing the terrain (Mt. Adams, {s['map_error']} map error + LIDAR, {s['speed_kts']:g} kts, "
           f"{s['seconds']:g} s; {s['sensed_status']} / map-only {s['map_only_status']}), median ms:"]
    out += [f"  {label:52s}{v:10.3f}" if v is not None else f"  {label:52s}{'-':>10s}" for label, v in _sensing_rows(s)]
    return out + [f"  {_budget(s)}"]


def sensing_markdown(s: dict) -> list[str]:
    """The cost of sensing the terrain as the README's paragraph and table (markdown lines)."""
    rows = [[label.strip(), "–" if v is None else f"{v:.2f}"] for label, v in _sensing_rows(s)]
    return [f"The cost of sensing the terrain (issue 13; Mt. Adams, `{s['map_error']}` map error, LIDAR and fused "
            f"map, {s['speed_kts']:g} kts, {s['seconds']:g} s of flight), median per MPC update:", "",
            md_table(["", "median ms"], rows, align="lr"), "",
            f"The whole update on board against the issue's {_budget(s)}."]


def main(argv=None) -> int:
    """``python -m noe.bench.sensing [--seconds S]``: the sensing section alone, as text (``--json``: the figures)."""
    import argparse
    import json
    import sys

    from noe.bench.machine import load_average, machine_name

    ap = argparse.ArgumentParser(prog="python -m noe.bench.sensing", description=main.__doc__)
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated s of each flight [60]")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = ap.parse_args(argv)
    before = load_average()
    s = run_sensing(seconds=args.seconds, progress=lambda msg: print(msg, file=sys.stderr))
    if args.json:
        print(json.dumps({"machine": machine_name(), "load_average_1min": {"before": before, "after": load_average()},
                          "sensing": s}, indent=1, default=float))
    else:
        print(f"machine: {machine_name()}; load average {before} → {load_average()}")
        print("\n".join(sensing_lines(s)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
