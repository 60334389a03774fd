"""Runs the performance benchmark (twr.bench); `--write BENCHMARKS.md` replaces its section."""

import sys

from twr.bench import main
from twr.cli import program_environment

if __name__ == "__main__":
    program_environment()  # as the twr command runs (MuJoCo's timers off)
    sys.exit(main(sys.argv[1:]))
