"""Writes the sample logs of this folder with the project's own writers:

    .venv/bin/python tests/data/logs/make_sample_logs.py

* rt_demo.csv, rt_demo.mcap: one freewrist-rt session (the C++ loop and its
  writer thread, through freewrist.run_rt_session), 1 s of the demo script in
  the vagina scenario, 25 records per second, logged as CSV and as MCAP;
* sim_session.mcap: a simulated session (FREE while the hand moves the probe,
  then LOCKED) written by freewrist.logs.write_mcap (PyPI mcap);
* ros2_joint_states/: the same session's joint states as a ROS 2 bag (sqlite3,
  sensor_msgs/msg/JointState on /joint_states), by freewrist.logs.write_ros2_bag;
* joints_ns_deg.csv: the same rows as freewrist-rt's CSV without W and T, the
  time in nanoseconds (column t_ns) and the angles in degrees, as other tools
  export them.

tests/python/test_logs.py and test_replay.py read them.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

import freewrist as fw
import freewrist.scenarios as scenarios
from freewrist import logs, protocols

HERE = Path(__file__).resolve().parent


def main() -> None:
    s = scenarios.load("vagina")
    config = fw.ControllerConfig()
    config.watchdog.max_tick_interval_periods = 200.0  # a shared machine may stall the loop
    config.watchdog.max_consecutive_overruns = 100000
    report = fw.run_rt_session("sim", s.environment, config, fw.BroydenEstimator(fw.PAPER_J_INIT), s.workspace(),
                               script="demo", duration=1.0, log=str(HERE / "rt_demo.csv"), log_rate=25.0,
                               mcap=str(HERE / "rt_demo.mcap"), scene_rings=logs.scene_rings(s))
    print(report.summary())

    s = scenarios.load("vagina")
    backend = fw.SimBackendConfig()
    path = protocols.movement_2_path(seed=3, sweep_m=(0.004, 0.006))
    environment, _ = protocols.hand_guided(s.environment, path, backend, 0.1)
    session = fw.SimSession(backend, environment=environment)
    session.enable()
    session.supervisor.request_mode(fw.Mode.FREE)
    free = session.run(1000)
    logs.write_mcap(HERE / "sim_session.mcap", free, rings=logs.scene_rings(s), decimation=50,
                    comment="tests/data/logs/make_sample_logs.py")
    rows = np.arange(9, len(free.t), 10)
    q = np.column_stack([free.q_active, free.q_passive])[rows]
    bag = HERE / "ros2_joint_states"
    shutil.rmtree(bag, ignore_errors=True)
    logs.write_ros2_bag(bag, free.t[rows], q)
    logs.write_csv(HERE / "joints_ns_deg.csv", free, decimation=10, comment="time in ns, angles in degrees",
                   time_column="t_ns", time_scale=1e9, angle_scale=180.0 / np.pi, positions=False)
    for f in sorted(HERE.rglob("*")):
        if f.is_file():
            print(f"{f.relative_to(HERE)}: {f.stat().st_size} bytes")


if __name__ == "__main__":
    main()
