"""``python -m guideinit``: the ``guideinit`` command."""

import sys

from harness.command import main

if __name__ == "__main__":
    sys.exit(main())
