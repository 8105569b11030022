"""One code path for every sweep: chunks run by an executor, each finished chunk kept on disk.

A sweep is a picklable function ``task(chunk_argument) -> dict[str, ndarray]`` and a list of chunk
arguments.  :func:`run_sweep` computes the chunks that are not yet in ``DIR/chunks/`` either on a local
process pool (``workers``; one worker runs in this process) or on a Dask distributed cluster
(``scheduler``, the address of a ``distributed`` scheduler).  The parent process writes every finished
chunk atomically as ``DIR/chunks/NNNNN.npz`` (a zip whose entries carry a fixed date, so that the same
arrays always give the same bytes), so that

- the results are identical bit for bit in both modes (same function, same arguments, same writer);
- an interrupted sweep loses only the chunks that were running: rerunning it reuses the others;
- ``DIR/fingerprint.json`` records the arguments of the sweep, and a rerun with other arguments is
  refused, naming what differs, rather than mixed with the old chunks.

The memory a sweep needs is estimated before it starts (:func:`check_memory`) and an absurd grid is
refused with the figure.
"""

from __future__ import annotations

import io
import json
import logging
import os
import sys
import zipfile
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from rss6_pin.errors import InvalidInputError
from rss6_pin.files import write_bytes_atomic, write_json_atomic

logger = logging.getLogger(__name__)

#: Seconds to wait for a Dask scheduler before giving up (an unreachable address fails this fast).
SCHEDULER_TIMEOUT_S = 5.0
#: A sweep may plan to use at most this fraction of the machine's physical memory.
MEMORY_FRACTION = 0.5
#: Poses per chunk of the pose sweeps: large enough for NumPy to amortise its overhead, small enough
#: that an interrupted sweep loses little and that both cores get many chunks.
POSES_PER_CHUNK = 100_000

#: Recorded in every fingerprint: bump it when a task's output changes, so that old chunks are refused.
CHUNK_FORMAT = 2

Task = Callable[[object], dict[str, np.ndarray]]


@dataclass(frozen=True)
class Executor:
    """Where the chunks run.

    Parameters
    ----------
    workers : int or None
        Local processes (default: every core); 1 runs the chunks in this process.
    scheduler : str or None
        Address of a Dask distributed scheduler (``tcp://host:8786``); overrides ``workers``.
    progress : bool
        Show a tqdm progress bar (with its ETA) on stderr.
    """

    workers: int | None = None
    scheduler: str | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        if self.workers is not None and (isinstance(self.workers, bool) or int(self.workers) != self.workers
                                         or self.workers < 1):
            raise InvalidInputError("workers", self.workers, "must be an integer >= 1")
        if self.scheduler is not None and not str(self.scheduler).strip():
            raise InvalidInputError("scheduler", self.scheduler, "must be a scheduler address")


#: The default executor: a process pool on every core, with a progress bar.
LOCAL = Executor()


@dataclass(frozen=True)
class SweepRun:
    """The chunks of a finished sweep, in order, and how many were computed or reused."""

    chunks: tuple[dict[str, np.ndarray], ...]
    computed: int
    reused: int

    def concatenated(self) -> dict[str, np.ndarray]:
        """Every array of every chunk joined along its first axis."""
        return {key: np.concatenate([c[key] for c in self.chunks]) for key in self.chunks[0]}


