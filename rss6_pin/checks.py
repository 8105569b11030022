"""Argument checks shared by the parameter classes: each failure names the field, the value and the rule."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .errors import InvalidInputError, ResultRangeError

#: Above this condition number a matrix is treated as singular (a Jacobian at a type II singularity, say).
SINGULAR_CONDITION = 1e8


def finite_array(field: str, value: ArrayLike) -> np.ndarray:
    """``value`` as a float array whose every entry is finite (text and booleans are refused)."""
    array = numeric(field, value)
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(field, array.tolist() if array.size <= 12 else "array", "must be finite")
    return array


def numeric(field: str, value: ArrayLike) -> np.ndarray:
    """``value`` as a float array (NaN allowed), or InvalidInputError: text, booleans, ragged data are refused."""
    try:
        raw = np.asarray(value)
        if raw.dtype.kind in "USVb" or (raw.dtype.kind == "O" and any(
                isinstance(v, str | bytes | bool) for v in raw.ravel())):
            raise TypeError(f"{raw.dtype.kind} data")
        return np.asarray(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        shown = repr(value) if len(repr(value)) <= 80 else f"{repr(value)[:77]}..."
        raise InvalidInputError(field, shown, "must be numeric (numbers, not text, booleans or ragged lists)") from exc


def finite_number(field: str, value: float, *, positive: bool = False, non_negative: bool = False) -> float:
    """``value`` as a finite float, optionally > 0 or >= 0 (text and booleans are refused)."""
    if isinstance(value, str | bytes | bool | np.bool_):
        raise InvalidInputError(field, value, "must be a number")
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(field, value, "must be a number") from exc
    if not math.isfinite(number) or (positive and number <= 0.0) or (non_negative and number < 0.0):
        rule = " and > 0" if positive else " and >= 0" if non_negative else ""
        raise InvalidInputError(field, value, f"must be finite{rule}")
    return number


def finite_result(what: str, value: np.ndarray) -> np.ndarray:
    """``value`` if every entry is finite, else ResultRangeError: an output that overflowed is refused, not returned."""
    if not np.all(np.isfinite(value)):
        raise ResultRangeError(what, "inf/NaN", "overflows the float range: the inputs (rates, torques, masses) are "
                               "beyond what the model can represent")
    return value


def count(field: str, value: int, minimum: int = 0) -> int:
    """``value`` as an int >= ``minimum`` (a bool, a float with a fraction or a string is refused)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer | float | np.floating):
        raise InvalidInputError(field, value, f"must be an integer >= {minimum}")
    if not (math.isfinite(value) and int(value) == value and value >= minimum):
        raise InvalidInputError(field, value, f"must be an integer >= {minimum}")
    return int(value)


def vector(field: str, value: ArrayLike, size: int, *, broadcast: bool = False, positive: bool = False,
           non_negative: bool = False) -> np.ndarray:
    """A read-only copy of ``value`` of shape (size,), finite, optionally > 0 or >= 0.

    With ``broadcast`` a scalar stands for ``size`` equal values (one per joint).
    """
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,) and not (
            positive or non_negative) and math.isfinite(value.sum()):  # the common case, in a few µs
        array = value.copy()
        array.setflags(write=False)
        return array
    array = np.array(numeric(field, value))
    if broadcast and array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        shape = f"be a scalar or have shape ({size},), one per joint" if broadcast else f"have shape ({size},)"
        raise InvalidInputError(field, array.shape, f"must {shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(field, array.tolist(), "must be finite")
    if positive and np.any(array <= 0.0):
        raise InvalidInputError(field, array.tolist(), "must be > 0")
    if non_negative and np.any(array < 0.0):
        raise InvalidInputError(field, array.tolist(), "must be >= 0")
    array.setflags(write=False)
    return array
