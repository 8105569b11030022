"""The one executor of the jobs: a local process pool or a Dask cluster, with progress and a clean stop.

Every parallel part of a job (the sweeps' chunks, the reproduction's runs and figures, the model-error
search's refinements) hands picklable tasks to an :class:`Executor` through :meth:`Executor.pool` (tasks
submitted while earlier ones finish) or :meth:`Executor.map` (a fixed list).  Three ways to run them:

- ``workers == 1``: in this process, one after the other (no pool, no pickling);
- ``workers > 1`` (default: every core): a local process pool, forked (``spawn`` would re-import the
  caller's main module, which a script without a ``__main__`` guard cannot survive); the workers ignore
  SIGINT and keep the default SIGTERM, so that the parent alone decides when they stop;
- ``scheduler``: a Dask distributed cluster at that address (the tasks must not rely on the parent's files).

A tqdm bar (with its ETA) on stderr counts the finished tasks.  While a pool runs, SIGINT and SIGTERM are noted
and raise :class:`KeyboardInterrupt` in the parent at the pool's next poll (within :data:`POLL_S`, never inside a
lock of ``concurrent.futures``); on that or any other exception the pool cancels its
queued tasks, terminates its workers and waits for them (or cancels the tasks on the cluster), so that no
worker outlives the job; a local worker also dies with its parent when the parent is killed outright (SIGKILL), by
the parent-death signal on Linux or a watchdog elsewhere.
"""

from __future__ import annotations

import ctypes
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from types import TracebackType

from tqdm import tqdm

from rss6_pin.errors import ClusterError, InvalidInputError

#: Seconds to wait for a Dask scheduler before giving up (an unreachable address fails this fast).
SCHEDULER_TIMEOUT_S = 5.0
#: Seconds a Dask cluster may take to show its first worker, and then between two finished tasks, by default: a
#: task of these jobs takes seconds, so minutes without one mean the workers are gone.
WORKER_TIMEOUT_S = 300.0
#: Seconds a terminated worker is given to exit before it is killed.
STOP_TIMEOUT_S = 2.0


@dataclass(frozen=True)
class Executor:
    """Where the tasks of a job run.

    Parameters
    ----------
    workers : int or None
        Local processes (default: every core); 1 runs the tasks in this process.
    scheduler : str or None
        Address of a Dask distributed scheduler (``tcp://host:8786``); overrides ``workers``.
    progress : bool
        Show a tqdm progress bar (with its ETA) and the job's notes on stderr.
    worker_timeout_s : float
        On a Dask cluster: how long to wait for its first worker, and then for each next finished task, before
        the job stops with :class:`~rss6_pin.errors.ClusterError` (its finished chunks kept).
    """

    workers: int | None = None
    scheduler: str | None = None
    progress: bool = True
    worker_timeout_s: float = WORKER_TIMEOUT_S

    def __post_init__(self) -> None:
        if self.workers is not None and (isinstance(self.workers, bool) or int(self.workers) != self.workers
                                         or self.workers < 1):
            raise InvalidInputError("workers", self.workers, "must be an integer >= 1")
        if self.scheduler is not None and not str(self.scheduler).strip():
            raise InvalidInputError("scheduler", self.scheduler, "must be a scheduler address")
        if not (isinstance(self.worker_timeout_s, (int, float)) and math.isfinite(self.worker_timeout_s)
                and self.worker_timeout_s > 0):
            raise InvalidInputError("worker_timeout_s", self.worker_timeout_s, "must be a finite number of seconds > 0")

    @property
    def slots(self) -> int:
        """How many tasks run at once locally (a Dask cluster decides its own)."""
        return self.workers or os.cpu_count() or 1

    def pool(self, description: str, unit: str = "task", total: int | None = None, initial: int = 0,
             tasks: int | None = None) -> Pool:
        """A :class:`Pool` to use in a ``with`` block; its bar counts ``unit`` up to ``total`` (or as submitted).

        ``tasks``, when known, caps the local workers (a single task runs in this process).
        """
        return Pool(self, description, unit, total, initial, tasks)

    def map(self, function: Callable, arguments: Sequence[object], on_result: Callable[[int, object], None],
            description: str, unit: str = "task", initial: int = 0) -> None:
        """Call ``on_result(k, function(arguments[k]))`` in this process for every k, in the order they finish."""
        with self.pool(description, unit, len(arguments) + initial, initial, tasks=len(arguments)) as pool:
            index = {pool.submit(function, argument): k for k, argument in enumerate(arguments)}
            while pool.running:
                for future in pool.finished():
                    on_result(index.pop(future), future.result())

    def note(self, message: str) -> None:
        """Print a line of the job's progress on stderr (above any bar), if progress is shown."""
        if self.progress:
            tqdm.write(message, file=sys.stderr)


