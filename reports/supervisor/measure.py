"""Measurement for reports/supervisor/README.md: robustness-grid flights with and without the supervisor.

Uses noe.studies.robustness.fly_spec unchanged; run_closed_loop is wrapped to pass supervise=True (on)
or nothing (off, so the script also runs on code from before the supervisor).  Usage:
    PYTHONPATH=src python reports/supervisor/measure.py on|off VARIANT_JSON OUT.jsonl NAME...
"""
import json
import sys
import time

import noe.sim
from noe.studies import robustness as R

SUPERVISE = sys.argv[1] == "on"
variant = json.loads(sys.argv[2])
out_path = sys.argv[3]
names = sys.argv[4:]
_orig = noe.sim.run_closed_loop
LAST = []
def patched(*a, **k):
    r = _orig(*a, **k) if not SUPERVISE else _orig(*a, supervise=True, **k)
    LAST.append(r)
    return r
noe.sim.run_closed_loop = patched
specs = {s["name"]: s for s in R.grid()}
with open(out_path, "a") as fh:
    for name in names:
        LAST.clear()
        t0 = time.perf_counter()
        row = R.fly_spec(specs[name], variant)
        r = LAST[-1] if LAST else None
        rec = {"name": name, "supervise": SUPERVISE, "variant": variant, "status": row["status"],
               "reached": row["reached"], "message": row["message"], "end_time_s": row["end_time_s"],
               "min_clearance_m": row.get("min_clearance_m"), "min_obstacle_clearance_m": row.get("min_obstacle_clearance_m"),
               "interventions": r.summary.get("interventions") if r is not None else None,
               "backup_s": r.summary.get("backup_s") if r is not None else None,
               "wall_s": time.perf_counter() - t0}
        fh.write(json.dumps(rec) + "\n"); fh.flush()
        print(name, rec["status"], rec["interventions"], f"{rec['end_time_s']:.1f}s", file=sys.stderr)
