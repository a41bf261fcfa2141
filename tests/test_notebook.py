"""The optimisation notebook: committed executed, in step with its script, and it runs."""

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "examples" / "optimise_patrol_boat.py"
NOTEBOOK = ROOT / "notebooks" / "optimise_patrol_boat.ipynb"

nbformat = pytest.importorskip("nbformat")
sys.path.insert(0, str(ROOT / "examples"))
from to_notebook import notebook  # noqa: E402


def _code(nb):
    return [c.source for c in nb.cells if c.cell_type == "code"]


@pytest.mark.parametrize("path", sorted((ROOT / "notebooks").glob("*.ipynb")), ids=lambda p: p.name)
def test_committed_notebooks_are_executed_without_errors(path):
    committed = nbformat.read(path, as_version=4)
    for cell in committed.cells:
        if cell.cell_type == "code":
            assert cell.execution_count is not None, "committed unexecuted"
            assert not [o for o in cell.outputs if o.output_type == "error"]


def test_notebook_matches_its_script():
    committed = nbformat.read(NOTEBOOK, as_version=4)
    assert _code(committed) == _code(notebook(SCRIPT)), "re-run examples/to_notebook.py"


@pytest.mark.slow
def test_notebook_executes(monkeypatch):
    from nbclient import NotebookClient

    monkeypatch.setenv("DIFFHULL_QUICK", "1")  # small sizes: the kernel inherits it
    nb = notebook(SCRIPT)
    NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}).execute()
    text = "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "status 0" in text and "R_T/W change, fair curves" in text and "R_T/W change, paper curves" in text
