"""Argument checks shared by superstat, nldiffusion and dem (internal).

Every refusal reads ``"{where}: {name} must be <what is allowed>, got <what was given>"``.
A value of the wrong type raises :class:`InputTypeError`, a value outside the allowed range
:class:`InputError`. Both are :class:`InputError`, so one ``except InputError`` catches all
bad input (the ``dem`` command line does), while ``except TypeError`` and ``except
ValueError`` keep working as before. numpy scalars (``np.float32(50)``, ``np.int64(100)``)
are numbers; booleans, strings, None, complex numbers and sequences are not.
"""

import math
from numbers import Integral, Real

import numpy as np


class InputError(ValueError):
    """Bad input to a public function: the message names the parameter and what it allows."""


class InputTypeError(InputError, TypeError):
    """An argument of the wrong type (an :class:`InputError` and a ``TypeError``)."""


def _shown(value) -> str:
    """The value's repr, cut to 60 characters (an array's repr can be very long)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _given(value) -> str:
    """What a type error reports: the type and the value, e.g. ``str '1.5'``."""
    return f"{type(value).__name__} {_shown(value)}"


def _number(value) -> str:
    """A numeric value as Python writes it: ``-1.0``, not ``np.float32(-1.0)``; an integer
    beyond float64 by its size (10**400 has 401 digits)."""
    if isinstance(value, Integral):
        number = int(value)
        digits = len(str(abs(number)))
        return repr(number) if digits <= 30 else f"an integer of {digits} digits"
    return repr(float(value))


def _is_real(value) -> bool:
    return isinstance(value, Real) and not isinstance(value, bool | np.bool_)


def _condition(low: float, high: float, inclusive: tuple[bool, bool]) -> str:
    """``finite``, ``finite and > 0`` or ``in (0, 1)``: what :func:`in_range` allows."""
    below, above = ("<=" if inclusive[1] else "<"), (">=" if inclusive[0] else ">")
    if math.isinf(low) and math.isinf(high):
        return "finite"
    if math.isinf(low):
        return f"finite and {below} {_bound(high)}"
    if math.isinf(high):
        return f"finite and {above} {_bound(low)}"
    left, right = ("[" if inclusive[0] else "("), ("]" if inclusive[1] else ")")
    return f"in {left}{_bound(low)}, {_bound(high)}{right}"


def _bound(value: float) -> str:
    """A limit as short as it stays exact: 1.5 as 1.5, 5/3 as 1.6666666666666667 (not
    1.66667, which a value just above the limit would seem to satisfy)."""
    short = f"{value:g}"
    return short if float(short) == value else repr(float(value))


def real(where: str, name: str, value) -> float:
    """A real number (nan and inf included) as a float."""
    if not _is_real(value):
        raise InputTypeError(f"{where}: {name} must be a real number, got {_given(value)}")
    return float(value)


def in_range(
    where: str,
    name: str,
    value,
    low: float,
    high: float,
    *,
    inclusive: tuple[bool, bool] = (False, False),
    note: str = "",
) -> float:
    """A finite real number between ``low`` and ``high`` (either may be infinite), as a float.

    ``inclusive`` says whether each end is allowed; ``note`` (in parentheses in the message)
    says why the range is what it is.
    """
    condition = _condition(low, high, inclusive)
    interval = condition.startswith("in ")  # "lie in (0, 1)", else "be finite and > 0"
    why = f" ({note})" if note else ""
    if not _is_real(value):
        kind = f"a real number {condition}" if interval else f"a real number ({condition})"
        raise InputTypeError(f"{where}: {name} must be {kind}{why}, got {_given(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer beyond float64 (10**400)
        number = math.inf if value > 0 else -math.inf
    above = number >= low if inclusive[0] else number > low
    below = number <= high if inclusive[1] else number < high
    if not (math.isfinite(number) and above and below):
        verb = "lie" if interval else "be"
        raise InputError(f"{where}: {name} must {verb} {condition}{why}, got {_number(value)}")
    return number


def finite(where: str, name: str, value) -> float:
    """A finite real number."""
    return in_range(where, name, value, -math.inf, math.inf)


def positive(where: str, name: str, value) -> float:
    """A finite real number > 0."""
    return in_range(where, name, value, 0.0, math.inf)


def non_negative(where: str, name: str, value) -> float:
    """A finite real number >= 0."""
    return in_range(where, name, value, 0.0, math.inf, inclusive=(True, False))


def integer(where: str, name: str, value, minimum: int) -> int:
    """An integer (not bool, not a float such as 2.0, 2.5 or inf) >= minimum."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Integral):
        raise InputTypeError(
            f"{where}: {name} must be an integer >= {minimum}, got {_given(value)}"
        )
    if value < minimum:
        raise InputError(f"{where}: {name} must be an integer >= {minimum}, got {int(value)}")
    return int(value)


