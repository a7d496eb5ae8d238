"""The notebook runs on the shipped tables (issues 19, 31) and is stored with its outputs.

Executed with nbclient in a fresh kernel, as a reader would run it; every cell must run without an
error. The stored copy must hold the outputs of a complete run (every code cell executed, in order),
so a reader on GitHub sees the results without running anything.
"""

from __future__ import annotations

from pathlib import Path

import nbclient  # the test extra installs it (with ipykernel): a missing one is a failure
import nbformat

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "analysis_walkthrough.ipynb"
CELL_TIMEOUT_S = 300  # a cell fits a few windows; generous for a loaded 2-core CI machine


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def test_stored_notebook_has_the_outputs_of_a_full_run():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    cells = _code_cells(nb)
    assert cells
    assert [c.execution_count for c in cells] == list(range(1, len(cells) + 1))
    assert all(c.outputs for c in cells), "a code cell without output: re-execute and store"
    errors = [o for c in cells for o in c.outputs if o.output_type == "error"]
    assert not errors
    text = "".join(nbformat.writes(nb))
    assert "vot2016-n1024" in text and "image/png" in text  # the real data, and its figures
    assert "vot2016-n4096" in text  # part C: the finite-size-safe campaign of the README


def test_notebook_executes_on_the_shipped_table():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
        resources={"metadata": {"path": str(NOTEBOOK.parent)}},
    )  # fmt: skip
    client.execute()  # raises CellExecutionError on the first failing cell
    outs = [o for c in _code_cells(nb) for o in c.outputs]
    assert not [o for o in outs if o.output_type == "error"]
    printed = "".join(o.get("text", "") for o in outs if o.output_type == "stream")
    assert "state points, N = [1024]" in printed
    assert "runs at N = 4096:" in printed and "lowest safe rate per N" in printed  # part C ran
