"""Notebook 05, exercise 4: an egoistic run (φ = 0) against your social one. How many test episodes
separate their mission failures?

Train the notebook's run twice on the same budget and seed, at φ = 45° (social) and φ = 0
(egoistic), then test both on the same seeded aggressive merges (seeds 100000 on, mask 1.5 s,
the notebook's test config) and compare MF with its 95 % Wilson interval.

How many test episodes separate them: the smallest n for which the Wilson intervals of the two
observed rates, taken over n episodes each, no longer overlap (the rule of ``ex07_separation``;
a two-proportion test needs fewer). Equal rates are never separated; 10 % against 20 % needs 208
episodes per policy, 60 % against 100 % 17, 90 % against 100 % 76.

At the notebook's budget (120 training episodes, seed 0, 20 test episodes; 35 s on a 2-core
machine) both runs fail every aggressive merge, MF 100 % [83.9, 100] each: equal rates, which no
number of test episodes separates. 120 episodes teach neither network to make room; the shipped
pair (10,000 episodes) does, 30 % against 100 % on the notebook's 20 episodes, which 7 episodes
per policy would already separate.
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path
from typing import Any

from _notebook05 import notebook_config  # the solutions' folder is on the path when they run

from mixedtraffic.evaluation.metrics import Estimate, evaluate, wilson_interval
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.learning.training_run import run_training

PHIS = {"social": 45.0, "egoistic": 0.0}  # [°]


def train_pair(config: TrainingConfig, out: str | Path) -> dict[str, Any]:
    """The social and the egoistic run of ``config``: ``{name: trained model}``."""
    return {
        name: run_training(replace(config, phi_degrees=phi), Path(out) / name, progress=False).model
        for name, phi in PHIS.items()
    }


def mission_failures(
    models: dict[str, Any], config: TrainingConfig, episodes: int = 20, seed: int = 100_000
) -> dict[str, Estimate]:
    """MF [%] of each model on the same aggressive test merges, in the run's traffic size."""
    test = {"behaviour": "aggressive", "humans_count": config.humans, "duration": config.duration,
            "safety": {"threshold": 1.5}}  # fmt: skip
    return {
        name: evaluate(model, config.env_id, test, episodes, seed=seed).mission_failure
        for name, model in models.items()
    }


def episodes_to_separate(rate_a: float, rate_b: float, limit: int = 100_000) -> int | None:
    """Smallest n whose Wilson intervals of ``rate_a`` and ``rate_b`` [%] over n episodes are
    disjoint (and stay so for the next 20 n); None if they never are within ``limit``."""
    if rate_a == rate_b:
        return None
    low, high = sorted((rate_a / 100, rate_b / 100))

    def disjoint(n: int) -> bool:
        return wilson_interval(round(low * n), n).high < wilson_interval(round(high * n), n).low

    for n in range(1, limit + 1):
        if all(disjoint(m) for m in range(n, n + 20)):
            return n
    return None


def main(episodes: int = 120, test_episodes: int = 20) -> None:
    config = notebook_config(episodes=episodes, checkpoint_every=max(1, episodes // 2))
    with tempfile.TemporaryDirectory() as folder:
        models = train_pair(config, folder)
        failures = mission_failures(models, config, test_episodes)
    for name, estimate in failures.items():
        print(f"{name:9} (φ = {PHIS[name]:g}°), {episodes} training episodes: MF {estimate}")
    needed = episodes_to_separate(failures["social"].value, failures["egoistic"].value)
    if needed is None:
        print("equal rates: no number of test episodes separates them")
    else:
        print(f"test episodes per policy to separate {failures['social'].value:.0f} % from "
              f"{failures['egoistic'].value:.0f} %: {needed} (this test used {test_episodes})")


if __name__ == "__main__":
    main()
