"""`python -m qcar`: the same as the `qcar` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
