"""The getting-started notebook runs, as a user's Jupyter would run it, and its committed outputs are what it prints now.

``examples/getting-started.ipynb`` is committed with its outputs (the site shows them): here it is
executed afresh from a copy without outputs, in a temporary folder, by nbclient on an IPython kernel.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "examples" / "getting-started.ipynb"
#: Longest a cell may take [s] before the run is abandoned (a hung kernel, not a speed check).
CELL_TIMEOUT = 900


def _printed(notebook) -> list[str]:
    """Each code cell's printed text (stdout: its warnings on stderr arrive in another order from run to run), with the measured costs (the ns_per_sample column, a report's size) left out."""
    texts = []
    for cell in notebook.cells:
        if cell.cell_type != "code":
            continue
        text = "".join(output.get("text", "") for output in cell.outputs if output.output_type == "stream" and output.get("name") == "stdout")
        text = re.sub(r" [0-9.]+ \|$", " |", text, flags=re.M)  # a table row's last cell: its ns_per_sample
        text = re.sub(r"[0-9.]+ MB", "MB", text)
        texts.append(text)
    return texts


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    nbformat = pytest.importorskip("nbformat", reason="nbformat is a test dependency (pip install '.[test]')")
    nbclient = pytest.importorskip("nbclient", reason="nbclient is a test dependency (pip install '.[test]')")
    committed = nbformat.read(NOTEBOOK, as_version=4)
    fresh = nbformat.read(NOTEBOOK, as_version=4)
    for cell in fresh.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    folder = tmp_path_factory.mktemp("notebook")
    nbclient.NotebookClient(fresh, timeout=CELL_TIMEOUT, kernel_name="python3", resources={"metadata": {"path": str(folder)}}).execute()
    return committed, fresh, folder


def test_every_cell_runs_without_error(executed):
    _, fresh, folder = executed
    errors = [output for cell in fresh.cells if cell.cell_type == "code" for output in cell.outputs if output.output_type == "error"]
    assert errors == []
    out = folder / "getting-started-output"
    assert (out / "drive.csv").is_file() and (out / "compare" / "report.html").is_file() and (out / "compare" / "comparison.csv").is_file()
    assert sorted(path.name for path in (out / "examples").iterdir()) == ["can", "columns", "scenarios", "vehicles"]
    figures = [output for cell in fresh.cells if cell.cell_type == "code" for output in cell.outputs if "image/png" in output.get("data", {})]
    assert len(figures) == 3


def test_the_comparison_shows_every_estimator_and_the_trivial_answers(executed):
    _, fresh, _ = executed
    printed = "\n".join(_printed(fresh))
    for row in ("`smo` | known", "`ekf` | known", "`ukf` | known", "`zero_vy`", "`wheel_speed_vx`"):
        assert row in printed


def test_the_committed_outputs_are_what_the_notebook_prints(executed):
    committed, fresh, _ = executed
    assert _printed(committed) == _printed(fresh)
