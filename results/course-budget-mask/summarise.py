"""Print the per-seed table of the course-budget check after the mask's last two rules.

Reads ``runs/<scenario>-phi<P>-s<S>/test.json`` and ``test-500000.json`` (the ``summary.json`` of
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
T975 = {2: 4.302652729911275, 4: 2.7764451051977987}  # Student t, 97.5 % quantile, by dof


def mean_interval(values: list[float]) -> tuple[float, float, float, float]:
    """Mean, 95 % t interval over the seeds (three or five) and standard deviation."""
    mean = statistics.fmean(values)
    sd = statistics.stdev(values)
    half = T975[len(values) - 1] * sd / len(values) ** 0.5
    return mean, mean - half, mean + half, sd


def tests(scenario: str, phi: int, seed: int) -> tuple[dict[str, float], dict[str, float]]:
    """The two test summaries of one run (seeds 100000+ and 500000+)."""
    run = HERE / "runs" / f"{scenario}-phi{phi}-s{seed}"
    first: dict[str, float] = json.loads((run / "test.json").read_text())
    second: dict[str, float] = json.loads((run / "test-500000.json").read_text())
    return first, second


def table(scenario: str) -> None:
    """Print one scenario's table, over the seeds trained in it."""
    runs = HERE / "runs"
    seeds = [s for s in SEEDS if (runs / f"{scenario}-phi0-s{s}" / "test-500000.json").exists()]
    if len(seeds) < 3:
        print(f"{scenario}: {len(seeds)} seeds tested, too few for an interval")
        return
    print(f"{scenario}, test MF % of best/ per training seed: mean (seeds 100000+ / 500000+), 300")
    print("aggressive episodes per block, mask on; C % is the mean over both blocks")
    print()
    print("| φ | " + " | ".join(f"seed {s}" for s in seeds) + " | mean [95 % t] | sd | C % |")
    print("|---|" + "---|" * (len(seeds) + 3))
    mf: dict[int, list[float]] = {}
    for phi in (45, 0):
        rows = [tests(scenario, phi, s) for s in seeds]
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


def main() -> None:
    table("merge")
    print()
    table("exit")


if __name__ == "__main__":
    main()