# ----------------------------------------------------------------------------- grids
@dataclass(frozen=True)
class Grid:
    """A regular grid in d coordinates: point (i_1..i_d) is lo + i * step, i_k < counts[k] (C order)."""

    lo: tuple[float, ...]
    step: tuple[float, ...]
    counts: tuple[int, ...]

    @classmethod
    def over(cls, field: str, ranges: Sequence[Sequence[float]], step: Sequence[float] | float) -> Grid:
        """The grid from ``lo`` to ``hi`` (included when it falls on the grid) of each (lo, hi) range.

        Raises
        ------
        InvalidInputError
            For a range that is empty, inverted or not finite, or a step that is not > 0.
        """
        bounds = np.asarray(ranges, dtype=float)
        if bounds.ndim != 2 or bounds.shape[1] != 2:
            raise InvalidInputError(field, np.asarray(ranges).tolist(), "must be a list of [lo, hi] pairs")
        steps = np.broadcast_to(np.asarray(step, dtype=float), (len(bounds),))
        for k, ((lo, hi), h) in enumerate(zip(bounds, steps, strict=True)):
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise InvalidInputError(f"{field}[{k}]", [float(lo), float(hi)],
                                        "is empty or inverted: need finite lo < hi")
            if not (np.isfinite(h) and h > 0.0):
                raise InvalidInputError(f"{field} step", float(h), "must be finite and > 0")
        counts = np.floor((bounds[:, 1] - bounds[:, 0]) / steps + 1e-9).astype(np.int64) + 1
        return cls(tuple(bounds[:, 0].tolist()), tuple(steps.tolist()), tuple(int(c) for c in counts))

    @property
    def size(self) -> int:
        return int(np.prod(self.counts, dtype=np.float64))

    def axis(self, k: int) -> np.ndarray:
        """The coordinates of axis ``k``, shape (counts[k],)."""
        return self.lo[k] + self.step[k] * np.arange(self.counts[k])

    def points(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Coordinates of the points with flat (C-order) indices start..stop−1, shape (n, d)."""
        index = np.unravel_index(np.arange(start, self.size if stop is None else stop), self.counts)
        return np.asarray(self.lo) + np.stack(index, axis=1) * np.asarray(self.step)

    def to_dict(self) -> dict:
        return {"lo": list(self.lo), "step": list(self.step), "counts": list(self.counts)}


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


def _write_chunk(path: Path, arrays: dict[str, np.ndarray]) -> None:
    write_bytes_atomic(path, _npz_bytes(arrays))


def _read_chunk(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


def _check_fingerprint(directory: Path, fingerprint: dict) -> None:
    path = directory / "fingerprint.json"
    wanted = json.loads(json.dumps(fingerprint))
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
    executor: Executor = LOCAL,
    description: str = "sweep",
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
    executor : Executor
    description : str
        Label of the progress bar.

    Raises
    ------
    InvalidInputError
        If ``directory`` holds a sweep of other arguments, or the scheduler cannot be reached.
    """
    directory = Path(directory)
    (directory / "chunks").mkdir(parents=True, exist_ok=True)
    _check_fingerprint(directory, {**fingerprint, "chunks": len(arguments), "format": CHUNK_FORMAT})
    paths = [directory / "chunks" / f"{k:05d}.npz" for k in range(len(arguments))]
    missing = [k for k, path in enumerate(paths) if not path.exists()]
    reused = len(paths) - len(missing)
    if reused:
        message = f"{description}: reused {reused} of {len(paths)} chunks from {directory}"
        logger.info(message)
        if executor.progress:
            tqdm.write(message, file=sys.stderr)
    bar = tqdm(total=len(paths), initial=reused, desc=f"{description} ({reused} reused)", unit="chunk",
               disable=not executor.progress, dynamic_ncols=True)
    try:
        if missing:
            run = _run_dask if executor.scheduler is not None else _run_local
            run(task, arguments, missing, paths, executor, bar)
    finally:
        bar.close()
    return SweepRun(tuple(_read_chunk(path) for path in paths), computed=len(missing), reused=reused)


def _run_local(task: Task, arguments, missing, paths, executor: Executor, bar) -> None:
    workers = min(executor.workers or os.cpu_count() or 1, len(missing))
    if workers == 1:
        for k in missing:
            _write_chunk(paths[k], task(arguments[k]))
            bar.update()
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        running = {pool.submit(task, arguments[k]): k for k in missing}
        try:
            while running:
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    _write_chunk(paths[running.pop(future)], future.result())
                    bar.update()
        finally:
            for future in running:
                future.cancel()


def executor_from_args(args) -> Executor:
    """The :class:`Executor` of the CLI options ``--workers`` and ``--scheduler``."""
    return Executor(workers=args.workers, scheduler=args.scheduler, progress=True)


def connect(address: str, timeout_s: float = SCHEDULER_TIMEOUT_S):
    """A ``distributed.Client`` of the scheduler at ``address``, or a clear error within ``timeout_s``."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise InvalidInputError("scheduler", address,
                                "needs Dask distributed: pip install 'rss6-pin[distributed]'") from exc
    try:
        return Client(address, timeout=f"{timeout_s}s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InvalidInputError("scheduler", address,
                                f"cannot be reached within {timeout_s:g} s ({type(exc).__name__}: {exc})") from exc


def _run_dask(task: Task, arguments, missing, paths, executor: Executor, bar) -> None:
    from distributed import as_completed

    with connect(executor.scheduler) as client:
        futures = {client.submit(task, arguments[k], pure=False): k for k in missing}
        try:
            for future in as_completed(futures):
                _write_chunk(paths[futures[future]], future.result())
                bar.update()
        finally:
            client.cancel(list(futures))
