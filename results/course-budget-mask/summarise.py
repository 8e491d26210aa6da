"""Print the per-seed table of the course-budget check after the mask's last two rules.

Reads ``runs/phi<P>-s<S>/test.json`` and ``test-500000.json`` (the ``summary.json`` of
``mixedtraffic evaluate`` on the run's ``best/``, 300 aggressive merges from seed 100000 and from
seed 500000) next to this file::

    python results/course-budget-mask/summarise.py
"""

from __future__ import annotations

import json
import statistics
from pathlib import Path

HERE = Path(__file__).parent
SEEDS = (7, 8, 9, 10, 11)
T975_DOF4 = 2.7764451051977987  # Student t, 97.5 % quantile, 4 degrees of freedom


def mean_interval(values: list[float]) -> tuple[float, float, float, float]:
    """Mean, 95 % t interval (five seeds) and standard deviation."""
    mean = statistics.fmean(values)
    sd = statistics.stdev(values)
    half = T975_DOF4 * sd / len(values) ** 0.5
    return mean, mean - half, mean + half, sd


def tests(phi: int, seed: int) -> tuple[dict[str, float], dict[str, float]]:
    """The two test summaries of one run (seeds 100000+ and 500000+)."""
    run = HERE / "runs" / f"phi{phi}-s{seed}"
    first: dict[str, float] = json.loads((run / "test.json").read_text())
    second: dict[str, float] = json.loads((run / "test-500000.json").read_text())
    return first, second


def main() -> None:
    print("merge, test MF % of best/ per training seed: mean (seeds 100000+ / 500000+), 300")
    print("aggressive episodes per block, mask on; C % is the mean over both blocks")
    print()
    print("| φ | " + " | ".join(f"seed {s}" for s in SEEDS) + " | mean [95 % t] | sd | C % |")
    print("|---|" + "---|" * (len(SEEDS) + 3))
    mf: dict[int, list[float]] = {}
    for phi in (45, 0):
        rows = [tests(phi, s) for s in SEEDS]
        mf[phi] = [(a["MF"] + b["MF"]) / 2 for a, b in rows]
        crash = statistics.fmean((a["C"] + b["C"]) / 2 for a, b in rows)
        mean, low, high, sd = mean_interval(mf[phi])
        cells = " | ".join(
            f"{m:.1f} ({a['MF']:.1f} / {b['MF']:.1f})"
            for m, (a, b) in zip(mf[phi], rows, strict=True)
        )
        print(f"| {phi}° | {cells} | {mean:.1f} [{low:.1f}, {high:.1f}] | {sd:.1f} | {crash:.2f} |")
    gaps = [a - b for a, b in zip(mf[45], mf[0], strict=True)]
    mean, low, high, sd = mean_interval(gaps)
    cells = " | ".join(f"{g:.1f}" for g in gaps)
    print(f"| gap 45° − 0° | {cells} | {mean:.1f} [{low:.1f}, {high:.1f}] | {sd:.1f} | |")


if __name__ == "__main__":
    main()
