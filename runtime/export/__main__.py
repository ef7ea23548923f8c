"""``python -m runtime.export --dest DIR`` (``make c-export``)."""

import sys

from runtime.export._bundle import main

if __name__ == "__main__":
    sys.exit(main())
