"""Notebook 03, exercises 1 and 2: which axis of aggressiveness matters more, lateral or
longitudinal?

Exercise 1 compares the merge with graded drivers ``{"lateral": 1, "longitudinal": 0}`` (MOBIL
aggressive: impolite, eager lane changes; IDM conservative) and
``{"lateral": 0, "longitudinal": 1}`` (IDM aggressive: short time gaps, hard acceleration; MOBIL
conservative). Exercise 2 repeats it in the exit scenario. The AVs are the shipped social and
egoistic checkpoints of the scenario (``merge-social``/``merge-egoistic``,
``exit-social``/``exit-egoistic``), behind the 1.5 s mask, on the notebook's seeds (100000 on).

"Matters more" is read two ways: which axis makes the mission fail more often (over both AV
policies), and under which axis the social AVs gain most over the egoistic ones (MF egoistic −
MF social, the mission version of the paper's performance gain). ``main`` prints both, with the
95 % Wilson intervals: at 10 episodes per bar a difference whose intervals overlap is not shown.

At 10 episodes per bar (seeds 100000–100009), merge: MF social 20 % [6, 51] and egoistic
50 % [24, 76] under the lateral axis, 40 % [17, 69] and 100 % [72, 100] under the longitudinal
one; exit: 50 % [24, 76] and 60 % [31, 83] (lateral), 90 % [60, 98] and 100 % [72, 100]
(longitudinal). So the longitudinal axis (short gaps that leave no room) fails more missions in
both scenarios, and in the merge the social AVs gain more there (+60 pp against +30 pp); the
pattern is the same in exit, but smaller gains (+10 pp on both axes: the exit checkpoints are
small kinematics networks, ``mixedtraffic/checkpoints/README.md``). No pair of intervals of one
policy across the two axes is disjoint yet: the direction is suggested, not shown.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from mixedtraffic import checkpoints
from mixedtraffic.viz.compare import compare_policies, share_table

AXES: dict[str, dict[str, float]] = {
    "lateral": {"lateral": 1.0, "longitudinal": 0.0},
    "longitudinal": {"lateral": 0.0, "longitudinal": 1.0},
}
SEED = 100_000  # the notebook's first test seed
THRESHOLD = 1.5  # [s]

Interval = tuple[float, float, float]


def learned_pair(scenario: str = "merge") -> dict[str, Any]:
    """The shipped social and egoistic AVs of one scenario."""
    return {kind: checkpoints.pretrained(f"{scenario}-{kind}") for kind in ("social", "egoistic")}


def axis_table(
    policies: Mapping[str, Any],
    scenario: str = "merge",
    episodes: int = 10,
    seed: int = SEED,
    config: dict[str, Any] | None = None,
    threshold: float = THRESHOLD,
) -> dict[str, dict[str, Interval]]:
    """Mission failure [%] with its 95 % Wilson interval: ``{axis: {policy: (share, low,
    high)}}``."""
    rows = []
    for axis, behaviour in AXES.items():
        for row in compare_policies(
            dict(policies), behaviours=(behaviour,), episodes=episodes, seed=seed,
            scenario=scenario, threshold=threshold, config=config,
        ):  # fmt: skip
            rows.append({**row, "axis": axis})
    return share_table(rows, "mission_failed", group="axis")


def harder_axis(table: Mapping[str, Mapping[str, Interval]]) -> str:
    """The axis with the higher mission failure, averaged over the policies."""
    return max(table, key=lambda axis: sum(v[0] for v in table[axis].values()) / len(table[axis]))


def cooperation_gain(
    table: Mapping[str, Mapping[str, Interval]], social: str = "social", egoistic: str = "egoistic"
) -> dict[str, float]:
    """MF(egoistic) − MF(social) per axis [percentage points]: positive when the social AVs fail
    less."""
    return {axis: row[egoistic][0] - row[social][0] for axis, row in table.items()}


def separated(a: Interval, b: Interval) -> bool:
    """Whether two (share, low, high) intervals do not overlap."""
    return a[2] < b[1] or b[2] < a[1]


def report(table: Mapping[str, Mapping[str, Interval]], scenario: str) -> list[str]:
    lines = []
    for axis, row in table.items():
        cells = ", ".join(
            f"{name} {v[0]:.0f} % [{v[1]:.0f}, {v[2]:.0f}]" for name, v in row.items()
        )
        lines.append(f"{scenario} {axis:12} MF: {cells}")
    gain = cooperation_gain(table)
    lines.append(
        f"{scenario}: more failures under the {harder_axis(table)} axis; social gain "
        + ", ".join(f"{axis} {g:+.0f} pp" for axis, g in gain.items())
    )
    first, second = (table[axis] for axis in AXES)
    shown = [name for name in first if separated(first[name], second[name])]
    lines.append(
        f"{scenario}: axes told apart (intervals disjoint) for: {', '.join(shown) or 'no policy'}"
    )
    return lines


def main(episodes: int = 10) -> None:
    tables = {}
    for scenario in ("merge", "exit"):
        tables[scenario] = axis_table(learned_pair(scenario), scenario, episodes)
        for line in report(tables[scenario], scenario):
            print(line)
    same = harder_axis(tables["merge"]) == harder_axis(tables["exit"])
    print("exercise 2: the same axis is harder in exit as in merge:", same)


if __name__ == "__main__":
    main()
