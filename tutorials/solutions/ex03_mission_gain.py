"""Notebook 03, exercise 3: a mission-failure version of the paper's performance gain.

PG_safety = C(egoistic) − C(social) [percentage points]. With mission failure instead of
crashes, PG_MF = MF(egoistic AVs) − MF(social AVs), per behaviour, computed from the table
``share_table(rows, "mission_failed")`` returns: ``{behaviour: {policy: (share, low, high)}}``.

``main`` measures it as the notebook does (shipped merge checkpoints, mask 1.5 s, 10 episodes per
cell from seed 100000) and gets the notebook's numbers, MF social/egoistic 20/30 % with conservative
HVs,
20/50 % with moderate ones and 40/100 % with aggressive ones, so PG_MF = 10, 30 and 60 pp: it
grows with aggressiveness. Only the aggressive cell's intervals are disjoint at 10 episodes; on
300 episodes per cell (``mixedtraffic/checkpoints/README.md``) the gains are 5.7, 49.3 and 77.0 pp.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from mixedtraffic import checkpoints
from mixedtraffic.viz.compare import compare_policies, share_table

BEHAVIOURS = ("conservative", "moderate", "aggressive")

Interval = tuple[float, float, float]


def mission_failure_gain(
    table: Mapping[str, Mapping[str, Interval]], social: str, egoistic: str
) -> dict[str, float]:
    """PG_MF per behaviour [percentage points]: positive when the social AVs fail less."""
    missing = [b for b, row in table.items() if social not in row or egoistic not in row]
    if missing:
        raise ValueError(f"behaviours {missing} lack policy {social!r} or {egoistic!r}")
    return {behaviour: row[egoistic][0] - row[social][0] for behaviour, row in table.items()}


def grows_with_aggressiveness(gain: Mapping[str, float], order: tuple[str, ...] = (
    "conservative", "moderate", "aggressive")) -> bool:
    """Whether the gain never shrinks from conservative to aggressive HVs."""
    values = [gain[b] for b in order if b in gain]
    return all(a <= b for a, b in zip(values, values[1:], strict=False))


def measured_table(
    policies: Mapping[str, Any] | None = None,
    behaviours: Sequence[str] = BEHAVIOURS,
    episodes: int = 10,
    seed: int = 100_000,
    config: dict[str, Any] | None = None,
    threshold: float = 1.5,
) -> dict[str, dict[str, Interval]]:
    """The notebook's mission-failure table for the shipped social and egoistic merge AVs."""
    if policies is None:
        policies = {k: checkpoints.pretrained(f"merge-{k}") for k in ("social", "egoistic")}
    rows = compare_policies(
        dict(policies), behaviours=behaviours, episodes=episodes, seed=seed, threshold=threshold,
        config=config,
    )  # fmt: skip
    return share_table(rows, "mission_failed")


def main(episodes: int = 10) -> None:
    table = measured_table(episodes=episodes)
    gain = mission_failure_gain(table, "social", "egoistic")
    for behaviour in BEHAVIOURS:
        social, egoistic = table[behaviour]["social"], table[behaviour]["egoistic"]
        print(
            f"{behaviour:12} MF social {social[0]:5.1f} % [{social[1]:.0f}, {social[2]:.0f}], "
            f"egoistic {egoistic[0]:5.1f} % [{egoistic[1]:.0f}, {egoistic[2]:.0f}]: "
            f"PG_MF = {gain[behaviour]:+.1f} pp"
        )
    print("PG_MF grows with aggressiveness:", grows_with_aggressiveness(gain))


if __name__ == "__main__":
    main()
