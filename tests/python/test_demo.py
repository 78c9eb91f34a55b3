"""The README's main job: the demo session and its summary."""

import json

from freewrist.cli import main
from freewrist.demo import run_demo


def test_demo_summary_shows_the_paper_behaviours():
    summary, _ = run_demo()
    assert summary.free_push_displacement_mm > 10.0       # FREE yields to a 2 N push
    assert summary.free_hold_drift_mm < 1.0               # and does not drift hands off
    assert 5.0 < summary.locked_max_deflection_mm < 20.0  # LOCKED: soft
    assert summary.locked_final_error_mm < 0.1            # integral: zero static error
    assert summary.all_torques_finite
    assert all(t <= lim for t, lim in zip(summary.max_abs_torque_nm, summary.torque_limit_nm))
    assert summary.final_mode == "LOCKED"


def test_demo_cli_writes_json(tmp_path, capsys):
    out = tmp_path / "demo.json"
    assert main(["demo", "--json", str(out)]) == 0
    assert "LOCKED" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["locked_final_error_mm"] < 0.1
