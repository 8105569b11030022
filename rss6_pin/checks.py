"""Argument checks shared by the parameter classes: each failure names the field, the value and the rule."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .errors import InvalidInputError


def finite_array(field: str, value: ArrayLike) -> np.ndarray:
    """``value`` as a float array whose every entry is finite."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(field, value, "must be numeric") from exc
    if not np.all(np.isfinite(array)):
        raise InvalidInputError(field, array.tolist() if array.size <= 12 else "array", "must be finite")
    return array


def finite_number(field: str, value: float, *, positive: bool = False, non_negative: bool = False) -> float:
    """``value`` as a finite float, optionally > 0 or >= 0."""
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(field, value, "must be a number") from exc
    if not math.isfinite(number) or (positive and number <= 0.0) or (non_negative and number < 0.0):
        rule = " and > 0" if positive else " and >= 0" if non_negative else ""
        raise InvalidInputError(field, value, f"must be finite{rule}")
    return number


def vector(field: str, value: ArrayLike, size: int, *, broadcast: bool = False, positive: bool = False,
           non_negative: bool = False) -> np.ndarray:
    """A read-only copy of ``value`` of shape (size,), finite, optionally > 0 or >= 0.

    With ``broadcast`` a scalar stands for ``size`` equal values (one per joint).
    """
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(field, value, "must be numeric") from exc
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
