"""The first run's notice: say once, with an estimate, that the compiled kernels are being built.

Numba compiles each ``@njit(cache=True)`` function on its first call and keeps it on disk: an index file
``<module>.<function>-<line>.pyXY.nbi`` beside the module (in ``__pycache__``, or under ``NUMBA_CACHE_DIR``).
A module's kernels count as built when an index of one of them carries the stamp Numba compares with the module's
source: its SHA-256 (Numba's ``caching._hash_source_file``; older versions stamp the mtime and size), read from the
index without importing Numba; an index it cannot read counts when it is newer than the source.  When some are
not built, a job's command says so on stderr before its work starts; a run whose kernels are all built says
nothing.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import re
import sys
from pathlib import Path

#: About what one kernel function costs to compile on the reference machine [s] (65 s for the 85 of a first
#: ``rss6 reproduce``, measured).
SECONDS_PER_KERNEL = 0.75

_CACHED = re.compile(r"^@njit\([^)]*cache=True[^)]*\)\s*\ndef (\w+)", re.M)
_PACKAGE = Path(__file__).resolve().parents[1]


class _Inert:
    """Whatever a Numba index pickles beside its stamp (types, signatures), rebuilt as nothing."""

    def __init__(self, *args, **kwargs) -> None:
        pass

    def __setstate__(self, state) -> None:
        pass


class _StampReader(pickle.Unpickler):
    """Reads an index without the classes it names: importing Numba for them would cost a second and a half."""

    def find_class(self, module: str, name: str) -> type:
        return _Inert


def _stamp(index: Path) -> object:
    """The source stamp of a Numba index file: its first pickle is Numba's version, the second (stamp, overloads)."""
    with open(index, "rb") as handle:
        _StampReader(handle).load()
        return _StampReader(handle).load()[0]


def _fresh(index: Path, source: bytes, stat: os.stat_result) -> bool:
    """Whether ``index`` was written for the module's current ``source`` (module docstring)."""
    try:
        stamp = _stamp(index)
    except (OSError, EOFError, pickle.UnpicklingError, IndexError, KeyError, TypeError, ValueError):
        return index.stat().st_mtime >= stat.st_mtime
    if isinstance(stamp, bytes):
        return stamp == hashlib.sha256(source).digest()
    if isinstance(stamp, tuple) and len(stamp) == 2:
        return stamp == (stat.st_mtime, stat.st_size)
    return index.stat().st_mtime >= stat.st_mtime


def kernel_modules() -> list[Path]:
    """The source files of the compiled kernels (``kernels.py`` and ``*_kernels.py`` of every layer)."""
    return sorted(p for p in _PACKAGE.rglob("*.py") if p.name == "kernels.py" or p.name.endswith("_kernels.py"))


def uncached_kernels(modules: list[Path] | None = None) -> list[str]:
    """``module.function`` of every cached kernel of the modules that have no valid index file on disk.

    A module counts as built when one of its kernels has a fresh index: a kernel that no command calls never
    gets one, and must not keep the notice showing.
    """
    root = os.environ.get("NUMBA_CACHE_DIR")
    tag = f"py{sys.version_info.major}{sys.version_info.minor}"
    missing = []
    for module in kernel_modules() if modules is None else modules:
        source, stat = module.read_bytes(), module.stat()
        place = Path(root) if root else module.parent / "__pycache__"
        pattern = f"{module.stem}.*-*.{tag}.nbi"
        indexes = (place.rglob(pattern) if root else place.glob(pattern)) if place.is_dir() else ()
        if not any(_fresh(p, source, stat) for p in indexes):
            missing += [f"{module.stem}.{name}" for name in _CACHED.findall(source.decode("utf-8"))]
    return missing


def announce_compilation() -> None:
    """Print, on stderr, that the kernels compile on this first run and about how long it takes (if they do)."""
    try:
        missing = uncached_kernels()
    except OSError:  # an unreadable cache only costs the notice
        return
    if missing:
        seconds = max(5, round(SECONDS_PER_KERNEL * len(missing), -1 if len(missing) > 12 else 0))
        print(f"rss6: compiling the kernels (first run, about {seconds:g} s; later runs load them from Numba's "
              "cache)", file=sys.stderr, flush=True)
