"""``python -m growpath``: the ``growpath`` command (growpath.cli)."""

import sys

from growpath.cli import main

if __name__ == "__main__":
    sys.exit(main())
