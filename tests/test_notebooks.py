"""The notebooks run top to bottom without error."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
#: notebooks that resume the campaigns of the README's main job (``results/``): a fresh
#: folder would take them about 20 minutes
RESUMES_MAIN_JOB = {"04_paper_workflow.ipynb"}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    if path.name in RESUMES_MAIN_JOB:
        results = ROOT / "results"
        if not (results / "maize-2" / "friction.nc").exists():
            pytest.skip("resumes the main job's campaigns: run the README's first command")
        monkeypatch.setenv("GRAINCAL_RESULTS", str(results))
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    assert not errors
