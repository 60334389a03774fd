"""``python -m twr``: the same as the ``twr`` command."""

import sys

from twr.cli import main

sys.exit(main())
