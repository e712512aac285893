"""examples/tutorial.ipynb runs top to bottom (at its small budget) and is committed without outputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).parents[1] / "examples" / "tutorial.ipynb"


def test_the_committed_notebook_has_no_outputs():
    cells = json.loads(NOTEBOOK.read_text())["cells"]
    code = [c for c in cells if c["cell_type"] == "code"]
    assert code and all(c["outputs"] == [] and c["execution_count"] is None for c in code)


@pytest.mark.myosuite
@pytest.mark.slow
def test_the_tutorial_executes_top_to_bottom(tmp_path, monkeypatch):
    nbclient = pytest.importorskip("nbclient")
    import nbformat

    monkeypatch.setenv("SAR_TUTORIAL_SMALL", "1")
    monkeypatch.setenv("SAR_TUTORIAL_OUT", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        notebook, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOK.parent)}}
    )
    client.execute()  # raises CellExecutionError, with the cell and its traceback, if a cell fails
    text = "\n".join(
        o.get("text", "") for c in notebook.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    assert "distinct frames" in text and "eval/success_any" in text
    assert (tmp_path / "sar" / "done.json").is_file() and (tmp_path / "curves.png").stat().st_size > 5_000
    assert (tmp_path / "poses.png").stat().st_size > 5_000  # offscreen OpenGL: README's libosmesa6
