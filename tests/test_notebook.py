"""The notebook in examples/ executes from top to bottom (so it cannot rot): every cell
runs without error, its own checks hold (back-ends agree, the scenario avoids the
obstacle) and it shows its two figures."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "usm_qp_tour.ipynb"


def test_notebook_executes_and_shows_its_figures(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(cell.get("outputs") for cell in notebook.cells if cell.cell_type == "code")
    os.environ.setdefault("MUJOCO_GL", "egl")  # the kernel inherits it
    client = nbclient.NotebookClient(notebook, timeout=300, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError on the first failing cell
    outputs = [o for cell in notebook.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 2
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert text.count("residuals") == 4  # SRMTP and HQP on three back-ends
    distance = float(re.search(r"closest CAP distance ([0-9.]+) m", text).group(1))
    assert distance > 0.5  # R_o = 1 keeps the CAPs well clear of the cylinder
    assert list(tmp_path.iterdir()) == []  # it writes nothing where it runs
