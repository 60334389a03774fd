"""Makes every figure, video and metrics file in media/ (the README's main job)."""

import sys

from twr.media import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
