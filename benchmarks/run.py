"""All benchmarks, one after the other (``make bench``): terrain queries, the flight (warm vs cold
DAQP), then ``noe bench`` (MPC profile, solvers, peers; the library is ``noe.bench``).

    python -m benchmarks.run [noe bench options]
"""

from __future__ import annotations

import sys

from benchmarks import flight_bench, terrain_bench


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else list(argv)
    for module in (terrain_bench, flight_bench):
        sys.argv = [module.__name__]
        module.main()
        print()
    from noe.cli import cli

    cli.main(["bench", *argv], prog_name="noe")  # exits with noe's status (2 for bad options)


if __name__ == "__main__":
    main()
