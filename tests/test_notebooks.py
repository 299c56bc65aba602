import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
# where the notebooks look for the shared data: $SLINE_DATA, else ../shared/data beside the project
DATA = Path(os.environ.get("SLINE_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs_top_to_bottom(path):
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.output_type == "error"]
    if nb.metadata.get("sline_widget", {}).get("needs_shared_data") and not DATA.is_dir():
        # without its data a case-study notebook says so, rather than skipping silently
        printed = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
        assert "The shared data is absent" in printed
        return
    # the widget's output carries a static PNG, so the notebook reads right without a kernel
    assert any("image/png" in o.get("data", {}) for o in outputs)
