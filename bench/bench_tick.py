"""One control tick: C++ (timed in C++) against the same computation in pure NumPy.

Run: .venv/bin/python bench/bench_tick.py [--ticks N]
Prints median and p99 of each and their ratio, all measured in this run.
The tick is LOCKED on a ScriptedBackend (no simulated physics), so both sides
do the same work: kinematics (W, T, J_W), gravity, velocity filter, the
impedance law, the safety filter, write. A second line adds the simulated
arm's physics (SimBackend) to the C++ tick, for reference.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "python"))
import freewrist as fw  # noqa: E402
from numpy_tick import NumpyLockedTick  # noqa: E402


def cpp_scripted_tick_ns(n):
    backend = fw.ScriptedBackend()
    supervisor = fw.Supervisor(backend)
    supervisor.enable(0.0)
    fw.time_ticks(supervisor, 2000, 0.0)  # warm-up
    return fw.time_ticks(supervisor, n, 2.0)


def cpp_simulated_tick_ns(n):
    session = fw.SimSession()
    session.enable()
    return fw.time_ticks(session.supervisor, n, 0.0)


def numpy_tick_ns(n):
    model, config = fw.ApolloModel(), fw.ControllerConfig()
    q0, qp = fw.nominal_active_joints(), fw.nominal_joints()[3:]
    kin = fw.Kinematics(model)
    tick = NumpyLockedTick(model, config, q0, kin.wrist_position(q0), kin.gravity_torque(q0))
    durations = np.empty(n)
    clock = time.perf_counter_ns
    for k in range(n):
        start = clock()
        tick.tick(q0, qp, 1e-3)
        durations[k] = clock() - start
    return durations


def row(name, d):
    s = fw.summarize_durations(d)
    return s, f"{name:<42} {s.p50_ns / 1e3:10.2f} {s.p99_ns / 1e3:10.2f} {s.max_ns / 1e3:10.1f}"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=20000)
    args = parser.parse_args()
    print(f"{'one control tick':<42} {'median us':>10} {'p99 us':>10} {'max us':>10}")
    cpp, line = row("C++ (ScriptedBackend, LOCKED)", cpp_scripted_tick_ns(args.ticks))
    print(line)
    ref, line = row("pure NumPy, same computation", numpy_tick_ns(max(2000, args.ticks // 10)))
    print(line)
    _, line = row("C++ with the simulated arm (SimBackend)", cpp_simulated_tick_ns(args.ticks))
    print(line)
    print(f"ratio NumPy / C++: median x{ref.p50_ns / cpp.p50_ns:.0f}, p99 x{ref.p99_ns / cpp.p99_ns:.0f}")
    print("targets (docs/benchmarks.md): C++ tick median <= 5 us, p99 <= 20 us")


if __name__ == "__main__":
    main()
