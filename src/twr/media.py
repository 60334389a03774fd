"""The main job: reproduce the paper and write every media file (``scripts/make_media.py``)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from twr import paper


def main(argv: Sequence[str] = ()) -> int:
    """Writes the paper's Figs. 4-7 and the metrics of each run into ``--out`` (media/)."""
    parser = argparse.ArgumentParser(prog="make_media", description=__doc__)
    parser.add_argument("--out", default="media", help="output directory (default media/)")
    args = parser.parse_args(list(argv))
    out = Path(args.out)

    print("== the paper's results on the kinematic plant ==", flush=True)
    results = paper.run_batches()
    print(paper.report(results))
    for path in paper.write_figures(results, out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