#: The default executor: a process pool on every core, with a progress bar.
LOCAL = Executor()
#: Everything in this process, silently (nested searches, tests).
SERIAL = Executor(workers=1, progress=False)


class Pool:
    """Tasks running on an :class:`Executor`'s workers: submit, collect what finished, stop cleanly.

    ``submit`` returns a future (``concurrent.futures`` or Dask); with one worker the task runs at once and
    the future is already done.  Leaving the ``with`` block waits for nothing on success; on an exception
    (SIGINT, SIGTERM, a failed task) it cancels the queued tasks and stops the workers first.
    """

    def __init__(self, executor: Executor, description: str, unit: str, total: int | None, initial: int,
                 tasks: int | None) -> None:
        self.executor, self.description, self.unit, self.total, self.initial = (executor, description, unit, total,
                                                                                initial)
        self.slots = executor.slots if tasks is None else max(1, min(executor.slots, tasks))  # on Dask: its threads
        self.running: dict = {}  # future -> None, in submission order
        self._local: ProcessPoolExecutor | None = None
        self._client = None
        self._bar: tqdm | None = None
        self._grows = total is None  # the bar's total counts the tasks submitted so far
        self._signals: dict[int, object] = {}  # the handlers this pool replaced
        self._signalled: int | None = None  # SIGINT or SIGTERM received while it ran

    def __enter__(self) -> Pool:
        executor = self.executor
        if executor.scheduler is not None:
            self._client = connect(executor.scheduler)
            try:
                self._client.wait_for_workers(1, timeout=executor.worker_timeout_s)
            except TimeoutError as exc:
                self._client.close()
                raise ClusterError(executor.scheduler, f"has no worker after {executor.worker_timeout_s:g} s "
                                   "(--worker-timeout): start workers with dask worker ADDRESS") from exc
            threads = sum(w.get("nthreads", 1) for w in self._client.scheduler_info()["workers"].values())
            self.slots = max(1, threads)
            self._note_multithreaded_blas()
        elif self.slots > 1:
            context = multiprocessing.get_context(
                "fork" if "fork" in multiprocessing.get_all_start_methods() else None)
            self._local = ProcessPoolExecutor(self.slots, mp_context=context, initializer=_worker_signals,
                                              initargs=(os.getpid(),))
        if self._client is not None or self._local is not None:
            self._catch_signals()
        return self

    def _note_multithreaded_blas(self) -> None:
        """Say which Dask workers run BLAS on more than one thread: their files may differ from a local run's in the
        last bits (see :func:`one_blas_thread`)."""
        many = {worker: n for worker, n in self._client.run(blas_threads).items() if n > 1}
        if many:
            self.executor.note(f"{len(many)} Dask worker(s) run BLAS on {max(many.values())} threads "
                               f"({', '.join(sorted(many))}): their results may differ from a local run's in the "
                               "last bits; start them with OPENBLAS_NUM_THREADS=1 (a nanny does)")

    def submit(self, function: Callable, *args) -> Future:
        """Run ``function(*args)`` on a worker; the returned future is also collected by :meth:`finished`."""
        self._stop_if_signalled()
        if self._client is not None:
            future = self._client.submit(one_blas_thread, function, *args, pure=False)
        elif self._local is not None:
            future = self._local.submit(one_blas_thread, function, *args)
        else:
            future = Future()
            try:
                future.set_result(one_blas_thread(function, *args))
            except Exception as exc:
                future.set_exception(exc)
        self.running[future] = None
        self._show_submitted()
        return future

    def finished(self) -> list:
        """Wait until at least one task is done; the done futures (no longer running), in submission order."""
        if not self.running:
            return []
        if self._client is not None:
            from distributed import wait as dask_wait
            from distributed.client import FuturesCancelledError

            deadline = time.monotonic() + self.executor.worker_timeout_s
            done = set()
            while not done:
                self._stop_if_signalled()
                if time.monotonic() > deadline:
                    raise ClusterError(self.executor.scheduler, f"finished no task in "
                                       f"{self.executor.worker_timeout_s:g} s (--worker-timeout): its workers are "
                                       "gone or stalled")
                try:
                    done = dask_wait(list(self.running), timeout=POLL_S, return_when="FIRST_COMPLETED").done
                except TimeoutError:
                    continue
                except FuturesCancelledError as exc:  # the scheduler is gone: every task it held is cancelled
                    what = "was lost" if "connection-lost" in str(exc) else "cancelled its tasks"
                    raise ClusterError(self.executor.scheduler, f"{what} with {len(self.running)} tasks running "
                                       "(the finished ones are kept: the same command resumes from them)") from exc
        else:
            done = set()
            while not done:
                self._stop_if_signalled()
                done = wait(list(self.running), timeout=POLL_S, return_when=FIRST_COMPLETED).done
        ordered = [future for future in self.running if future in done]
        for future in ordered:
            del self.running[future]
        if self._bar is not None:
            self._bar.update(len(ordered))
        return ordered

    def _show_submitted(self) -> None:
        # Created after the first submission: a local pool forks its workers then, before tqdm starts a thread.
        if self._bar is None:
            self._bar = tqdm(total=self.total, initial=self.initial, desc=self.description, unit=self.unit,
                             disable=not self.executor.progress, dynamic_ncols=True)
            if self._grows:
                self._bar.total = self.initial
        if self._grows:
            self._bar.total += 1
            self._bar.refresh()

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        held = self._hold_signals() if kind is not None else None  # a second Ctrl-C must not cut the stop short
        try:
            if self._client is not None:
                if kind is not None:
                    self._client.cancel(list(self.running))
                self._client.close()
            elif self._local is not None:
                if kind is None:
                    self._local.shutdown(wait=True)
                else:
                    _stop(self._local)
        finally:
            self.running.clear()
            if self._bar is not None:
                self._bar.close()
            for number, handler in self._signals.items():
                signal.signal(number, handler)
            if held is not None:
                signal.pthread_sigmask(signal.SIG_SETMASK, held)
        if kind is None:  # a signal noted after the last poll, while the pool finished: the job stops here
            self._stop_if_signalled()

    def _hold_signals(self) -> set | None:
        """Block SIGINT and SIGTERM while the workers stop (delivered afterwards); the previous mask, or None."""
        if self._local is None or threading.current_thread() is not threading.main_thread():
            return None
        return signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})

    def _catch_signals(self) -> None:
        """While the pool runs, SIGINT and SIGTERM are noted, and the pool stops at its next :meth:`submit` or
        :meth:`finished` poll (within :data:`POLL_S`): a KeyboardInterrupt raised anywhere could leave a lock of
        ``concurrent.futures`` held and the stop waiting on it for good.  Signal handlers: main thread only."""
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                self._signals[number] = signal.signal(number, self._note_signal)

    def _note_signal(self, number: int, frame: object) -> None:
        self._signalled = number

    def _stop_if_signalled(self) -> None:
        if self._signalled is not None:
            raise KeyboardInterrupt(f"signal {signal.Signals(self._signalled).name}")


