"""The example notebook (examples/freewrist_tour.ipynb) runs end to end:
nbclient executes every cell in a fresh kernel; a cell that raises fails the
test. The outputs are checked for what the notebook shows."""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")  # both in requirements-dev.txt: never skips there
nbclient = pytest.importorskip("nbclient")

NOTEBOOK = Path(__file__).resolve().parents[2] / "examples" / "freewrist_tour.ipynb"


@pytest.mark.slow
def test_the_example_notebook_runs_end_to_end(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "\n".join(o.get("text", "") or str(o.get("data", {}).get("text/plain", "")) for o in outputs)
    assert "freewrist" in text and "command_interface" in text
    assert any("image/png" in o.get("data", {}) for o in outputs), "the figure is displayed"
    assert "figure7.png" in text and "session.mcap" in text
