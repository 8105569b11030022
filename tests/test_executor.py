"""The one executor: tasks run in this process, on a local pool or on Dask; a signal stops the job and its workers."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time

import psutil
import pytest

from rss6_pin.analysis import executor as ex
from rss6_pin.errors import ClusterError, InvalidInputError


def _square(x: int) -> int:
    return x * x


def _fail_on_three(x: int) -> int:
    if x == 3:
        raise InvalidInputError("x", x, "three is refused")
    time.sleep(0.05)
    return x


def _children() -> list[psutil.Process]:
    """This process's live descendants, without multiprocessing's resource tracker: the nanny-started Dask workers of
    one test start it, and it lives as long as this process, by design (it is not a worker)."""
    return [p for p in psutil.Process().children(recursive=True)
            if p.status() != psutil.STATUS_ZOMBIE and "multiprocessing.resource_tracker" not in " ".join(p.cmdline())]


@pytest.mark.parametrize("workers", [1, 2])
def test_every_task_runs_once_and_the_pool_leaves_no_process(workers) -> None:
    results = {}
    ex.Executor(workers=workers, progress=False).map(_square, list(range(10)), results.__setitem__, "squares")
    assert results == {k: k * k for k in range(10)}
    assert _children() == []


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failed_task_stops_the_pool_and_its_error_reaches_the_caller(workers) -> None:
    with pytest.raises(InvalidInputError, match="three is refused"):
        ex.Executor(workers=workers, progress=False).map(_fail_on_three, list(range(8)), lambda k, r: None, "fails")
    assert _children() == []


def test_tasks_submitted_while_others_finish_all_run_on_dask() -> None:
    distributed = pytest.importorskip("distributed")  # a test dependency ([test] extra): never skipped in CI
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=False,
                                  protocol="tcp://", dashboard_address=None) as cluster:
        executor = ex.Executor(scheduler=cluster.scheduler_address, progress=False)
        done = []
        with executor.pool("chain") as pool:
            pool.submit(_square, 2)
            while pool.running:
                for future in pool.finished():
                    done.append(future.result())
                    if len(done) < 4:
                        pool.submit(_square, done[-1] % 7)
    assert done == [4, 16, 4, 16]


def test_the_pool_says_when_dask_workers_run_blas_on_more_than_one_thread(capsys) -> None:
    """Workers in this process (processes=False) keep its BLAS at two threads: the pool names them on stderr; the
    nanny-started workers of the byte-for-byte test run at one (that test checks it)."""
    distributed = pytest.importorskip("distributed")
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=2, user_api="blas"), distributed.LocalCluster(
            host="127.0.0.1", n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
            dashboard_address=None) as cluster:
        if ex.blas_threads() < 2:
            pytest.fail("this machine's BLAS cannot run two threads, so no worker can be named")
        with ex.Executor(scheduler=cluster.scheduler_address).pool("blas") as pool:
            pool.submit(_square, 3)
            pool.finished()
    assert "1 Dask worker(s) run BLAS on 2 threads" in capsys.readouterr().err


def test_bad_executor_options_are_refused() -> None:
    with pytest.raises(InvalidInputError, match="workers = 0"):
        ex.Executor(workers=0)
    with pytest.raises(InvalidInputError, match="scheduler"):
        ex.Executor(scheduler=" ")


def test_an_unreachable_scheduler_fails_fast_with_a_clear_error() -> None:
    started = time.perf_counter()
    with pytest.raises(InvalidInputError, match=r"scheduler = 'tcp://127.0.0.1:9'.*cannot be reached within 2 s"):
        ex.connect("tcp://127.0.0.1:9", timeout_s=2.0)
    assert time.perf_counter() - started < 15.0  # the 2 s timeout plus Dask's start-up, not a hang


def _job_with_busy_workers(out) -> tuple[subprocess.Popen, list[psutil.Process]]:
    """``rss6 reproduce --quick --workers 2`` started, and its two workers once they are busy with their runs."""
    command = [sys.executable, "-c", "import sys; from rss6_pin.cli import main; sys.exit(main(sys.argv[1:]))",
               "reproduce", "--quick", "--workers", "2", "--out", str(out)]
    job = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": ""})
    parent = psutil.Process(job.pid)
    deadline = time.monotonic() + 120.0
    workers: list[psutil.Process] = []
    while len(workers) < 2 and time.monotonic() < deadline and job.poll() is None:
        time.sleep(0.2)
        workers = parent.children(recursive=True)
    if len(workers) < 2:
        job.kill()
        pytest.fail("the job's pool never started")
    time.sleep(1.0)  # the workers are busy with their first runs
    return job, parent.children(recursive=True)


def _survivors(workers: list[psutil.Process], timeout_s: float) -> list[int]:
    """The pids of ``workers`` still running (not zombies) after ``timeout_s``."""
    _, alive = psutil.wait_procs(workers, timeout=timeout_s)
    return [p.pid for p in alive if p.status() != psutil.STATUS_ZOMBIE]


@pytest.mark.parametrize("number", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_stops_the_job_and_every_worker_within_seconds(tmp_path, number) -> None:
    """``rss6 reproduce --quick --workers 2``, signalled once its two workers run: the parent exits (130, the
    CLI's "interrupted") within a few seconds and none of its processes survives it."""
    job, workers = _job_with_busy_workers(tmp_path / "out")
    try:
        job.send_signal(number)
        _, err = job.communicate(timeout=10.0)
    finally:
        if job.poll() is None:
            job.kill()
    assert job.returncode == 130, err[-2000:]
    assert "interrupted" in err
    assert _survivors(workers, 5.0) == [], "workers outlived the job"
    assert not (tmp_path / "out").exists() or not (tmp_path / "out" / "tables.json").exists()


def test_a_killed_parent_takes_its_workers_with_it(tmp_path) -> None:
    """SIGKILL of ``rss6 reproduce --quick --workers 2`` (no handler runs): the workers die within 3 s, by the
    parent-death signal, instead of running on as orphans holding the job's stdout."""
    job, workers = _job_with_busy_workers(tmp_path / "out")
    try:
        job.kill()
        job.communicate(timeout=10.0)
        assert _survivors(workers, 3.0) == [], "workers outlived their killed parent"
    finally:
        for process in workers:  # a failed run leaves no orphan behind either
            with contextlib.suppress(psutil.Error):
                process.kill()


def _sleep(seconds: float) -> float:
    time.sleep(seconds)
    return seconds


def test_an_address_that_is_not_a_dask_scheduler_is_named_within_seconds() -> None:
    """An HTTP server accepts the connection and never completes Dask's handshake: a ClusterError after the
    connect deadline, not a hang."""
    import http.server
    import threading

    from rss6_pin.errors import ClusterError

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args) -> None:  # the 400 it answers Dask's bytes with is expected
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    server.daemon_threads = True  # a handler stuck on Dask's bytes must not hold the shutdown
    threading.Thread(target=server.serve_forever, daemon=True).start()
    started = time.perf_counter()
    try:
        with pytest.raises(ClusterError, match="did not answer as a Dask scheduler"):
            ex.connect(f"tcp://127.0.0.1:{server.server_address[1]}", timeout_s=2.0)
    finally:
        server.shutdown()
    assert time.perf_counter() - started < 10.0


