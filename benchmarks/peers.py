"""Fly each installed nonlinear MPC peer (``noe.bench.peers``) on the benchmark scenario; print JSON.

    python -m benchmarks.peers [--seconds S] [--scenario FILE]
"""

from __future__ import annotations

import argparse
import json

from noe.bench.flight import DEFAULT_SCENARIO, fly, prepare
from noe.bench.machine import stdout_to_stderr
from noe.bench.peers import run_peers


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=15.0, help="simulated seconds per peer")
    parser.add_argument("--scenario", default=str(DEFAULT_SCENARIO), help="scenario file")
    args = parser.parse_args(argv)
    if not args.seconds > 0:
        parser.error(f"--seconds must be positive, got {args.seconds}")
    with stdout_to_stderr():
        prepared = prepare(args.scenario)
        fly(prepared, "basis", seconds=1.0)  # numba compile / cache load before ours is timed beside the peers
        figures = run_peers(prepared, seconds=args.seconds)
    print(json.dumps(figures, indent=2))


if __name__ == "__main__":
    main()
