"""Notebook 00, exercises 1 and 2: how often does the merge fail behind blocking AVs?

Run the scripted ``Blocking`` policy (and, for contrast, ``Yielding``) on seeds 0..4 and count
the episodes whose mission was not accomplished, once with aggressive and once with
conservative human drivers.

Default merge traffic (18 HVs, 20 s), no mask: behind blocking AVs the merge fails in 5 of 5
episodes with aggressive HVs, but in only 1 of 5 with conservative ones, whose long time gaps
(T = 3 s) leave room; yielding AVs fail 1 of 5 and 0 of 5. So blocking AVs can still make the
merge fail with conservative drivers, but rarely: the human drivers do much of the AVs' work.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import gymnasium as gym

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.policies import Blocking, Yielding
from mixedtraffic.viz import run_rollout


def merge_failures(
    policy: Any,
    seeds: Iterable[int],
    behaviour: str = "aggressive",
    config: dict[str, Any] | None = None,
) -> list[bool]:
    """One entry per seed: True when the merge (the mission) failed."""
    env = gym.make("mixedtraffic/merge-v0", config={**(config or {}), "behaviour": behaviour})
    try:
        return [
            run_rollout(env, policy, seed, substeps=False).mission["status"] != "accomplished"
            for seed in seeds
        ]
    finally:
        env.close()


def main() -> None:
    for behaviour in ("aggressive", "conservative"):
        for name, policy in (("blocking", Blocking()), ("yielding", Yielding())):
            failed = merge_failures(policy, range(5), behaviour)
            print(f"{behaviour:12} {name:9} failed {sum(failed)} of {len(failed)}")


if __name__ == "__main__":
    main()