def test_a_cluster_without_workers_or_progress_stops_the_job_with_the_deadline() -> None:
    """--worker-timeout: a scheduler with no worker is named after the deadline; so is one whose tasks stop
    finishing (here a task longer than the deadline)."""
    distributed = pytest.importorskip("distributed")
    from rss6_pin.errors import ClusterError

    with distributed.LocalCluster(host="127.0.0.1", n_workers=0, processes=False, protocol="tcp://",
                                  dashboard_address=None) as cluster:
        executor = ex.Executor(scheduler=cluster.scheduler_address, progress=False, worker_timeout_s=1.0)
        with pytest.raises(ClusterError, match="has no worker after 1 s"), executor.pool("none"):
            pass
    with distributed.LocalCluster(host="127.0.0.1", n_workers=1, threads_per_worker=1, processes=False,
                                  protocol="tcp://", dashboard_address=None) as cluster:
        executor = ex.Executor(scheduler=cluster.scheduler_address, progress=False, worker_timeout_s=1.0)
        with pytest.raises(ClusterError, match="finished no task in 1 s"), executor.pool("stalled") as pool:
            pool.submit(_sleep, 3.0)
            pool.finished()
    with pytest.raises(InvalidInputError, match="worker_timeout_s"):
        ex.Executor(worker_timeout_s=0.0)


