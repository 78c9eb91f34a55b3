"""The README's main job: freewrist report (every study, one Markdown report with its PNGs)."""

import re

from freewrist.experiments.report import run_report


def test_report_contains_every_study_and_its_figures(tmp_path):
    report = run_report(tmp_path, patients=2, seed=1, show_progress=False)
    text = report.read_text()
    for heading in ["## The torque loop", "## Stability of the LOCKED loop", "## Reconstruction study",
                    "## Open-loop targeting", "## Closed loop at T", "## Monte Carlo"]:
        assert heading in text, heading
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(images) >= 7
    for image in images:
        assert (tmp_path / image).stat().st_size > 1000, image
    assert "paper" in text and "Why our figures differ" in text
