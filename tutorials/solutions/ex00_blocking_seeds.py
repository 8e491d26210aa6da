"""Notebook 00, exercises 1 and 2: how often does the merge fail behind blocking AVs?

Run the scripted ``Blocking`` policy (and, for contrast, ``Yielding``) on seeds 0..4 and count
the episodes whose mission was not accomplished, once with aggressive and once with
conservative human drivers.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import gymnasium as gym

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.policies import Blocking, Yielding
from mixedtraffic.viz import run_rollout


def merge_failures(
    policy: Any, seeds: Iterable[int], behaviour: str = "aggressive", config: dict[str, Any] | None = None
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
