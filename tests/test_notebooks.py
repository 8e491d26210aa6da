"""Every notebook runs top to bottom at the small budgets of ``MIXEDTRAFFIC_SMOKE=1``.

Each ``.ipynb`` is paired by jupytext with a percent-format ``.py`` of the same name (the file
to diff and review); the two must hold the same cells.

The notebooks are executed with nbclient (what nbmake uses) in their own folder, with their
``.rrd`` outputs sent to a temporary folder. A notebook must also keep its teaching contract: it
opens with learning goals, its first code cell is tagged ``parameters``, and it ends with
exercises.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("[0-9][0-9]-*.ipynb"))
# [s] a hung cell fails the run; notebook times are a benchmark's, not a test's
CELL_TIMEOUT_S = 600


def test_there_are_notebooks() -> None:
    numbers = {p.name[:2] for p in NOTEBOOKS}
    assert {"00", "01", "02", "03", "04", "05", "06", "07"} <= numbers, "one notebook per topic"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_shape(path: Path) -> None:
    notebook = nbformat.read(path, as_version=4)
    first_code = next(c for c in notebook.cells if c.cell_type == "code")
    assert "parameters" in first_code.metadata.get("tags", [])
    assert "MIXEDTRAFFIC_SMOKE" in first_code.source
    assert "Learning goals" in notebook.cells[0].source
    assert notebook.cells[-1].source.startswith("## Exercises")
    assert all(not c.get("outputs") for c in notebook.cells if c.cell_type == "code"), (
        "commit without outputs"
    )


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_and_its_percent_script_hold_the_same_cells(path: Path) -> None:
    import jupytext

    notebook = nbformat.read(path, as_version=4)
    script = path.with_suffix(".py")
    assert script.is_file(), f"{script.name} is missing: run `jupytext --sync {path.name}`"
    assert notebook.metadata.get("jupytext", {}).get("formats") == "ipynb,py:percent"
    paired = jupytext.read(script)

    def cells(nb: nbformat.NotebookNode) -> list[tuple[str, str, list[str]]]:
        return [(c.cell_type, c.source, list(c.metadata.get("tags", []))) for c in nb.cells]

    assert cells(paired) == cells(notebook), (
        f"{path.name} and {script.name} differ: run `jupytext --sync {path.name}`"
    )


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MIXEDTRAFFIC_SMOKE", "1")
    monkeypatch.setenv("MIXEDTRAFFIC_OUT", str(tmp_path))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    notebook = nbformat.read(path, as_version=4)
    client = NotebookClient(
        notebook,
        timeout=CELL_TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
    )
    client.execute()
    shown = [set(o.get("data", {})) for c in notebook.cells for o in c.get("outputs", [])]
    figures = sum("image/png" in kinds for kinds in shown)
    widgets = sum("application/vnd.jupyter.widget-view+json" in kinds for kinds in shown)
    assert figures + widgets >= 1, "a notebook shows a figure or a widget"
