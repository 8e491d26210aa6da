"""Notebook 05, exercise 1: does ``share_experience=True`` make the return curve rise sooner?

With ``share_experience=True`` the partners' transitions (and their unsafe pairs) go into the
replay buffer too: about N = 4 times as many transitions per env step, all from the one shared
network, so valid off-policy data. Train the notebook's run twice on the same budget and seed,
without and with sharing, and compare the learner's training return over the run: the mean over
each quarter of the episodes, and the mean over the first half ("rises sooner" = higher there).

The buffer part is certain: at the notebook's budget (120 episodes, seed 0, about 2,400 env
steps, 30 s for both runs on a 2-core machine) the plain run stores 2,739 transitions, the shared
one fills its 8,000-transition buffer. The curve part is one seed of a short run. Measured so,
the shared run's quarter means are higher in every quarter (10.5, 41.7, 16.1, 36.7 against 6.7,
33.3, 9.9, 30.0), so it does rise sooner here, but single episode returns spread by ±40, far more
than the 4–8 points between the curves: a direction to check over seeds, not a result.
``results/learning.md`` holds longer runs with sharing (1,500 episodes).
"""

from __future__ import annotations

import csv
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from _notebook05 import notebook_config  # the solutions' folder is on the path when they run

from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.learning.training_run import run_training


@dataclass(frozen=True)
class Run:
    """What one training run left: the learner's return per episode and the buffer's size."""

    returns: np.ndarray
    buffer_transitions: int
    env_steps: int


def train(config: TrainingConfig, out: str | Path) -> Run:
    """Train ``config`` into ``out`` and read its ``episodes.csv``."""
    model = run_training(config, out, progress=False).model
    with (Path(out) / "episodes.csv").open() as handle:
        returns = np.array([float(row["return"]) for row in csv.DictReader(handle)])
    return Run(returns, int(model.replay_buffer.size()), int(model.num_timesteps))


def with_and_without(config: TrainingConfig, out: str | Path) -> dict[bool, Run]:
    """The same run without and with shared experience: ``{share_experience: Run}``."""
    return {
        share: train(replace(config, share_experience=share), Path(out) / f"share-{share}")
        for share in (False, True)
    }


def quarter_means(returns: np.ndarray) -> list[float]:
    """Mean return over each quarter of the episodes."""
    return [float(np.mean(part)) for part in np.array_split(returns, 4) if part.size]


def rises_sooner(runs: dict[bool, Run]) -> bool:
    """Whether the shared run's mean return over the first half of training is the higher."""
    half = {
        share: float(np.mean(run.returns[: max(1, run.returns.size // 2)]))
        for share, run in runs.items()
    }
    return half[True] > half[False]


def main(episodes: int = 120) -> None:
    config = notebook_config(episodes=episodes, checkpoint_every=max(1, episodes // 2))
    with tempfile.TemporaryDirectory() as folder:
        runs = with_and_without(config, folder)
    for share, run in runs.items():
        quarters = ", ".join(f"{q:6.2f}" for q in quarter_means(run.returns))
        print(
            f"share_experience={share!s:5}: {run.env_steps} env steps, {run.buffer_transitions} "
            f"transitions in the buffer; mean return per quarter: {quarters}"
        )
    spread = float(np.std(runs[False].returns))
    print(f"shared run higher over the first half: {rises_sooner(runs)} "
          f"(one seed; episode returns spread by ±{spread:.1f})")


if __name__ == "__main__":
    main()
