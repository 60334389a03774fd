"""Makes every figure, video and metrics file in media/ (the README's main job)."""

import sys

from twr.cli import program_environment
from twr.experiments.media import main

if __name__ == "__main__":
    program_environment()  # as the twr command runs (MuJoCo's timers off)
    sys.exit(main(sys.argv[1:]))
