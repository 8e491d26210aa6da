"""Notebook 07, exercise 3: how many test episodes separate a 10 % crash rate from 20 %?

Two rates are "shown different" here when their 95 % Wilson intervals do not overlap (a
conservative rule; a two-proportion test needs fewer episodes). The answer is the smallest
number of episodes per approach for which the intervals of the expected counts separate.
"""

from __future__ import annotations

from mixedtraffic.metrics import wilson_interval


def intervals_separate(rate_a: float, rate_b: float, episodes: int) -> bool:
    """Whether the Wilson intervals of ``rate_a`` and ``rate_b`` (fractions) over ``episodes`` are disjoint."""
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


if __name__ == "__main__":
    print("10 % vs 20 %:", episodes_to_separate(0.10, 0.20), "episodes per approach")
