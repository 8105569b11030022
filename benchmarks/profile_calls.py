"""Where the time of one call goes: cProfile of the per-state calls of issue 8, on states around home.

    python benchmarks/profile_calls.py [--calls 300] [--top 12]

Profiles ``ExactModel.motor_terms``, ``ExactModel.inverse_dynamics`` and one SMC control period (warm-started
FK, the decoupled model, the law), each called ``--calls`` times, and prints for each the functions with the
largest own time (tottime) and their share of the total.  The whole-job profile of ``rss6 reproduce --quick``
was taken with py-spy (``py-spy record --subprocesses --format raw -- rss6 reproduce --quick --out DIR``); the
README's Performance section gives both.
"""

from __future__ import annotations

import argparse
import cProfile
import itertools
import pstats
from collections.abc import Callable, Sequence

import numpy as np
from rows import make_context

from rss6_pin.controllers.smc import SMC
from rss6_pin.sim.control import JointReference, Measurement


def _subjects() -> dict[str, Callable[[], object]]:
    ctx = make_context()
    exact, states = ctx.exact, ctx.states
    state = itertools.cycle(states).__next__
    smc = SMC.paper(ctx.design)
    smc.reset()
    path = sorted(states, key=lambda s: s.position[0])
    calls = itertools.cycle([(Measurement(0.0, s.theta, s.theta_dot),
                              JointReference(theta_rad=s.theta, theta_dot=s.theta_dot, theta_ddot=np.zeros(6),
                                             position=s.position, rotation=s.rotation))
                             for s in path + path[::-1]]).__next__
    accel = np.array([0.1, -0.2, 0.3, 0.5, -0.4, 0.2])

    def inverse_dynamics():
        s = state()
        return exact.inverse_dynamics(s.position, s.rotation, s.twist, accel)

    return {"ExactModel.motor_terms": lambda: exact.motor_terms(state()),
            "ExactModel.inverse_dynamics": inverse_dynamics,
            "one SMC control period": lambda: smc(*calls())}


def profile(call: Callable[[], object], calls: int, top: int) -> list[tuple[str, float, float]]:
    """(function, own seconds per call, share of the total) for the ``top`` functions by own time."""
    call()  # warm-up
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(calls):
        call()
    profiler.disable()
    stats = pstats.Stats(profiler).stats
    total = sum(entry[2] for entry in stats.values())
    rows = sorted(((f"{func[2]} ({func[0].rsplit('/', 1)[-1]}:{func[1]})", entry[2] / calls, entry[2] / total)
                   for func, entry in stats.items()), key=lambda row: -row[1])
    return rows[:top]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=300, help="calls profiled per subject (default 300)")
    parser.add_argument("--top", type=int, default=12, help="functions listed per subject (default 12)")
    args = parser.parse_args(argv)
    for name, call in _subjects().items():
        print(f"\n{name}: own time per call (share of the profiled total)")
        for function, seconds, share in profile(call, args.calls, args.top):
            print(f"  {seconds * 1e6:8.1f} µs  {share:6.1%}  {function}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
