"""Records as strict JSON: the one conversion of the jobs' summaries, the CLI's output and the files written.

:func:`as_dict` turns a record (a frozen dataclass, a NamedTuple, a dict, a list, NumPy arrays and scalars,
paths) into plain JSON values.  JSON has no NaN nor ±inf, and a strict parser refuses them, so a value that is
not finite becomes ``null`` and its reason is written beside it: for the key ``k`` of a mapping, the key
``k_null_reason`` says ``"NaN"``, ``"+inf"`` or ``"-inf"`` (for a list, which entries are null and why).
A dataclass field whose metadata holds ``{"json": False}`` (a file's whole content kept on the record for
Python callers) is left out.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping

import numpy as np

__all__ = ["NOT_IN_JSON", "as_dict", "to_json"]

#: Metadata of a dataclass field that :func:`as_dict` leaves out (``field(metadata=NOT_IN_JSON)``).
NOT_IN_JSON = {"json": False}

#: The suffix of the key that gives the reason of a null.
NULL_REASON = "_null_reason"


def _reason(value: float) -> str:
    return "NaN" if math.isnan(value) else ("+inf" if value > 0 else "-inf")


def _plain(value: object) -> tuple[object, str | None]:
    """(the JSON value of ``value``, the reason of its nulls or None)."""
    if isinstance(value, bool | None | str | int) and not isinstance(value, np.generic):
        return value, None
    if isinstance(value, float | np.floating):
        value = float(value)
        return (value, None) if math.isfinite(value) else (None, _reason(value))
    if isinstance(value, np.generic):
        return _plain(value.item())
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, os.PathLike):
        return os.fspath(value), None
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return as_dict(value), None
    if isinstance(value, tuple) and hasattr(value, "_asdict"):
        return as_dict(value._asdict()), None
    if isinstance(value, Mapping):
        return as_dict(value), None
    if isinstance(value, list | tuple | set | frozenset):
        items = [_plain(v) for v in value]
        reasons = sorted({r for _, r in items if r is not None})
        return [v for v, _ in items], (f"entries that are not finite ({', '.join(reasons)}) are null" if reasons
                                       else None)
    raise TypeError(f"{type(value).__name__} has no JSON form")


def as_dict(record: object) -> dict:
    """``record`` (a dataclass, NamedTuple or mapping) as a dict of plain, strict JSON values (module docstring)."""
    if dataclasses.is_dataclass(record) and not isinstance(record, type):
        items = {f.name: getattr(record, f.name) for f in dataclasses.fields(record) if f.metadata.get("json", True)}
    elif isinstance(record, tuple) and hasattr(record, "_asdict"):
        items = record._asdict()
    elif isinstance(record, Mapping):
        items = record
    else:
        raise TypeError(f"{type(record).__name__} is not a record")
    out: dict = {}
    for key, value in items.items():
        out[str(key)], reason = _plain(value)
        if reason is not None:
            out[f"{key}{NULL_REASON}"] = reason
    return out


def to_json(record: object, indent: int | None = 2) -> str:
    """``record`` as strict JSON text (:func:`as_dict`; a list or a plain value is converted the same way)."""
    value = as_dict(record) if not isinstance(record, list | tuple) or hasattr(record, "_asdict") else _plain(record)[0]
    return json.dumps(value, indent=indent, allow_nan=False)
