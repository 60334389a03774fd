"""Prints the paper's gain, eigenvalues and error amplitudes beside ours; writes Figs. 4-7."""

import sys

from twr.cli import main, program_environment

if __name__ == "__main__":
    program_environment()  # as the twr command runs
    sys.exit(main(["paper", *sys.argv[1:]]))
