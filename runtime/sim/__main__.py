"""``python -m runtime.sim paper --out out/paper`` (see :mod:`runtime.sim.cli`)."""

import sys

from runtime.sim.cli import main

if __name__ == "__main__":
    sys.exit(main())
