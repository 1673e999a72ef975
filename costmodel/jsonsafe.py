"""The one JSON cleaner: any result record as plain, strictly valid JSON values.

NaN and ±inf become ``null`` (JSON has no such numbers; ``json.dumps`` would write invalid ``NaN``),
numpy scalars and arrays become Python numbers and lists, tuples become lists, mapping keys strings.
"""
from __future__ import annotations

import math

import numpy as np


def json_safe(obj):
    """A copy of ``obj`` made of dict / list / str / int / float / bool / None only (see module doc)."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)
