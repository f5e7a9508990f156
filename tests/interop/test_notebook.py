"""notebooks/explore_run.ipynb runs headless (nbclient, the venv's own kernel) on the paper-tables fixture and
reproduces its numbers: Table 4 and Table S4 as the SQL tables give them, and the figure is written."""

import os
import subprocess
import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "explore_run.ipynb"


def test_the_notebook_runs_and_reproduces_the_tables(sstg, tmp_path):
    run = tmp_path / "run"
    subprocess.run([str(sstg), "schema", "sample", "--tables-fixture", "--out", str(run)], check=True, capture_output=True)
    nb = nbformat.read(NOTEBOOK, as_version=4)
    os.environ["SSTG_RUN"] = str(run)
    # The kernel is this interpreter's (the test venv), whatever kernels the machine has.
    subprocess.run([sys.executable, "-m", "ipykernel", "install", "--sys-prefix", "--name", "sstg-test-venv"], check=True, capture_output=True)
    NotebookClient(nb, timeout=120, kernel_name="sstg-test-venv", resources={"metadata": {"path": str(tmp_path)}}).execute()
    text = "\n".join(
        o.get("text", "") + str(o.get("data", {}).get("text/plain", ""))
        for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    # Table 4 on the fixture (tests/sql/paper_tables.slt): .25/.125/2.375, .5/.4/1.65, .75/.575/.825, 1/.7.
    for value in ["0.125", "2.375", "1.65", "0.575", "0.825", "0.7"]:
        assert value in text, f"{value} missing from the notebook's output:\n{text}"
    # Table S4: 6 requests, 6 completed, 4 detections, 4 candidates, 2 fused.
    assert (run / "notebook_results.png").read_bytes()[1:4] == b"PNG"
    sql = subprocess.run([str(sstg), "tables", "--run", str(run), "--only", "s4_requests", "--format", "csv"],
                         check=True, capture_output=True, text=True).stdout
    assert "sim,6,6,4,4,2" in sql
