"""Sweeps in chunks on the one executor, each finished chunk kept on disk so that a rerun resumes.

A sweep is a picklable function ``task(chunk_argument) -> dict[str, ndarray]`` and a list of chunk
arguments.  :func:`run_sweep` computes the chunks that are not yet in ``DIR/chunks/`` on an
:class:`~rss6_pin.analysis.executor.Executor` (a local process pool or a Dask cluster).  The parent process
writes every finished chunk atomically as ``DIR/chunks/NNNNN.npz`` (a zip whose entries carry a fixed date, so
that the same arrays always give the same bytes), so that

- the results are identical bit for bit on every executor (same function, same arguments, same writer);
- an interrupted sweep loses only the chunks that were running: rerunning it reuses the others;
- ``DIR/fingerprint.json`` records the arguments of the sweep, and a rerun with other arguments is
  refused, naming what differs, rather than mixed with the old chunks;
- every chunk checks itself: it holds its index, the digest of the sweep's fingerprint and a SHA-256 of its
  arrays, and is fsynced before its rename; on a rerun a chunk that cannot be read or fails a check (truncated,
  empty, bit-flipped, another chunk's, another sweep's) is named in a warning and computed again.

The memory a sweep needs is estimated before it starts (:func:`check_memory`) and an absurd grid is
refused with the figure.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import logging
import os
import tempfile
import zipfile
from collections.abc import Callable, Iterator, MutableMapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rss6_pin.analysis.executor import LOCAL, Executor
from rss6_pin.design import Design
from rss6_pin.errors import InvalidInputError, OutputError
from rss6_pin.files import write_bytes_atomic, write_json_atomic
from rss6_pin.records import to_json

logger = logging.getLogger(__name__)

#: A sweep may plan to use at most this fraction of the machine's physical memory.
MEMORY_FRACTION = 0.5
#: Poses per chunk of the pose sweeps: large enough for NumPy to amortise its overhead, small enough
#: that an interrupted sweep loses little and that both cores get many chunks.
POSES_PER_CHUNK = 100_000

#: Recorded in every fingerprint: bump it when a task's output changes, so that old chunks are refused.
CHUNK_FORMAT = 3
#: The entries of a chunk file that are its own checks, not the task's arrays.
CHECKS = ("_index", "_fingerprint", "_checksum")

Task = Callable[[object], dict[str, np.ndarray]]


@dataclass(frozen=True)
class SweepRun:
    """The chunks of a finished sweep, in order: the arrays the parent kept of each, and the files that hold them all.

    ``names`` are the arrays every chunk holds; ``paths`` its chunk files and ``digest`` the sweep's fingerprint digest,
    through which :meth:`read` reads back an array that was not kept.
    """

    chunks: tuple[dict[str, np.ndarray], ...]
    computed: int
    reused: int
    names: tuple[str, ...] = ()
    paths: tuple[Path, ...] = ()
    digest: str = ""

    def concatenated(self) -> dict[str, np.ndarray]:
        """Every kept array of every chunk joined along its first axis."""
        return {key: np.concatenate([c[key] for c in self.chunks]) for key in self.chunks[0]}

    def read(self, k: int, names: Sequence[str]) -> dict[str, np.ndarray]:
        """The arrays ``names`` of chunk ``k``: kept ones from memory, the others from its file.

        Raises
        ------
        OutputError
            If the file no longer holds chunk ``k`` of this sweep (it changed while the job ran).
        """
        found = {name: self.chunks[k][name] for name in names if name in self.chunks[k]}
        wanted = [name for name in names if name not in found]
        if not wanted:
            return found
        try:
            with np.load(self.paths[k], allow_pickle=False) as archive:
                index, digest = int(archive["_index"]), str(archive["_fingerprint"])
                found.update({name: archive[name] for name in wanted})
        except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
            raise OutputError(str(self.paths[k]), type(exc).__name__,
                              f"a chunk of this sweep cannot be read back ({exc})") from exc
        if index != k or digest != self.digest:
            raise OutputError(str(self.paths[k]), "another chunk", "it changed while the sweep ran")
        return found


class Columns(MutableMapping):
    """The per-point arrays of a pose sweep by name, whole: the ones held in memory (kept by the sweep, or set since)
    and the others read back from its chunk files each time they are asked for, so that a large grid's parent holds
    only what one step of its summary needs.

    :meth:`rows` gives every array over a range of points, for writers that stream (points.parquet).
    """

    def __init__(self, run: SweepRun, bounds: Sequence[tuple[int, int]]) -> None:
        self._run, self._bounds = run, list(bounds)
        self._held = run.concatenated()

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self._held:
            return self._held[name]
        if name not in self._run.names:
            raise KeyError(name)
        return self._gather(0, self._bounds[-1][1], [name])[name]

    def __setitem__(self, name: str, values: np.ndarray) -> None:
        self._held[name] = values

    def __delitem__(self, name: str) -> None:
        del self._held[name]

    def __iter__(self):
        return iter(dict.fromkeys([*self._run.names, *self._held]))

    def __len__(self) -> int:
        return len(set(self._run.names) | set(self._held))

    def __contains__(self, name: object) -> bool:  # without reading the array
        return name in self._held or name in self._run.names

    def rows(self, start: int, stop: int) -> dict[str, np.ndarray]:
        """Every array over points [start, stop): held ones sliced, the others read from the chunks that hold them."""
        unread = [name for name in self._run.names if name not in self._held]
        held = {name: values[start:stop] for name, values in self._held.items()}
        return {**held, **self._gather(start, stop, unread)}

    def _gather(self, start: int, stop: int, names: list[str]) -> dict[str, np.ndarray]:
        """The arrays ``names`` over points [start, stop), filled chunk by chunk from the chunk files."""
        result: dict[str, np.ndarray] = {}
        for k, (a, b) in enumerate(self._bounds):
            if a >= stop or b <= start:
                continue
            lo, hi = max(a, start), min(b, stop)
            for name, part in self._run.read(k, names).items():
                if name not in result:
                    result[name] = np.empty(stop - start, dtype=part.dtype)
                result[name][lo - start:hi - start] = part[lo - a:hi - a]
        return result


@contextlib.contextmanager
def chunks_folder(path: str | os.PathLike | None) -> Iterator[Path]:
    """``path``, or where it is None a temporary folder removed on exit: where a sweep run for its result in memory
    keeps its chunks."""
    if path is not None:
        yield Path(path)
        return
    with tempfile.TemporaryDirectory() as folder:
        yield Path(folder)


# ----------------------------------------------------------------------------- memory
def physical_memory_bytes() -> int:
    """Physical memory of this machine [bytes]."""
    return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def check_memory(field: str, count: int, bytes_per_item: float, limit_bytes: float | None = None) -> float:
    """Refuse a sweep of ``count`` items that would need more than the memory limit; returns the estimate.

    The default limit is :data:`MEMORY_FRACTION` of the physical memory.
    """
    limit = MEMORY_FRACTION * physical_memory_bytes() if limit_bytes is None else float(limit_bytes)
    estimate = float(count) * float(bytes_per_item)
    if not estimate <= limit:
        share = f" ({MEMORY_FRACTION:g} of the physical memory)" if limit_bytes is None else ""
        raise InvalidInputError(
            field, f"{float(count):.4g} points",
            f"needs about {estimate / 1e9:.4g} GB ({bytes_per_item:g} bytes per point), more than the "
            f"{limit / 1e9:.4g} GB allowed{share}: use a coarser grid",
        )
    return estimate


def design_fields(design: Design) -> dict:
    """Every field of a :class:`~rss6_pin.Design` by name: the part of a sweep's fingerprint that names its design."""
    return {f.name: getattr(design, f.name) for f in dataclasses.fields(design)}


