"""Argument checks shared by the public entry points: each error names the parameter
(``where: name ...``) and what it accepts. Wrong types raise TypeError, wrong values
ValueError."""

import math
from numbers import Integral, Real

import numpy as np


def real(where: str, name: str, value) -> float:
    """A real number (not bool, str, complex, None or a sequence), as a float."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Real):
        raise TypeError(f"{where}: {name} must be a real number, got {value!r}")
    return float(value)


def finite(where: str, name: str, value) -> float:
    value = real(where, name, value)
    if not math.isfinite(value):
        raise ValueError(f"{where}: {name} must be finite, got {value}")
    return value


def positive(where: str, name: str, value) -> float:
    """A finite real number > 0."""
    value = real(where, name, value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{where}: {name} must be finite and > 0, got {value}")
    return value


def integer(where: str, name: str, value, minimum: int) -> int:
    """An integer (not bool, not a float such as 2.5 or inf) >= minimum."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Integral):
        raise TypeError(f"{where}: {name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{where}: {name} must be an integer >= {minimum}, got {value}")
    return int(value)


def flag(where: str, name: str, value) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise TypeError(f"{where}: {name} must be True or False, got {value!r}")
    return bool(value)


def real_array(where: str, name: str, value, shape: tuple) -> np.ndarray:
    """A float64 array of real numbers of ``shape`` (-1: any length), finite."""
    array = _numeric(where, name, value)
    if array.dtype.kind not in "biuf":
        raise TypeError(f"{where}: {name} must hold real numbers, got dtype {array.dtype}")
    array = np.ascontiguousarray(array, dtype=np.float64)
    _check_shape(where, name, array, shape)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{where}: {name} must be finite")
    return array


def bool_array(where: str, name: str, value, shape: tuple) -> np.ndarray:
    array = _numeric(where, name, value)
    if array.dtype.kind != "b":
        raise TypeError(f"{where}: {name} must hold booleans, got dtype {array.dtype}")
    array = np.ascontiguousarray(array, dtype=np.bool_)
    _check_shape(where, name, array, shape)
    return array


def _numeric(where, name, value) -> np.ndarray:
    if value is None or isinstance(value, str | bytes):
        raise TypeError(f"{where}: {name} must be an array of numbers, got {value!r}")
    try:
        return np.asarray(value)
    except ValueError as error:  # ragged nested sequences
        raise ValueError(f"{where}: {name} must be a rectangular array ({error})") from None


def _check_shape(where, name, array, shape):
    if array.ndim != len(shape) or any(
        want != -1 and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        wanted = "(" + ", ".join("n" if s == -1 else str(s) for s in shape) + ")"
        raise ValueError(f"{where}: {name} must have shape {wanted}, got {array.shape}")


class InputError(ValueError):
    """Bad input: a value outside what the parameter accepts (the message names both)."""


class InputTypeError(InputError, TypeError):
    """Bad input of the wrong type."""
