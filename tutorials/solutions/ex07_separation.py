"""Notebook 07, exercise 3: find a pair of approaches whose C intervals do not overlap in the
committed comparison table; if there is none, how many test episodes separate 10 % from 20 %?

Two rates are "shown different" here when their 95 % Wilson intervals do not overlap (a
conservative rule; a two-proportion test needs fewer episodes). The answer is the smallest
number of episodes per approach for which the intervals of the expected counts separate.

The committed table (``results/comparison/comparison.csv``, 30 test episodes per cell) has such
pairs: under every behaviour the full method's C interval lies clear of every baseline's (with
aggressive HVs 16.7 % [7.3, 33.6] against 66.7 % [48.8, 80.8] for the nearest, the Conv3D DQN
without mask): 12 such pairs, and 6 more among the baselines, 18 in all. Such gaps of 40 points
and more show at 30 episodes; separating 10 % from 20 % takes 208 episodes per approach.
"""

from __future__ import annotations

import csv
from itertools import combinations
from pathlib import Path

from mixedtraffic.evaluation.metrics import wilson_interval

COMPARISON = Path(__file__).resolve().parents[2] / "results" / "comparison" / "comparison.csv"


def intervals_separate(rate_a: float, rate_b: float, episodes: int) -> bool:
    """Whether the Wilson intervals of ``rate_a`` and ``rate_b`` (fractions) over ``episodes`` are
    disjoint."""
    low, high = sorted((rate_a, rate_b))
    a = wilson_interval(round(low * episodes), episodes)
    b = wilson_interval(round(high * episodes), episodes)
    return a.high < b.low


def episodes_to_separate(rate_a: float, rate_b: float, limit: int = 100_000) -> int:
    """Smallest episode count whose intervals separate ``rate_a`` from ``rate_b``."""
    if rate_a == rate_b:
        raise ValueError(f"rate_a={rate_a!r} equals rate_b: no episode count separates them")
    for episodes in range(1, limit + 1):
        if intervals_separate(rate_a, rate_b, episodes) and all(
            intervals_separate(rate_a, rate_b, n) for n in range(episodes, episodes + 20)
        ):
            return episodes
    raise ValueError(f"no separation within limit={limit} episodes")


def separated_pairs(
    path: str | Path = COMPARISON, metric: str = "C"
) -> list[tuple[str, str, str, tuple[float, float, float], tuple[float, float, float]]]:
    """Pairs of approaches, within one behaviour, whose ``metric`` intervals do not overlap:
    (behaviour, lower approach, higher approach, its (value, low, high), the other's) [%]."""
    with Path(path).open() as handle:
        rows = list(csv.DictReader(handle))
    found = []
    for behaviour in dict.fromkeys(row["behaviour"] for row in rows):
        cells = {
            row["approach"]: tuple(
                float(row[k]) for k in (metric, f"{metric}_low", f"{metric}_high")
            )
            for row in rows
            if row["behaviour"] == behaviour
        }
        for a, b in combinations(cells, 2):
            low, high = sorted((a, b), key=lambda name: cells[name][0])
            if cells[low][2] < cells[high][1]:
                found.append((behaviour, low, high, cells[low], cells[high]))
    return found


def main() -> None:
    pairs = separated_pairs()
    print(f"{len(pairs)} pairs of approaches with disjoint C intervals in {COMPARISON.name}:")
    for behaviour, low, high, a, b in pairs:
        print(f"  {behaviour:12} {low} {a[0]:.1f} % [{a[1]:.1f}, {a[2]:.1f}] < "
              f"{high} {b[0]:.1f} % [{b[1]:.1f}, {b[2]:.1f}]")
    print("10 % vs 20 %:", episodes_to_separate(0.10, 0.20), "episodes per approach")


if __name__ == "__main__":
    main()
