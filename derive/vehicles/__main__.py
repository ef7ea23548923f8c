"""``python -m derive.vehicles``: see :mod:`derive.vehicles.report`."""

import sys

from derive.vehicles.report import main

sys.exit(main())
