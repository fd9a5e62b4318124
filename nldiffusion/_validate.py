"""Argument checks shared by the public entry points: each error names the parameter, what
it accepts and what it got, before any numpy or py-pde code sees the value."""

import math
import numbers

import numpy as np


def _shown(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def real(name: str, value, *, positive: bool = False, non_negative: bool = False) -> float:
    """A finite real scalar (bool, str, None, complex, sequences refused), as a float."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {_shown(value)}")
    value = float(value)
    if positive and not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value}")
    if non_negative and not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


def integer(name: str, value, allowed: str, accept) -> int:
    """An integer (not bool, not a float) for which ``accept(value)`` holds."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise TypeError(
            f"{name} must be an integer ({allowed}), got {type(value).__name__} {_shown(value)}"
        )
    if not accept(int(value)):
        raise ValueError(f"{name} must be {allowed}, got {value}")
    return int(value)


def dimension(value) -> int:
    return integer("dimension", value, "1, 2 or 3", lambda d: d in (1, 2, 3))


def real_array(name: str, value, *, positive: bool = False) -> np.ndarray:
    """A finite real array (any shape), as float; str, None, complex and ragged lists refused."""
    if value is None or isinstance(value, str | bytes):
        raise TypeError(f"{name} must be a real number or array, got {type(value).__name__}")
    try:
        array = np.asarray(value)
    except ValueError as error:  # ragged nested sequences
        raise ValueError(f"{name} must be a rectangular real array: {error}") from None
    if array.dtype.kind not in "iuf":
        raise TypeError(f"{name} must hold real numbers, got dtype {array.dtype}")
    array = array.astype(float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {_shown(value)}")
    if positive and np.any(array <= 0):
        raise ValueError(f"{name} must be > 0, got {_shown(value)}")
    return array