def one_blas_thread(function: Callable, *args):
    """``function(*args)`` with BLAS limited to one thread (threadpoolctl), where this thread can set it.

    A matrix product split over threads sums in another order and differs in its last bits, and a search that
    compares such values (the model-error bound's, the nearest singularity's SLSQP) can then take another path: a task
    must give the same bytes in this process and in a local worker, whatever ``OPENBLAS_NUM_THREADS`` says.  The tasks
    are the parallel unit; BLAS threads would only compete with them.

    OpenBLAS takes the limit only from a process's main thread (measured with its pthreads build, 0.3.30): a Dask
    worker runs its tasks in other threads, so its BLAS keeps the count it started with.  A nanny-started worker starts
    with ``OPENBLAS_NUM_THREADS=1`` (Dask's ``distributed.nanny.pre-spawn-environ``); :func:`blas_threads` lets
    the pool say when a worker does not.
    """
    from threadpoolctl import threadpool_limits  # lazy: it inspects the loaded libraries

    with threadpool_limits(limits=1, user_api="blas"):
        return function(*args)


def blas_threads() -> int:
    """The most threads any BLAS loaded in this process runs on (1 when none is loaded)."""
    from threadpoolctl import threadpool_info

    return max([lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"], default=1)


def _worker_signals(parent_pid: int) -> None:
    """In a worker: ignore SIGINT (a terminal sends it to the whole group), die on SIGTERM, and die with the parent
    whatever kills it (SIGKILL included, which no handler of the parent sees): on Linux the kernel sends the worker
    SIGTERM when its parent exits (``prctl(PR_SET_PDEATHSIG)``); elsewhere a watchdog thread polls the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if not _parent_death_signal(signal.SIGTERM):
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)


#: prctl's option that arms the parent-death signal (linux/prctl.h).
PR_SET_PDEATHSIG = 1
#: How often a waiting pool looks for a signal, and the portable watchdog at the parent [s].
POLL_S = 0.2
#: How often the portable watchdog looks at the parent [s].
WATCHDOG_S = 0.5


def _parent_death_signal(number: int) -> bool:
    """Ask the kernel to send ``number`` to this process when its parent exits; False where it cannot (not Linux)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(number), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int) -> None:
    """Exit this worker as soon as its parent is gone (it is then re-parented, so getppid changes)."""
    while os.getppid() == parent_pid:
        time.sleep(WATCHDOG_S)
    os._exit(1)


def _stop(pool: ProcessPoolExecutor) -> None:
    """Cancel the queued tasks, terminate the workers and wait for them (killing any that lingers)."""
    processes = list((pool._processes or {}).values())  # the public API offers no way to stop a running task
    for process in processes:
        process.terminate()
    call_queue = getattr(pool, "_call_queue", None)
    if call_queue is not None:  # its feeder thread must not wait at exit on a pipe no worker reads any more
        call_queue.cancel_join_thread()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(STOP_TIMEOUT_S)
        if process.is_alive():
            process.kill()
            process.join()


def connect(address: str, timeout_s: float = SCHEDULER_TIMEOUT_S):
    """A ``distributed.Client`` of the scheduler at ``address``, or a clear error within about ``timeout_s``.

    The client is made in a thread given ``timeout_s`` and two seconds more: a server that accepts the connection
    but is not a Dask scheduler (an HTTP or SSH server) never completes Dask's handshake, and would otherwise hold
    the job for good.
    """
    try:
        from distributed import Client
    except ImportError as exc:
        raise InvalidInputError("scheduler", address,
                                "needs Dask distributed: pip install 'rss6-pin[distributed]'") from exc
    outcome: dict = {}

    def attempt() -> None:
        try:
            outcome["client"] = Client(address, timeout=f"{timeout_s}s")
        except Exception as exc:  # reported below, with the address
            outcome["error"] = exc

    thread = threading.Thread(target=attempt, name="rss6-dask-connect", daemon=True)
    thread.start()
    thread.join(timeout_s + 2.0)
    if thread.is_alive():
        raise ClusterError(address, f"accepted the connection but did not answer as a Dask scheduler within "
                           f"{timeout_s + 2.0:g} s (is it one? an HTTP or SSH server would do this)")
    error = outcome.get("error")
    if error is not None:
        raise InvalidInputError("scheduler", address, f"cannot be reached within {timeout_s:g} s "
                                f"({type(error).__name__}: {error})") from error
    return outcome["client"]
