"""Argument checks of the public entry points: those of :mod:`superstat._checks`, shared by
the three packages. Each error names the parameter (``where: name ...``), what it accepts and
what it got; wrong types raise :class:`InputTypeError` (a TypeError), wrong values
:class:`InputError` (a ValueError); both are InputError."""

from superstat._checks import (
    InputError,
    InputTypeError,
    bool_array,
    choice,
    finite,
    flag,
    in_range,
    integer,
    non_negative,
    positive,
    real,
    real_array,
    real_values,
)

__all__ = [
    "InputError",
    "InputTypeError",
    "bool_array",
    "choice",
    "finite",
    "flag",
    "in_range",
    "integer",
    "non_negative",
    "positive",
    "real",
    "real_array",
    "real_values",
]
