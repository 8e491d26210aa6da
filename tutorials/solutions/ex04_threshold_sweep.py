"""Notebook 04, exercise 2: the crash rate of random AVs against the mask's threshold.

Random AVs (a uniformly random meta-action per AV and step) are the notebook's stress test. Run
them on the same seeds behind the mask at thresholds 0 (no mask), 0.5, 1, 1.5 and 3 s, and count
the episodes with an AV crash, pooled over conservative, moderate and aggressive HVs, with their
95 % Wilson intervals. The random generator restarts from the same seed at every threshold, so the
thresholds differ only by what the mask replaces (common random numbers).

"Flattens" is read as the smallest threshold from which the rate stays within ``tolerance``
percentage points of the rate at 3 s. ``main`` (10 episodes per behaviour and threshold, seeds
0–9, 30 episodes per threshold) gives AV crashes in 100 % [88.6, 100] of the episodes without
the mask, 6.7 % [1.8, 21.3] at 0.5 s, 0 % [0, 11.4] at 1 s, 6.7 % at 1.5 s and 3.3 % [0.6, 16.7]
at 3 s: the curve flattens from 0.5 s on, and the differences beyond it are noise (their
intervals overlap). The cost keeps rising: 15.7 interventions per episode at 0.5 s,
21.8 at 3 s.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mixedtraffic.evaluation.metrics import wilson_interval
from mixedtraffic.viz.compare import compare_policies
from mixedtraffic.viz.human_driving import RandomPolicy

THRESHOLDS = (0.0, 0.5, 1.0, 1.5, 3.0)  # [s]
BEHAVIOURS = ("conservative", "moderate", "aggressive")

Interval = tuple[float, float, float]


def random_av_rows(
    thresholds: Sequence[float] = THRESHOLDS,
    behaviours: Sequence[str] = BEHAVIOURS,
    episodes: int = 10,
    seed: int = 0,
    config: dict[str, Any] | None = None,
) -> dict[float, list[dict[str, Any]]]:
    """Episode rows of random AVs (``compare_policies``) per threshold [s]."""
    return {
        float(t): compare_policies(
            {"random": RandomPolicy(seed)}, behaviours=behaviours, episodes=episodes, seed=seed,
            threshold=float(t), config=config,
        )  # fmt: skip
        for t in thresholds
    }


def crash_rates(rows: Mapping[float, list[dict[str, Any]]]) -> dict[float, Interval]:
    """Share of episodes with an AV crash [%] and its 95 % Wilson interval, per threshold."""
    rates = {}
    for threshold, cell in rows.items():
        estimate = wilson_interval(sum(bool(r["av_crash"]) for r in cell), len(cell))
        rates[threshold] = (estimate.value, estimate.low, estimate.high)
    return rates


def interventions(rows: Mapping[float, list[dict[str, Any]]]) -> dict[float, float]:
    """Mean mask interventions per episode, per threshold."""
    return {t: float(np.mean([r["interventions"] for r in cell])) for t, cell in rows.items()}


def flattens_at(rates: Mapping[float, Interval], tolerance: float = 5.0) -> float:
    """Smallest threshold from which every rate lies within ``tolerance`` pp of the last one."""
    thresholds = sorted(rates)
    last = rates[thresholds[-1]][0]
    for k, threshold in enumerate(thresholds):
        if all(abs(rates[t][0] - last) <= tolerance for t in thresholds[k:]):
            return threshold
    return thresholds[-1]


def main(episodes: int = 10) -> None:
    rows = random_av_rows(episodes=episodes)
    rates, counts = crash_rates(rows), interventions(rows)
    n = len(next(iter(rows.values())))
    print(f"random AVs, {n} episodes per threshold (3 behaviours × {episodes} seeds):")
    for threshold, (share, low, high) in rates.items():
        print(
            f"  threshold {threshold:3.1f} s: AV crash {share:5.1f} % [{low:4.1f}, {high:5.1f}], "
            f"{counts[threshold]:4.1f} interventions per episode"
        )
    print(f"the curve flattens (within 5 pp of the 3 s rate) from {flattens_at(rates):g} s on")


if __name__ == "__main__":
    main()
