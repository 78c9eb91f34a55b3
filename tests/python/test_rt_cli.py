"""freewrist-rt as a user runs it: the JSON summary, the exit codes, the
shared-machine watchdog, a loaded machine beside it. (Each option's refusal
at the parser is a ctest case in apps/CMakeLists.txt; the hostile campaign is
tests/python/test_hostile_suite.py.) No timing is asserted."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RT = Path(os.environ.get("FREEWRIST_RT", ROOT / "build" / "cmake" / "apps" / "freewrist-rt"))


@pytest.fixture(scope="module")
def rt():
    if not RT.is_file():
        pytest.fail(f"{RT} is not built: ./scripts/test.sh builds it (or set FREEWRIST_RT)")
    return str(RT)


def run(rt, *args, timeout=120):
    return subprocess.run([rt, *args], capture_output=True, text=True, timeout=timeout)


def test_json_summary_holds_every_figure_of_the_text_summary(rt, tmp_path):
    out = run(rt, "--duration=0.5", "--script=hold", "--scenario", "foam_phantom", "--log", str(tmp_path / "l.csv"),
              "--json", str(tmp_path / "s.json"), "--quiet")
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["exit_code"] == out.returncode
    assert summary["exit_meaning"]
    text = out.stdout
    ticks = int(re.search(r": (\d+) ticks", text).group(1))
    assert summary["ticks"] == ticks
    written = int(re.search(r"log: (\d+) records written", text).group(1))
    assert summary["log"]["records_written"] == written > 0
    misses = re.search(r"overruns: (\d+) deadline misses \((\d+) deadlines skipped\), (\d+) late ticks", text)
    assert (summary["deadline_misses"], summary["skipped_deadlines"], summary["supervisor_overruns"]) == tuple(
        int(g) for g in misses.groups())
    for key, label in (("period", "period"), ("wake_up_latency", "wake-up latency"), ("tick_compute", "tick compute")):
        line = re.search(label + r" +p50 +([\d.]+) +p99 +([\d.]+) +p99.9 +([\d.]+) +max +([\d.]+) +\(us, (\d+) samples",
                         text)
        p50, p99, p999, mx, n = line.groups()
        assert summary[key]["count"] == int(n)
        assert abs(summary[key]["p50_us"] - float(p50)) < 0.1 and abs(summary[key]["max_us"] - float(mx)) < 0.1
    estimator = re.search(r"estimator: (\d+) updates, (\d+) fallback events", text)
    assert (summary["estimator_updates"], summary["fallback_events"]) == tuple(int(g) for g in estimator.groups())
    end = re.search(r"end: mode (\w+), fault (\w+)", text)
    assert (summary["final_mode"], summary["fault"]) == end.groups()
    assert summary["realtime"]["summary"] in text
    assert summary["tip_move"] is None


def test_json_says_why_a_configuration_was_refused(rt, tmp_path):
    out = run(rt, "--scenario", "uterus", "--json", str(tmp_path / "s.json"))
    assert out.returncode == 2
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["exit_code"] == 2 and "uterus" in summary["error"]


def watchdog_latched_on_a_measured_stall(summary) -> bool:
    """A shared machine can stall the whole process (a hypervisor or cgroup pause, another job's load):
    the shared-machine watchdog (config/vm_gains.toml) must then latch, and only for a stall the
    summary itself measured (a period beyond the watchdog's bound, skipped deadlines, or the late ticks
    in a row it counts)."""
    watchdog = tomllib.loads((ROOT / "config" / "vm_gains.toml").read_text())["watchdog"]
    stalled = (summary["period"]["max_us"] > watchdog["max_tick_interval_periods"] * 1000.0
               or summary["skipped_deadlines"] > 0
               or summary["supervisor_overruns"] >= watchdog["max_consecutive_overruns"])
    return summary["fault"] == "watchdog" and stalled


def test_a_tip_move_cut_by_the_end_is_exit_7_and_said(rt, tmp_path):
    # What is tested is the accounting of a cut move, not the timing: a session the watchdog ended on a
    # stall it measured (the machine loaded by other work) is run again, at most three times.
    for _ in range(3):
        out = run(rt, "--duration", "1", "--tip-move", "0,2,0", "--json", str(tmp_path / "s.json"), "--quiet")
        summary = json.loads((tmp_path / "s.json").read_text())
        if not (out.returncode == 3 and watchdog_latched_on_a_measured_stall(summary)):
            break
    move = summary["tip_move"]
    assert move is not None and move["status"] == "accepted"
    if move["outcome"] == "active":
        assert out.returncode == 7 and move["cut_by_session_end"]
        assert "CUT by the session's end" in out.stdout
    else:
        assert out.returncode in (0, 3) and f"ended {move['outcome']}" in out.stdout


def test_the_shared_machine_watchdog_is_config_vm_gains(rt):
    out = run(rt, "--duration", "0.05", "--script", "hold", "--quiet")
    line = re.search(r"watchdog: (\d+) periods, (\d+) late ticks in a row", out.stdout)
    assert line, out.stdout
    vm = tomllib.loads((ROOT / "config" / "vm_gains.toml").read_text())["watchdog"]
    assert float(line.group(1)) == vm["max_tick_interval_periods"]
    assert int(line.group(2)) == vm["max_consecutive_overruns"]
    # --gains: the file's watchdog, no such line; a real robot never gets it either.
    out = run(rt, "--duration", "0.05", "--script", "hold", "--quiet", "--gains", str(ROOT / "config" / "controller.toml"))
    assert "watchdog:" not in out.stdout


def test_beside_busy_loops(rt, tmp_path):
    """The README's command with two busy loops beside it: with SCHED_FIFO it runs
    to its end (or the watchdog latches on a stall the summary shows); without,
    it says so in one line (and what the watchdog is)."""
    busy = [subprocess.Popen([sys.executable, "-c", "import time\nend = time.time() + 30\nwhile time.time() < end: pass"])
            for _ in range(2)]
    try:
        out = run(rt, "--backend", "cia402-sim", "--duration", "3", "--quiet", "--json", str(tmp_path / "a.json"))
        no_rt = run(rt, "--backend", "cia402-sim", "--duration", "1", "--quiet", "--no-rt")
    finally:
        for p in busy:
            p.kill()
            p.wait()
    summary = json.loads((tmp_path / "a.json").read_text())
    if summary["realtime"]["fifo"]:
        # SCHED_FIFO wins over the busy loops, but a shared machine can still stall
        # the whole process (a hypervisor or cgroup pause). Then the watchdog must
        # latch, and only for a stall the summary itself measured.
        if out.returncode != 0:
            assert out.returncode == 3 and watchdog_latched_on_a_measured_stall(summary), out.stdout + out.stderr
    else:
        assert "no SCHED_FIFO" in out.stderr
    warnings = [line for line in no_rt.stderr.splitlines() if "no SCHED_FIFO" in line]
    assert len(warnings) == 1 and "watchdog (20 periods, 100 late ticks in a row)" in warnings[0]
    assert no_rt.returncode in (0, 3)