def chunk_bounds(count: int, size: int = POSES_PER_CHUNK) -> list[tuple[int, int]]:
    """[start, stop) index pairs that split ``count`` items into chunks of at most ``size``."""
    if count < 1:
        raise InvalidInputError("count", count, "a sweep needs at least one point")
    return [(start, min(start + size, count)) for start in range(0, count, size)]


# ----------------------------------------------------------------------------- chunk files
def _npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """``arrays`` as an .npz archive whose bytes depend on the arrays only (fixed entry dates)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_STORED) as archive:
        for key in sorted(arrays):
            entry = io.BytesIO()
            np.save(entry, np.asarray(arrays[key]), allow_pickle=False)
            archive.writestr(zipfile.ZipInfo(f"{key}.npy", date_time=(1980, 1, 1, 0, 0, 0)), entry.getvalue())
    return buffer.getvalue()


def _checksum(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 of the task's arrays as the chunk stores them."""
    return hashlib.sha256(_npz_bytes(arrays)).hexdigest()


def _write_chunk(path: Path, arrays: dict[str, np.ndarray], index: int, digest: str) -> None:
    """The chunk ``index`` of the sweep whose fingerprint has ``digest``: its arrays and its checks, fsynced."""
    checks = {"_index": np.array(index), "_fingerprint": np.array(digest), "_checksum": np.array(_checksum(arrays))}
    write_bytes_atomic(path, _npz_bytes({**arrays, **checks}), durable=True)


