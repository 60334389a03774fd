"""``python -m twr``: the same as the ``twr`` command."""

import sys

from twr.cli import program

sys.exit(program())