def choice(where: str, name: str, value, choices: tuple):
    """One of ``choices``: all integers (then a float such as 2.0 is a type error) or all
    strings."""
    listed = [repr(c) for c in choices]
    allowed = listed[0] if len(listed) == 1 else ", ".join(listed[:-1]) + " or " + listed[-1]
    kind = str if isinstance(choices[0], str) else Integral
    if isinstance(value, bool | np.bool_) or not isinstance(value, kind):
        raise InputTypeError(f"{where}: {name} must be {allowed}, got {_given(value)}")
    if value not in choices:
        shown = repr(value) if kind is str else _number(value)
        raise InputError(f"{where}: {name} must be {allowed}, got {shown}")
    return value if kind is str else int(value)


def flag(where: str, name: str, value) -> bool:
    """True or False (a numpy bool too; not 0, 1 or a string)."""
    if not isinstance(value, bool | np.bool_):
        raise InputTypeError(f"{where}: {name} must be True or False, got {_given(value)}")
    return bool(value)


def real_values(where: str, name: str, value) -> np.ndarray:
    """A real number or an array of real numbers, nan and inf included, as an array.

    For functions that follow scipy's contract (a value out of range gives nan): only the
    type is checked.
    """
    array = _numeric(where, name, value, "a real number or an array of real numbers")
    if array.dtype.kind not in "iuf":
        raise InputTypeError(
            f"{where}: {name} must be a real number or an array of real numbers, got "
            f"{_given(value)}"
        )
    return array


def real_array(where: str, name: str, value, shape: tuple | None = None) -> np.ndarray:
    """A finite float64 array of ``shape`` (-1: any length; None: any shape)."""
    array = _numeric(where, name, value, "an array of real numbers")
    if array.dtype.kind not in "iuf":
        raise InputTypeError(
            f"{where}: {name} must hold real numbers, got dtype {array.dtype} ({_shown(value)})"
        )
    array = np.asarray(array, dtype=np.float64, order="C")  # ascontiguousarray makes 0-d 1-d
    _check_shape(where, name, array, shape)
    bad = ~np.isfinite(array)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        at = f" at index {first[0] if len(first) == 1 else first}" if first else ""
        raise InputError(
            f"{where}: {name} must be finite, got {array[bad][0]}{at} "
            f"({int(bad.sum())} of {array.size} values non-finite)"
        )
    return array


def bool_array(where: str, name: str, value, shape: tuple | None = None) -> np.ndarray:
    """A boolean array of ``shape`` (-1: any length; None: any shape)."""
    array = _numeric(where, name, value, "an array of booleans")
    if array.dtype.kind != "b":
        raise InputTypeError(
            f"{where}: {name} must hold booleans, got dtype {array.dtype} ({_shown(value)})"
        )
    array = np.asarray(array, dtype=np.bool_, order="C")
    _check_shape(where, name, array, shape)
    return array


def _numeric(where: str, name: str, value, wanted: str) -> np.ndarray:
    if value is None or isinstance(value, str | bytes):
        raise InputTypeError(f"{where}: {name} must be {wanted}, got {_given(value)}")
    try:
        return np.asarray(value)
    except ValueError as error:  # ragged nested sequences
        raise InputError(f"{where}: {name} must be a rectangular array ({error})") from None


def _check_shape(where: str, name: str, array: np.ndarray, shape: tuple | None) -> None:
    if shape is None:
        return
    if array.ndim != len(shape) or any(
        want != -1 and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        wanted = "(" + ", ".join("n" if s == -1 else str(s) for s in shape) + ")"
        if len(shape) == 1:
            wanted = wanted[:-1] + ",)"
        raise InputError(f"{where}: {name} must have shape {wanted}, got {array.shape}")
