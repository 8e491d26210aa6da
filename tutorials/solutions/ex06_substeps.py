"""Notebook 06, exercise 3: record with ``substeps=False``. How much smaller is the file, and what
do you lose when scrubbing?

With ``substeps=True`` (the default) the recording logs every simulation frame, 15 per 1-s
decision (``simulation_frequency / policy_frequency``); with ``substeps=False`` only the decision
frames. Record the notebook's episode both ways and compare the file sizes and the rows logged
per entity (``entity_rows``).

The ``world/...`` entities (the 2D view) lose 14 rows in 15: scrubbing then jumps from one
decision to the next and the cars teleport 20–30 m, so a lane change or a near miss between two
decisions is no longer visible. The time series (``speed/``, ``reward/``, ``safety/``) and the
event log are logged once per decision anyway and keep every row. Seed 0, aggressive merge,
20 decisions: the world entities keep 42 of their 602 rows (21 frames instead of 301), but the
file only shrinks from 0.47 MB to 0.31 MB, two thirds: the time series (880 reward rows, 480
safety rows, 80 speed rows) are a large part of it, and they are the same in both files.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import gymnasium as gym

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.policies import Yielding
from mixedtraffic.safety import SafetyMask
from mixedtraffic.viz.rerun import entity_rows, record_rollout

AV_SPEEDS = (10.0, 15.0, 20.0, 25.0, 30.0)  # [m/s] the env's av_target_speeds, as in the notebook


def record_both(
    folder: str | Path, seed: int = 0, config: dict[str, Any] | None = None
) -> dict[bool, tuple[int, dict[str, int]]]:
    """Record the notebook's yielding episode with and without substeps:
    ``{substeps: (file size [bytes], rows per entity)}``."""
    env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive", **(config or {})})
    mask = SafetyMask(threshold=1.5, target_speeds=AV_SPEEDS)
    out = {}
    try:
        for substeps in (True, False):
            path = Path(folder) / f"merge-yielding-seed{seed}-substeps{substeps}.rrd"
            record_rollout(env, Yielding(), path, seed=seed, mask=mask, substeps=substeps,
                           recording_id=f"substeps-{substeps}")  # fmt: skip
            out[substeps] = (path.stat().st_size, entity_rows(path))
    finally:
        env.close()
    return out


def rows_by_group(rows: dict[str, int]) -> dict[str, int]:
    """Rows summed over the first part of the entity path (``world``, ``speed``, ``events``,
    ...)."""
    groups: dict[str, int] = {}
    for entity, count in rows.items():
        group = entity.strip("/").split("/")[0]
        if group.startswith("__"):  # rerun's own static properties
            continue
        groups[group] = groups.get(group, 0) + count
    return groups


def main(seed: int = 0) -> None:
    with tempfile.TemporaryDirectory() as folder:
        both = record_both(folder, seed)
    (full_size, full_rows), (slim_size, slim_rows) = both[True], both[False]
    print(f"substeps=True  {full_size / 1e6:5.2f} MB\nsubsteps=False {slim_size / 1e6:5.2f} MB "
          f"({slim_size / full_size:.0%} of the size)")
    full, slim = rows_by_group(full_rows), rows_by_group(slim_rows)
    for group in sorted(full):
        print(f"  {group:8} rows: {full[group]:6d} with substeps, {slim.get(group, 0):6d} without")
    print(
        "lost: the world/ frames between decisions (smooth motion); kept: every time series and "
        "event"
    )


if __name__ == "__main__":
    main()
