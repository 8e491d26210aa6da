"""Notebook 04, exercise 3: what a large threshold costs the yielding AVs' missions, 1.5 s against 3
s.

A larger threshold removes more actions. Yielding AVs brake to open a gap for the merging car;
with a long threshold the mask replaces more of their SLOWER (a tailgater behind) and of their
lane changes, so the gap may come too late. Run the yielding AVs on the same seeds behind the
mask at 1.5 s and at 3 s and compare the mission failures (95 % Wilson intervals), the
interventions per episode and the crashes, pooled over conservative, moderate and aggressive HVs.
``main`` uses 10 seeds per behaviour (30 episodes per threshold) and prints the comparison.

Measured that way (seeds 0–9), the cost does not show in the missions: MF 10.0 % [3.5, 25.6] at
1.5 s and 3.3 % [0.6, 16.7] at 3 s (overlapping intervals: no difference shown), no crash at
either, the same distance travelled (431 and 435 m). It shows in the interventions: the mask
replaces 2.0 of the 80 AV decisions of an episode (4 AVs × 20 steps) at 1.5 s, 9.6 at 3 s. Whether
that costs missions needs more episodes, or a policy that relies on the
actions the long threshold removes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from mixedtraffic.evaluation.metrics import mean_interval, wilson_interval
from mixedtraffic.policies import Yielding
from mixedtraffic.viz.compare import compare_policies

BEHAVIOURS = ("conservative", "moderate", "aggressive")


def yielding_rows(
    thresholds: Sequence[float] = (1.5, 3.0),
    behaviours: Sequence[str] = BEHAVIOURS,
    episodes: int = 10,
    seed: int = 0,
    config: dict[str, Any] | None = None,
) -> dict[float, list[dict[str, Any]]]:
    """Episode rows of yielding AVs behind the mask, per threshold [s]."""
    return {
        float(t): compare_policies(
            {"yielding": Yielding()}, behaviours=behaviours, episodes=episodes, seed=seed,
            threshold=float(t), config=config,
        )  # fmt: skip
        for t in thresholds
    }


def costs(rows: dict[float, list[dict[str, Any]]]) -> dict[float, dict[str, Any]]:
    """Per threshold: mission failure and crash rates (%), mean distance travelled [m] (Estimates)
    and mean interventions per episode."""
    out = {}
    for threshold, cell in rows.items():
        failed = sum(r["mission"] != "accomplished" for r in cell)
        out[threshold] = {
            "episodes": len(cell),
            "mission_failure": wilson_interval(failed, len(cell)),
            "crash": wilson_interval(sum(bool(r["crash"]) for r in cell), len(cell)),
            "interventions": float(np.mean([r["interventions"] for r in cell])),
            "distance": mean_interval([r["distance_m"] for r in cell], "m"),
        }
    return out


def main(episodes: int = 10) -> None:
    result = costs(yielding_rows(episodes=episodes))
    for threshold, cost in result.items():
        print(
            f"threshold {threshold:3.1f} s, {cost['episodes']} episodes: MF "
            f"{cost['mission_failure']}, "
            f"C {cost['crash']}, DT {cost['distance']}, "
            f"{cost['interventions']:.1f} interventions per episode"
        )
    low, high = (result[t] for t in sorted(result))
    extra = high["mission_failure"].value - low["mission_failure"].value
    overlap = high["mission_failure"].low <= low["mission_failure"].high
    print(
        f"3 s against 1.5 s: {extra:+.1f} pp of failed missions "
        f"({'intervals overlap: not shown at this budget' if overlap else 'intervals disjoint'})"
    )


if __name__ == "__main__":
    main()
