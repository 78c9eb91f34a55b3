"""The README's main job: freewrist report (every study, one Markdown report with its PNGs)."""

import re

from freewrist.experiments.report import run_report


def test_report_contains_every_study_and_its_figures(tmp_path):
    report = run_report(tmp_path, patients=1, seed=1, show_progress=False, target_patients=1)
    text = report.read_text()
    for heading in ["## The torque loop", "## Stability of the LOCKED loop", "## Reconstruction study",
                    "## Open-loop targeting", "## Closed loop at T", "## Monte Carlo, open loop",
                    "## Monte Carlo, closed loop at T", "## The project's target figures",
                    "## Choice of the default estimator"]:
        assert heading in text, heading
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) >= 7
    for study in ("targeting/scene3d_targeting", "closed_loop/scene3d_closed_loop",
                  "monte_carlo/scene3d_monte_carlo_open_loop", "monte_carlo/scene3d_monte_carlo_closed_loop"):
        assert f"{study}.png" in images, study  # each study's scene in 3-D
    for image in images:
        assert (tmp_path / image).stat().st_size > 1000, image
    assert "paper" in text and "Why our figures differ" in text
    # The explanations quote the runs that turn their effects off, with the commands that print them.
    for command in ["freewrist targeting --estimator broyden --linear-tissue",
                    "freewrist targeting --estimator broyden --no-explore",
                    "freewrist targeting --estimator fixed-true",
                    "freewrist monte-carlo --patients 1 --seed 1 --estimator broyden --no-breathing",
                    "freewrist monte-carlo --patients 1 --seed 1 --estimator broyden --no-creep",
                    "--no-quantisation", "--min-singular-value 0.02", "--estimator-param alpha=0.02"]:
        assert command in text, command
    # Every table row of a Monte Carlo says what became of each move.
    assert "refused / reachable" in text and "within 0.5 mm / reachable" in text
