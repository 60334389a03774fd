"""Runs the performance benchmarks of issue 6 (see twr.bench); --append BENCHMARKS.md to record."""

import sys

from twr.bench import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