def _read_chunk(path: Path, index: int, digest: str) -> tuple[dict[str, np.ndarray] | None, str]:
    """(the chunk's arrays, "") if it reads and passes its checks, else (None, why not)."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            stored = {key: archive[key] for key in archive.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        return None, f"cannot be read ({type(exc).__name__}: {exc})"
    if any(name not in stored for name in CHECKS):
        return None, "has no checks (an older format)"
    arrays = {key: value for key, value in stored.items() if key not in CHECKS}
    if int(stored["_index"]) != index:
        return None, f"is chunk {int(stored['_index'])}, not {index}"
    if str(stored["_fingerprint"]) != digest:
        return None, "belongs to a sweep with other arguments"
    if str(stored["_checksum"]) != _checksum(arrays):
        return None, "fails its checksum"
    return arrays, ""


def _digest(fingerprint: dict) -> str:
    """SHA-256 of a fingerprint in its stored (strict JSON) form."""
    return hashlib.sha256(to_json(fingerprint).encode("utf-8")).hexdigest()


def _check_fingerprint(directory: Path, fingerprint: dict) -> None:
    path = directory / "fingerprint.json"
    wanted = json.loads(to_json(fingerprint))  # the form write_json_atomic stores
    if path.exists():
        stored = json.loads(path.read_text())
        if stored != wanted:
            differ = sorted(k for k in set(stored) | set(wanted) if stored.get(k) != wanted.get(k))
            shown = "; ".join(f"{k}: {stored.get(k)!r} then, {wanted.get(k)!r} now" for k in differ)
            raise InvalidInputError(
                "out", str(directory),
                f"holds chunks of a sweep with other arguments ({shown}); use another --out or delete it",
            )
    else:
        write_json_atomic(path, wanted)


# ----------------------------------------------------------------------------- running
def run_sweep(
    task: Task,
    arguments: Sequence[object],
    directory: str | os.PathLike,
    fingerprint: dict,
    executor: Executor | None = None,
    description: str = "sweep",
    kept: Sequence[str] | None = None,
) -> SweepRun:
    """Run ``task`` on every chunk argument, resuming from the chunks already in ``directory``.

    Parameters
    ----------
    task : callable
        A picklable function (module level, or a ``functools.partial`` of one) of one chunk argument,
        returning a dict of arrays; it must be deterministic.
    arguments : sequence
        One argument per chunk (picklable).
    directory : path
        Folder of this sweep; ``chunks/NNNNN.npz`` and ``fingerprint.json`` go there.
    fingerprint : dict
        JSON-serialisable description of everything the results depend on.
    executor : Executor, optional
        Default: :data:`~rss6_pin.analysis.executor.LOCAL`.
    description : str
        Label of the progress bar.
    kept : sequence of str, optional
        The arrays of each chunk the parent holds in memory (default: all); the others stay in the chunk files
        (:meth:`SweepRun.read`, :class:`Columns`), which bounds the parent's memory on a large grid.

    Raises
    ------
    InvalidInputError
        If ``directory`` holds a sweep of other arguments, or the scheduler cannot be reached.
    """
    executor = executor or LOCAL
    directory = Path(directory)
    (directory / "chunks").mkdir(parents=True, exist_ok=True)
    stored = {**fingerprint, "chunks": len(arguments), "format": CHUNK_FORMAT}
    _check_fingerprint(directory, stored)
    digest = _digest(stored)
    paths = [directory / "chunks" / f"{k:05d}.npz" for k in range(len(arguments))]
    names: list[str] = []

    def held(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not names:
            names.extend(sorted(arrays))
        return {key: np.asarray(value) for key, value in arrays.items() if kept is None or key in kept}

    chunks = {k: held(arrays) for k, arrays in _reusable_chunks(paths, digest, executor)}
    missing = [k for k in range(len(paths)) if k not in chunks]
    reused = len(chunks)
    if reused:
        message = f"{description}: reused {reused} of {len(paths)} chunks from {directory}"
        logger.info(message)
        executor.note(message)

    def keep(j: int, arrays: dict[str, np.ndarray]) -> None:
        k = missing[j]
        _write_chunk(paths[k], arrays, k, digest)
        chunks[k] = held(arrays)

    if missing:
        executor.map(task, [arguments[k] for k in missing], keep, f"{description} ({reused} reused)", unit="chunk",
                     initial=reused)
    return SweepRun(tuple(chunks[k] for k in range(len(paths))), computed=len(missing), reused=reused,
                    names=tuple(names), paths=tuple(paths), digest=digest)


def _reusable_chunks(paths: list[Path], digest: str, executor: Executor) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """(index, arrays) of each chunk already on disk that passes its checks, one at a time; each one that does not
    is named in a warning (it is computed again)."""
    for k, path in enumerate(paths):
        if not path.exists():
            continue
        arrays, reason = _read_chunk(path, k, digest)
        if arrays is None:
            message = f"chunk {path} {reason}: computing it again"
            logger.warning(message)
            executor.note(message)
        else:
            yield k, arrays
