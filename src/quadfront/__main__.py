"""``python -m quadfront``: the command line."""
import sys

from quadfront.cli import main

if __name__ == "__main__":
    sys.exit(main())
