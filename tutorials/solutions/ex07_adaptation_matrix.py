"""Notebook 07, exercise 2: run the remaining six adaptation jobs and redraw the matrix. Is the
diagonal darker than the rest? With how many test episodes per cell?

The notebook ran ``jobs[:2]`` into ``<OUT>/adaptation``; ``run_jobs`` on all 8 jobs into the same
folder skips the two finished ones (their ``result.json``) and runs the other six. "Darker" on the
A_error matrix means a lower A_error, so compare the mean of the diagonal (trained = tested) with
the mean off it. Every cell is the mean over ``budget.test_episodes`` test episodes per seed.

At the ``smoke`` budget that is 1 test episode of 3 s per cell after 2 training episodes: the
networks have learnt nothing yet, and rows of different training pairs can even be equal, so
the matrix says nothing about H2. The committed ``course`` study (``results/adaptation``, 25 test
episodes per cell after 250 training episodes) has a diagonal mean of 8.7 % against 9.8 % off
it: darker, by about one point, on one seed, with 25 episodes per cell, a difference well inside
the noise of a single cell (one crash in 25 episodes moves C by 4 points and A_error by 2.7).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mixedtraffic.experiments import adaptation, study_budget
from mixedtraffic.experiments.sweep import Job, SweepReport, run_jobs

RESULTS = Path(__file__).resolve().parents[2] / "results" / "adaptation"  # the committed study


def run_adaptation(
    folder: str | Path, budget: Any, jobs: Sequence[Job] | None = None, workers: int = 1
) -> tuple[SweepReport, np.ndarray]:
    """Run the study's jobs (all by default) into ``folder``, skipping the finished ones; return the
    sweep report and the A_error matrix (NaN rows: training pairs not finished)."""
    jobs = list(adaptation.jobs(budget) if jobs is None else jobs)
    report = run_jobs(jobs, folder, workers=workers, progress=False)
    return report, adaptation.matrices(Path(folder), budget)["A_error"]


def diagonal_contrast(matrix: np.ndarray) -> dict[str, float]:
    """Mean A_error on and off the diagonal, over the finished rows only [%]."""
    finished = np.isfinite(matrix).all(axis=1)
    if not finished.any():
        raise ValueError("no training pair has finished: the matrix is all NaN")
    rows = np.flatnonzero(finished)
    diagonal = matrix[rows, rows]
    mask = np.ones_like(matrix, dtype=bool)
    mask[rows, rows] = False
    off = matrix[finished][mask[finished]]
    return {
        "diagonal": float(diagonal.mean()),
        "off_diagonal": float(off.mean()),
        "rows": int(rows.size),
    }


def committed_matrix(folder: Path = RESULTS) -> tuple[np.ndarray, int]:
    """The committed study's A_error matrix and its test episodes per cell."""
    matrix = np.array(json.loads((folder / "adaptation.json").read_text())["A_error"], dtype=float)
    episodes = int(json.loads((folder / "study.json").read_text())["settings"]["test_episodes"])
    return matrix, episodes


def describe(contrast: dict[str, float], episodes: int, label: str) -> str:
    darker = "darker" if contrast["diagonal"] < contrast["off_diagonal"] else "not darker"
    return (
        f"{label}: {contrast['rows']} training pairs, {episodes} test episodes per cell; diagonal "
        f"{contrast['diagonal']:.1f} % against {contrast['off_diagonal']:.1f} % off it ({darker})"
    )


def main(folder: str = "runs/07/adaptation") -> None:
    budget = study_budget("adaptation", "smoke")
    jobs = adaptation.jobs(budget)
    run_adaptation(folder, budget, jobs[:2])  # what the notebook ran
    report, matrix = run_adaptation(folder, budget)  # the remaining six
    print(
        f"{len(report.skipped)} jobs skipped (already done), {len(jobs) - len(report.skipped)} run"
    )
    print(describe(diagonal_contrast(matrix), budget.test_episodes, "smoke budget, live"))
    committed, episodes = committed_matrix()
    print(describe(diagonal_contrast(committed), episodes, "course budget, results/adaptation"))


if __name__ == "__main__":
    main()
