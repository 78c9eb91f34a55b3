"""The real-time runner's loop (what freewrist-rt runs) driven from Python:
its log is what ``freewrist replay`` reads, and its report carries the
jitter, overruns, dropped records and fallback events. No timing is
asserted (these machines are shared): only what the session did."""

import numpy as np
import pytest

import freewrist as fw
import freewrist.scenarios as scenarios
from freewrist import replay


def tolerant_gains():
    config = fw.ControllerConfig()
    config.watchdog.max_tick_interval_periods = 500.0
    config.watchdog.max_consecutive_overruns = 1000000
    return config


@pytest.mark.slow
def test_a_session_logs_what_replay_reads(tmp_path):
    s = scenarios.load("foam_phantom")
    log = tmp_path / "session.csv"
    estimator = fw.BroydenEstimator(np.diag([-0.25, 1.0, -0.25]))
    report = fw.run_rt_session("sim", s.environment, tolerant_gains(), estimator, s.workspace(), script="demo",
                               duration=1.5, tip_move=[0.0, 0.001, 0.0], log=str(log), log_rate=100.0)
    # 0, or 7 when the tip move (at 70 %) is still under way at the end: the report says which.
    assert report.error == "" and report.exit_code in (0, 7), report.summary()
    assert (report.exit_code == 7) == report.tip_move_cut_by_end, report.summary()
    assert report.fault == fw.FaultCause.NONE
    assert report.ticks + report.skipped_deadlines == 1500
    assert report.log_dropped == 0 and report.log_records > 50
    assert report.estimator_updates > 0
    assert report.mode_changes >= 2
    stats = report.period_stats
    assert stats.count == report.ticks - 1 and stats.max_ns >= stats.p999_ns >= stats.p50_ns > 0
    for part in ("period", "wake-up latency", "deadline misses", "dropped", "fallback events"):
        assert part in report.summary()

    # The log's times are the ticks' scheduled times (multiples of 1 ms), every
    # 10 ms; only a skipped deadline (a loaded machine) may move a record off
    # that grid, and then replay resamples it and says so.
    raw = replay.read_log(log, resample=False)
    assert raw.kind == "positions" and len(raw) == report.log_records
    ticks = raw.t / 1e-3
    assert np.allclose(ticks, np.round(ticks), atol=1e-6)
    steps = np.round(np.diff(ticks)).astype(int)
    assert (steps > 0).all()
    off_grid = int(np.count_nonzero(steps != 10))
    assert off_grid <= 2 * report.skipped_deadlines, (off_grid, report.skipped_deadlines)
    recorded = replay.read_log(log)
    if report.skipped_deadlines == 0:
        assert not recorded.resampled and recorded.warnings == []
        assert np.allclose(np.diff(recorded.t), 0.01)
    else:
        assert recorded.resampled == (off_grid > 0)
        assert all("resampled" in w for w in recorded.warnings)
    # W stays near the nominal wrist (LOCKED, FREE with a push, then LOCKED again).
    assert np.linalg.norm(recorded.O_W - s.nominal_wrist, axis=1).max() < 0.05
    result = replay.run_replay(recorded, ["broyden", "alam"])
    for name in ("broyden", "alam"):
        assert np.isfinite(result.results[name].statistics.mean)


def test_a_required_real_time_that_cannot_be_granted_refuses_to_run():
    report = fw.run_rt_session(duration=0.2, script="hold", controller_config=tolerant_gains(),
                               require_realtime=True, cpu=1000,  # no such CPU: never granted
                               lock_memory=False)  # (mlockall of a whole pytest process is needless)
    assert report.exit_code == 4 and report.ticks == 0
    assert "not granted" in report.error
    assert report.realtime_warnings


def test_bad_sessions_are_refused_before_running():
    with pytest.raises(fw.ConfigError, match="backend: unknown 'ethercat'"):
        fw.run_rt_session(backend="ethercat", duration=0.1)
    with pytest.raises(fw.ConfigError, match="script: unknown 'dance'"):
        fw.run_rt_session(script="dance", duration=0.1)
    with pytest.raises(fw.ConfigError, match="no-such-can"):
        fw.run_rt_session(backend="cia402:no-such-can", duration=0.1)


def test_summarize_durations_is_numpys_percentile_on_random_durations():
    rng = np.random.default_rng(11)
    for n in (1, 2, 7, 1000, 4321):
        d = rng.lognormal(8.0, 1.0, n)
        s = fw.summarize_durations(d)
        assert isinstance(s, fw.LatencySummary) and s.count == n
        expected = np.percentile(d, [50.0, 99.0, 99.9])
        assert np.allclose([s.p50_ns, s.p99_ns, s.p999_ns], expected, rtol=1e-12)
        assert (s.min_ns, s.max_ns) == (d.min(), d.max())
        assert s.mean_ns == pytest.approx(d.mean(), rel=1e-12)
        assert "p99_ns=" in repr(s)
