"""JSON for a program to read: JSON has no NaN, so a number that could not be measured is
null (``allow_nan=False`` on dumping then holds)."""

import math

import numpy as np


def json_ready(value):
    """``value`` with every non-finite float (and numpy scalar) made JSON-safe, recursively."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: json_ready(v) for key, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [json_ready(v) for v in value]
    return value
