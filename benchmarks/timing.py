"""Timing helpers shared by the benchmarks: a subject against a peer, interleaved, in the same run."""

from __future__ import annotations

import gc
import importlib.util
import math
import os
import platform
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class Subject:
    """Something to time: each ``call()`` does ``units`` units of work (plant steps, periods, states...)."""

    label: str
    call: Callable[[], object]
    units: int = 1


@dataclass(frozen=True)
class Row:
    """Seconds per unit of a subject and of its peer (medians), and the median per-repeat ratio."""

    subject: str
    subject_s: float
    peer: str
    peer_s: float
    ratio: float
    target: str = ""


def _calls_per_repeat(call: Callable[[], object], min_repeat_s: float) -> int:
    call()  # warm-up (first-call allocations, caches)
    start = time.perf_counter()
    call()
    return max(1, math.ceil(min_repeat_s / max(time.perf_counter() - start, 1e-9)))


def measure(subject: Subject, peer: Subject, repeats: int, min_repeat_s: float, target: str = "") -> Row:
    """Time ``subject`` and ``peer`` in alternating repeats of at least ``min_repeat_s`` each (GC off)."""
    cases = (subject, peer)
    numbers = [_calls_per_repeat(case.call, min_repeat_s) for case in cases]
    seconds = np.empty((repeats, 2))
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for k in range(repeats):
            for j in (0, 1) if k % 2 == 0 else (1, 0):
                call, number = cases[j].call, numbers[j]
                start = time.perf_counter()
                for _ in range(number):
                    call()
                seconds[k, j] = (time.perf_counter() - start) / (number * cases[j].units)
    finally:
        if gc_was_enabled:
            gc.enable()
    return Row(subject.label, float(np.median(seconds[:, 0])), peer.label, float(np.median(seconds[:, 1])),
               float(np.median(seconds[:, 0] / seconds[:, 1])), target)


def format_time(seconds: float) -> str:
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6)):
        if seconds >= scale:
            return f"{seconds / scale:7.2f} {unit}"
    return f"{seconds / 1e-9:7.1f} ns"


def print_table(title: str, rows: Sequence[Row]) -> None:
    width = max(len(r.subject) for r in rows), max(len(r.peer) for r in rows)
    print(f"\n{title}")
    print(f"{'subject':<{width[0]}}  {'time/unit':>10}  {'peer':<{width[1]}}  {'peer time':>10}  {'ratio':>7}  target")
    for r in rows:
        print(f"{r.subject:<{width[0]}}  {format_time(r.subject_s):>10}  {r.peer:<{width[1]}}  "
              f"{format_time(r.peer_s):>10}  {r.ratio:6.3g}×  {r.target}")


def machine_line() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (f"python {platform.python_version()}, pinocchio {pin.__version__}, numpy {np.__version__}, "
            f"{os.cpu_count()} CPUs, load average (1 min) {load:.2f}")


def mujoco_line() -> str:
    installed = importlib.util.find_spec("mujoco") is not None
    return ("MuJoCo peer on the same mechanism: benchmarks/run.py (simulation at equal accuracy; "
            f"mujoco {'is' if installed else 'is not'} installed).")


def report(title: str, run: Callable[[], Sequence[Row]]) -> int:
    """Print the machine, the rows of ``run()`` under ``title``, the MuJoCo note and the wall time."""
    print(machine_line())
    start = time.perf_counter()
    print_table(title, run())
    print(mujoco_line())
    print(f"({time.perf_counter() - start:.1f} s)")
    return 0
