"""The studies' JSON form of a report: NaN and inf as null, numpy scalars as numbers.

(``runtime.sim.result`` writes non-finite numbers as strings instead: a run's metadata
keeps "inf" as a value; a study's report reads a missing figure as null.)
"""

from __future__ import annotations

import math

import numpy as np


def clean(obj):
    """JSON-safe: NaN and inf as None, numpy scalars as Python numbers."""
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