def test_sweeps_give_the_same_bytes_in_this_process_on_a_local_pool_and_on_dask(tmp_path) -> None:
    """singularity --quick and a design sweep (whose model-error bound a two-thread BLAS moved by 5e-4 N·m, and the
    nearest singularity's search by 1e-9 m) on three executors: this process with BLAS at two threads, a local pool
    of two workers forked with BLAS at one, a Dask cluster of two nanny-started worker processes; every task runs
    with BLAS at one thread (ex.one_blas_thread in the first two, the nanny's OPENBLAS_NUM_THREADS=1 on Dask), so
    their files are byte for byte the same (without it the first two differ)."""
    distributed = pytest.importorskip("distributed")  # a test dependency ([test] extra): never skipped in CI
    from threadpoolctl import threadpool_limits

    from rss6_pin.analysis.sweeps import design as ds
    from rss6_pin.analysis.sweeps import singularity as ss

    config = tmp_path / "sweep.toml"
    config.write_text('method = "lhs"\nsamples = 2\nseed = 0\n[fields.r_p]\nrange = [0.13, 0.16]\n')
    sweep = ds.load_config(config, ds.QUICK_METRICS)

    def run(executor: ex.Executor, label: str) -> dict[str, bytes]:
        ss.run_singularity(tmp_path / f"s-{label}", None, ss.QUICK, executor)
        ds.run_design_sweep(tmp_path / f"d-{label}", None, sweep, executor)
        summary = json.loads((tmp_path / f"s-{label}" / "summary.json").read_text())
        summary.pop("runtime_s")
        return {"singularity": json.dumps(summary).encode(),
                "designs": (tmp_path / f"d-{label}" / "designs.parquet").read_bytes()}

    with threadpool_limits(limits=2, user_api="blas"):
        here = run(ex.Executor(workers=1, progress=False), "here")
    with threadpool_limits(limits=1, user_api="blas"):
        local = run(ex.Executor(workers=2, progress=False), "local")
    with distributed.LocalCluster(host="127.0.0.1", n_workers=2, threads_per_worker=1, processes=True,
                                  protocol="tcp://", dashboard_address=None) as cluster:
        assert all(n == 1 for n in cluster.get_client().run(ex.blas_threads).values())
        dask = run(ex.Executor(scheduler=cluster.scheduler_address, progress=False), "dask")
    assert here == local == dask


def test_a_lost_scheduler_is_named_as_lost_and_stops_the_pool_within_seconds() -> None:
    """A scheduler killed while its workers run the pool's tasks: the pool stops with a ClusterError that says the
    scheduler was lost (not a traceback), within seconds."""
    pytest.importorskip("distributed")  # a test dependency ([test] extra): never skipped in CI
    with socket.socket() as probe:  # a free port
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port),
            "--no-dashboard"]
    scheduler = subprocess.Popen(dask, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        executor = ex.Executor(scheduler=address, progress=False, worker_timeout_s=60.0)
        with pytest.raises(ClusterError, match="was lost with 2 tasks running"):
            with executor.pool("sleeps") as pool:
                for _ in range(2):
                    pool.submit(time.sleep, 30.0)
                time.sleep(2.0)  # the worker has started the first
                scheduler.kill()
                started = time.monotonic()
                pool.finished()
        assert time.monotonic() - started < 15.0
    finally:
        for process in (scheduler, worker):
            process.kill()
            process.wait()


def test_a_signal_noted_as_the_pool_finishes_still_stops_the_job() -> None:
    """SIGTERM after the last task is collected, while the pool shuts down normally: the job stops (the signal is
    not lost with the pool's handler) and no worker is left."""
    with pytest.raises(KeyboardInterrupt, match="SIGTERM"):
        with ex.Executor(workers=2, progress=False).pool("one") as pool:
            pool.submit(_square, 3)
            pool.finished()
            os.kill(os.getpid(), signal.SIGTERM)  # noted by the pool's handler, acted on at its exit
            time.sleep(0.1)
    assert _children() == []
