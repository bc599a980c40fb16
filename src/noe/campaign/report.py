"""The campaign's markdown report from its table (``flights.parquet``).

- Rates per class of every varied setting: success (reached the goal) and collision (ground or
  obstacle), each with its Wilson 95 % score interval (:func:`wilson_interval`).
- Distributions (quantiles) of AGL error, clearance, cross-track error and MPC update time over the
  flights that flew (not ``error`` / ``timeout``).
- Every flight that did not reach its goal, with the one command that reproduces it.
- Controller variants on the same cases (flights that differ only in the variant), paired.
"""

from __future__ import annotations

import json
import math
import shlex
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

Z95 = 1.959963984540054
"""Standard normal quantile of 0.975."""
QUANTILES = (0.05, 0.5, 0.95, 1.0)
DISTRIBUTIONS = (("agl_error_max_abs_m", "AGL error, largest magnitude", "m"),
                 ("agl_error_mean_abs_m", "AGL error, mean magnitude", "m"),
                 ("min_clearance_m", "least clearance", "m"),
                 ("cross_track_error_max_abs_m", "cross-track error, largest magnitude", "m"),
                 ("update_ms_p95", "MPC update time, p95 of the flight", "ms"),
                 ("update_ms_max", "MPC update time, max of the flight", "ms"))
PAIRED = (("agl_error_max_abs_m", "AGL error max (m)"), ("min_clearance_m", "least clearance (m)"),
          ("cross_track_error_max_abs_m", "cross-track max (m)"), ("update_ms_p95", "update p95 (ms)"))
