"""The one switch between the compiled kernels and the NumPy references, and the one lazy loader of kernel modules.

Every call with an ``engine=`` argument runs either its compiled form (``"numba"``, the default: the
``*_kernels`` module beside it) or its NumPy reference (``"numpy"``: the readable specification the tests hold the
kernels to).  :func:`check_engine` validates the argument once, for every such call, and :func:`dispatch` picks
the implementation from a table, as qpsolvers picks a solver.

Kernel modules import Numba, whose import alone takes more than a second, so no module imports them at its top:
:func:`kernels` imports one on first use and hands back the module object from then on.  The layer test reads
its string argument as an import.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Literal, TypeVar

from .errors import InvalidInputError

#: The engines, the default first.
ENGINES: tuple[str, ...] = ("numba", "numpy")
Engine = Literal["numba", "numpy"]

_LOADED: dict[str, ModuleType] = {}
Function = TypeVar("Function", bound=Callable)


def check_engine(engine: object, field: str = "engine") -> str:
    """``engine`` if it names an engine, else an :class:`~rss6_pin.errors.InvalidInputError` naming the field."""
    if not isinstance(engine, str) or engine not in ENGINES:
        raise InvalidInputError(field, engine, f"one of {', '.join(map(repr, ENGINES))}")
    return engine


def dispatch(table: Mapping[str, Function], engine: object, field: str = "engine") -> Function:
    """The implementation of ``table`` (engine name -> function) for ``engine``, checked by :func:`check_engine`."""
    return table[check_engine(engine, field)]


def kernels(name: str) -> ModuleType:
    """The kernel module ``name`` (e.g. ``"rss6_pin.kinematics.kernels"``), imported on its first use.

    The first call imports Numba and loads the module's machine code from its on-disk cache (compiling what is
    not cached); later calls are a dictionary look-up.
    """
    module = _LOADED.get(name)
    if module is None:
        module = _LOADED[name] = importlib.import_module(name)
    return module
