"""Notebook 03, exercise 3: a mission-failure version of the paper's performance gain.

PG_safety = C(egoistic) − C(social) [percentage points]. With mission failure instead of
crashes, PG_MF = MF(egoistic AVs) − MF(social AVs), per behaviour, computed from the table
``share_table(rows, "mission_failed")`` returns: ``{behaviour: {policy: (share, low, high)}}``.
"""

from __future__ import annotations

from collections.abc import Mapping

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