SLOWEST_N = 10
"""Flights listed in the report's slowest-updates table."""
MAX_CLASS_LEVELS = 12
"""A numeric setting with more distinct values than this is binned into 4 equal-width bins."""


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a proportion k/n (two-sided, z = 1.96 for 95 %).

    With p = k/n:  centre = (p + z²/2n) / (1 + z²/n),
                   half   = z / (1 + z²/n) · √(p(1 − p)/n + z²/4n²);
    the interval is [centre − half, centre + half] (within [0, 1]; (0, 1) for n = 0).
    """
    if n <= 0:
        return 0.0, 1.0
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def _rate(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} = {100 * k / n:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]" if n else "–"


def _classes(rows: list[dict], col: str) -> list[tuple[str, list[dict]]]:
    """(label, rows) per class of ``col``: its values, or 4 bins of a many-valued number."""
    values = [r[col] for r in rows]
    distinct = sorted({v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))},
                      key=lambda v: (isinstance(v, str), v))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in distinct)
    if numeric and len(distinct) > MAX_CLASS_LEVELS:
        edges = np.linspace(min(distinct), max(distinct), 5)
        out = []
        for j in range(4):
            lo, hi = edges[j], edges[j + 1]
            inside = [r for r in rows if r[col] is not None and (lo <= r[col] < hi or (j == 3 and r[col] == hi))]
            out.append((f"[{lo:.4g}, {hi:.4g}{']' if j == 3 else ')'}", inside))
        return out
    groups = defaultdict(list)
    for r in rows:
        groups[r[col]].append(r)
    return [(str(v) if v != "" else "(none)", groups[v]) for v in distinct] + (
        [("(none)", groups[None])] if None in groups else [])


def _quantiles(values) -> list[str]:
    v = np.asarray([x for x in values if x is not None], dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return ["–"] * len(QUANTILES)
    return [f"{q:.3g}" for q in np.quantile(v, QUANTILES)]


def read_table(table_path: str | Path) -> tuple[dict, list[dict]]:
    """(schema metadata as str → str, rows as dicts) of a campaign table."""
    table = pq.read_table(table_path)
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    return meta, table.to_pylist()


def class_rates(rows: list[dict], col: str) -> list[tuple[str, int, int, int]]:
    """(class label, flights, reached, collided) per class of ``col`` (:func:`_classes`)."""
    return [(label, len(g), sum(bool(r["ok"]) for r in g), sum(bool(r["collision"]) for r in g))
            for label, g in _classes(rows, col)]


def flew(rows: list[dict]) -> list[dict]:
    """The rows of flights that flew (not ``error`` / ``timeout``): the distributions are over these."""
    return [r for r in rows if r["status"] not in ("error", "timeout")]


def slowest(rows: list[dict], n: int = SLOWEST_N) -> list[dict]:
    """The ``n`` flights with the largest MPC update time (``update_ms_max``), slowest first."""
    timed = [r for r in rows if r.get("update_ms_max") is not None and math.isfinite(r["update_ms_max"])]
    return sorted(timed, key=lambda r: (-r["update_ms_max"], r["index"]))[:n]


def paired(rows: list[dict]) -> tuple[str | None, list[dict]]:
    """Each controller variant against the first on the cases both flew: (base, one dict per other variant with
    ``variant``, ``cases``, ``both``, ``only_variant``, ``only_base``, ``neither`` and ``diffs`` {column: array of
    variant − base over cases both flew (not error / timeout)}, ``pairs`` [(base row, variant row)])."""
    variants = list(dict.fromkeys(r["controller"] for r in sorted(rows, key=lambda r: r["index"])))
    if len(variants) < 2:
        return (variants[0] if variants else None), []
    by_case = defaultdict(dict)
    for r in rows:
        by_case[r["case"]][r["controller"]] = r
    base = variants[0]
    out = []
    for v in variants[1:]:
        pairs = [(c[base], c[v]) for c in by_case.values() if base in c and v in c]
        both = sum(a["ok"] and b["ok"] for a, b in pairs)
        only_v = sum(b["ok"] and not a["ok"] for a, b in pairs)
        only_b = sum(a["ok"] and not b["ok"] for a, b in pairs)
        diffs = {}
        for col, _ in PAIRED:
            d = np.array([b[col] - a[col] for a, b in pairs
                          if a[col] is not None and b[col] is not None and a["status"] not in ("error", "timeout")
                          and b["status"] not in ("error", "timeout")], dtype=float)
            diffs[col] = d[np.isfinite(d)]
        out.append({"variant": v, "cases": len(pairs), "both": both, "only_variant": only_v, "only_base": only_b,
                    "neither": len(pairs) - both - only_v - only_b, "diffs": diffs, "pairs": pairs})
    return base, out


def diff_cell(d: np.ndarray) -> str:
    """Median [2.5 %, 97.5 %] of paired differences, signed ("–" when none)."""
    return f"{np.median(d):+.3g} [{np.quantile(d, 0.025):+.3g}, {np.quantile(d, 0.975):+.3g}]" if d.size else "–"


def repro_command(spec_path: str | None, index: int, out_dir: str) -> str:
    """The command that flies flight ``index`` alone into its own run folder."""
    spec = shlex.quote(spec_path or "SPEC.toml")
    return f"noe campaign {spec} --only {index} --out {shlex.quote(out_dir)}"


def report_markdown(table_path: str | Path, spec_path: str | None = None) -> str:
    """The report of a campaign table (``spec_path``: the spec, for the reproducing commands)."""
    meta, rows = read_table(table_path)
    name = meta.get("noe.name", "campaign")
    n_total = int(meta.get("noe.n_flights", len(rows)))
    varied = json.loads(meta.get("noe.varied", "[]"))
    lines = [f"# Campaign {name}", ""]
    statuses = Counter(r["status"] for r in rows)
    ok = sum(r["ok"] for r in rows)
    coll = sum(bool(r["collision"]) for r in rows)
    nonfinite = sum(bool(r["non_finite"]) for r in rows)
    codes = json.loads(meta.get("noe.codes", "[]"))
    code = ("flight code " + codes[0] if len(codes) == 1 else "flight code not recorded" if not codes else
            f"flown by {len(codes)} versions of the flight code: {', '.join(codes)}")
    lines += [f"{len(rows)} of {n_total} flights in the table (spec digest {meta.get('noe.spec_digest', '?')[:12]}, "
              f"noe {meta.get('noe.version', '?')}, {code}).", "",
              f"- reached the goal: {_rate(ok, len(rows))} (Wilson 95 % interval in brackets)",
              f"- collisions (ground or obstacle): {_rate(coll, len(rows))}",
              f"- errors (an exception) and timeouts: {statuses.get('error', 0)} and {statuses.get('timeout', 0)}",
              f"- flights with a non-finite state or control: {nonfinite}", "",
              "| status | flights |", "|---|---:|"]
    lines += [f"| {s} | {c} |" for s, c in sorted(statuses.items(), key=lambda kv: -kv[1])]
    lines += ["", "## Rates per class", "",
              "Success = reached the goal; collision = ground or obstacle collision; each k/n with its Wilson "
              "95 % score interval in brackets: for p = k/n and z = 1.96, centre (p + z²/2n)/(1 + z²/n), "
              "half-width z/(1 + z²/n)·√(p(1−p)/n + z²/4n²).", ""]
    for col in varied:
        if not rows or col not in rows[0]:
            continue
        lines += [f"### {col}", "", "| class | flights | success | collision |", "|---|---:|---|---|"]
        for label, n, k_ok, k_coll in class_rates(rows, col):
            lines.append(f"| {label} | {n} | {_rate(k_ok, n)} | {_rate(k_coll, n)} |")
        lines.append("")
    flown = flew(rows)
    lines += ["## Distributions", "", f"Over the {len(flown)} flights that flew (not error / timeout); quantiles "
              f"{', '.join(f'{q:g}' for q in QUANTILES)} (1 = max).", "",
              "| metric | unit | " + " | ".join(f"q{q:g}" for q in QUANTILES) + " |",
              "|---|---|" + "---:|" * len(QUANTILES)]
    for col, label, unit in DISTRIBUTIONS:
        lines.append(f"| {label} | {unit} | " + " | ".join(_quantiles(r[col] for r in flown)) + " |")
    failed = [r for r in rows if not r["ok"]]
    lines += ["", "## Flights that did not reach the goal", ""]
    if not failed:
        lines.append("None.")
    else:
        lines += ["| index | status | message | settings | reproduce |", "|---:|---|---|---|---|"]
        for r in failed:
            settings = ", ".join(f"{c}={r[c]}" for c in varied if c in r)
            msg = str(r["message"]).replace("|", "/").replace("\n", " ")[:160]
            cmd = repro_command(spec_path, r["index"], f"runs/{name}-{r['index']:06d}")
            lines.append(f"| {r['index']} | {r['status']} | {msg} | {settings} | `{cmd}` |")
    lines += ["", "## Slowest updates", "",
              f"The {SLOWEST_N} flights with the largest MPC update time (the whole update: prediction, "
              f"condensing, QP), each with the command that flies it again.", ""]
    slow = slowest(rows)
    if not slow:
        lines.append("No flight recorded an update.")
    else:
        lines += ["| index | update max (ms) | p95 (ms) | median (ms) | status | settings | reproduce |",
                  "|---:|---:|---:|---:|---|---|---|"]
        for r in slow:
            settings = ", ".join(f"{c}={r[c]}" for c in varied if c in r)
            cmd = repro_command(spec_path, r["index"], f"runs/{name}-{r['index']:06d}")
            lines.append(f"| {r['index']} | {r['update_ms_max']:.3g} | {r['update_ms_p95']:.3g} | "
                         f"{r['update_ms_median']:.3g} | {r['status']} | {settings} | `{cmd}` |")
    lines += ["", *_paired(rows)]
    return "\n".join(lines).rstrip() + "\n"


def _paired(rows: list[dict]) -> list[str]:
    """Each variant against the first on the cases both flew: discordant outcomes and metric differences."""
    base, results = paired(rows)
    out = ["## Controller variants, paired", ""]
    if not results:
        return out + ["One controller variant: nothing to pair."]
    out += [f"Flights of one case differ only in the variant. Against **{base}**: cases where only one of the two "
            f"reached the goal, and the median and 95 % range (2.5–97.5 %) of the paired difference "
            f"(variant − {base}) over cases both flew.", "",
            "| variant | cases | both ok | only variant ok | only base ok | neither | "
            + " | ".join(label for _, label in PAIRED) + " |", "|---|---:|---:|---:|---:|---:|" + "---|" * len(PAIRED)]
    for p in results:
        out.append(f"| {p['variant']} | {p['cases']} | {p['both']} | {p['only_variant']} | {p['only_base']} | "
                   f"{p['neither']} | " + " | ".join(diff_cell(p["diffs"][col]) for col, _ in PAIRED) + " |")
    return out


def write_report(out: str | Path, spec_path: str | None = None) -> Path:
    """``<out>/report.md`` from ``<out>/flights.parquet``; its path."""
    out = Path(out)
    path = out / "report.md"
    tmp = out / ".report.md.tmp"
    tmp.write_text(report_markdown(out / "flights.parquet", spec_path))
    tmp.replace(path)
    return path
