"""The performance benchmark, as `twr bench`; `--write BENCHMARKS.md` replaces its section."""

import sys

from twr.cli import main, program_environment

if __name__ == "__main__":
    program_environment()  # as the twr command runs (MuJoCo's timers off)
    sys.exit(main(["bench", *sys.argv[1:]]))
