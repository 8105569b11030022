"""A sweep killed as an operator's tools kill it: SIGKILL, SIGTERM (``timeout``, Slurm) or SIGINT (a terminal), at
several moments of its run.

Each trial reruns ``rss6 workspace --quick --workers 2`` into a copy of the folder of a finished earlier run, and
signals it at one of three moments (each signal at two): before its pool starts, while the pool's first chunks run,
and later.  The job must stop within 2 s of SIGTERM or SIGINT, no process of it may be left 3 s later, the earlier
run's files must be as they were, byte for byte, and a rerun must finish with the earlier run's numbers.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

COMMAND = ["workspace", "--quick", "--workers", "2"]
#: When the signal is sent: seconds after the job's pool has started its workers (None: 0.3 s after the launch,
#: before any pool).  Each signal is sent at two of them (:data:`TRIALS`): every signal mid-run, and each moment
#: with two signals, which keeps the harness within a minute.
MOMENTS = {"before the pool": None, "first chunks": 0.5, "later": 2.0}
SIGNALS = {"SIGKILL": signal.SIGKILL, "SIGTERM": signal.SIGTERM, "SIGINT": signal.SIGINT}
TRIALS = [("SIGKILL", "first chunks"), ("SIGKILL", "later"), ("SIGTERM", "before the pool"),
          ("SIGTERM", "first chunks"), ("SIGINT", "before the pool"), ("SIGINT", "later")]


def _launch(out: Path) -> subprocess.Popen:
    command = [sys.executable, "-c", "import sys; from rss6_pin.cli import main; sys.exit(main(sys.argv[1:]))",
               *COMMAND, "--out", str(out)]
    return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": ""})


def _files(folder: Path) -> dict[str, bytes]:
    """Every file of a run's set (its chunks aside: a killed rerun keeps them to resume from)."""
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*")
            if p.is_file() and "chunks" not in p.relative_to(folder).parts}


def _numbers(folder: Path) -> dict:
    summary = json.loads((folder / "summary.json").read_text())
    summary.pop("runtime_s")
    return summary


@pytest.fixture(scope="module")
def earlier(tmp_path_factory) -> Path:
    """The folder of a finished earlier run."""
    folder = tmp_path_factory.mktemp("earlier") / "workspace"
    job = _launch(folder)
    _, err = job.communicate(timeout=300)
    assert job.returncode == 0, err[-2000:]
    return folder


@pytest.mark.parametrize(("name", "moment"), TRIALS)
def test_a_signalled_sweep_leaves_no_process_and_the_earlier_results_whole(earlier, tmp_path, name, moment):
    out = tmp_path / "workspace"
    shutil.copytree(earlier, out)
    before = _files(out)
    job = _launch(out)
    parent, seen = psutil.Process(job.pid), []
    try:
        if MOMENTS[moment] is None:
            time.sleep(0.3)
        else:
            deadline = time.monotonic() + 120.0
            while len(seen) < 2 and time.monotonic() < deadline and job.poll() is None:
                time.sleep(0.05)
                seen = parent.children(recursive=True)
            assert len(seen) >= 2, "the job's pool never started"
            time.sleep(MOMENTS[moment])
        seen = {p.pid: p for p in [*seen, *parent.children(recursive=True)]}.values()
        assert job.poll() is None, "the job ended before the signal: a later moment is no longer mid-run"
        job.send_signal(SIGNALS[name])
        sent = time.monotonic()
        job.communicate(timeout=10.0)
        if name != "SIGKILL":  # the job's own stop: the queued chunks cancelled, the workers stopped
            assert time.monotonic() - sent < 2.0, "the job took more than 2 s to stop"
        _, alive = psutil.wait_procs(list(seen), timeout=3.0)
        assert [p.pid for p in alive if p.status() != psutil.STATUS_ZOMBIE] == [], "a process outlived the job"
    finally:
        for process in [parent, *seen]:
            try:
                process.kill()
            except psutil.Error:
                pass
    assert job.returncode != 0
    assert _files(out) == before, "the earlier run's files changed"
    if name == "SIGKILL" and moment == "later":  # the rerun resumes from the chunks the killed run kept
        rerun = _launch(out)
        _, err = rerun.communicate(timeout=300)
        assert rerun.returncode == 0, err[-2000:]
        assert _numbers(out) == _numbers(earlier)
