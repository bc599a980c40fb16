"""Print the README's "Performance" section from a saved ``noe bench --json`` run.

    noe bench --json > runs/bench.json
    python -m benchmarks.readme_section runs/bench.json

(``noe bench --markdown`` prints the same tables straight from a fresh run.)
"""

import json
import sys

from noe.bench import markdown

if __name__ == "__main__":
    with open(sys.argv[1]) as fh:
        print(markdown(json.load(fh)))
