"""The cost of sensing in ``noe bench`` (noe.bench.sensing): on a short flight the section reports the
sensed flight's medians in the order the update is built from them, and its lines name the budget.
No timing is asserted: only the invariants of the bookkeeping."""

from __future__ import annotations

import math

from noe.bench.sensing import UPDATE_BUDGET_MS, run_sensing, sensing_lines, sensing_markdown


def test_sensing_section_keeps_its_bookkeeping():
    s = run_sensing(seconds=2.0)
    assert s["sensed_status"] == s["map_only_status"] == "time_limit"  # both flew the whole 2 s
    for key in ("cast_ms_median", "fusion_ms_median", "update_ms_median", "update_with_cast_ms_median"):
        assert math.isfinite(s[key]) and s[key] > 0.0, key
    # Per update: on board = fusion + reference + MPC, + casts ≥ 0; medians keep an element-wise order.
    assert s["update_ms_median"] >= s["fusion_ms_median"]
    assert s["update_with_cast_ms_median"] >= s["update_ms_median"]
    assert s["lidar_scans"] >= 2.0 / 0.1 - 4  # 10 Hz, less the scans after the last update
    assert s["budget_ms"] == UPDATE_BUDGET_MS == 5.0
    text = "\n".join(sensing_lines(s))
    assert "budget 5 ms" in text and "whole update on board" in text
    md = "\n".join(sensing_markdown(s))
    assert "| whole update on board (fusion + reference + MPC) |" in md and "budget 5 ms" in md
