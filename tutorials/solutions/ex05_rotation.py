"""Notebook 05, exercise 2: ``ROTATION_STEPS`` at 50 and at 5000. What does the learner plot show?

Every ``rotation_steps`` env steps the frozen copy catches up (w⁻ ← w⁺) and the learner role
passes to the next AV at the next episode start. The notebook's budget is 120 episodes of at most
20 steps, at most 2,400 env steps, so:

- at 50 steps the copy is synced about every two or three episodes and the learner plot is a
  staircase through AVs 0, 1, 2, 3, 0, ...: every AV gets its turn, and the partners drive with
  a network at most 50 steps old;
- at 5000 steps no sync ever happens: the plot is a flat line at AV 0, and the partners drive
  with the initial random network for the whole run. Their world is stationary (the point of the
  frozen copy), but it is the world of random partners, not of the trained ones.

"Steadier" is measured here on the learner's training return: its spread over the second half
of the run and its mean change from one episode to the next. At the notebook's budget (seed 0,
30 s for both runs on a 2-core machine): 47 syncs and 47 learner changes at 50 steps, none at
5000. The 5000-step run is by far the steadier, a spread of 2.8 against 60.3 and a mean change
of 3.1 against 34.6. Read it with care: its return is always AV 0's, among random partners, while
at 50 steps the return is that of whichever AV learns, the follower that earns the mission bonus
(w = 200) included. Steadier, here, partly means "always the same AV in the same world". One seed:
check it over seeds before you believe it.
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
class RotationRun:
    """One run's learner log.

    :param learners: the learner AV of each episode (the notebook's learner plot)
    :param returns: the learner's return per episode
    :param syncs: syncs w⁻ ← w⁺ done
    """

    learners: list[int]
    returns: np.ndarray
    syncs: int

    @property
    def learner_changes(self) -> int:
        return sum(a != b for a, b in zip(self.learners, self.learners[1:], strict=False))

    @property
    def second_half_spread(self) -> float:
        """Standard deviation of the return over the second half of the episodes."""
        return float(np.std(self.returns[self.returns.size // 2 :]))

    @property
    def mean_jump(self) -> float:
        """Mean |return change| from one episode to the next."""
        return float(np.mean(np.abs(np.diff(self.returns)))) if self.returns.size > 1 else 0.0


def rotation_run(config: TrainingConfig, out: str | Path) -> RotationRun:
    """Train ``config`` into ``out`` and read its learner log."""
    trainer = run_training(config, out, progress=False)
    with (Path(out) / "episodes.csv").open() as handle:
        log = list(csv.DictReader(handle))
    return RotationRun(
        [int(row["learner"]) for row in log],
        np.array([float(row["return"]) for row in log]),
        trainer.syncs,
    )


def compare_rotations(
    config: TrainingConfig, out: str | Path, rotations: tuple[int, ...] = (50, 5000)
) -> dict[int, RotationRun]:
    """The same run at each ``rotation_steps``."""
    return {
        steps: rotation_run(replace(config, rotation_steps=steps), Path(out) / f"rotation-{steps}")
        for steps in rotations
    }


def main(episodes: int = 120) -> None:
    config = notebook_config(episodes=episodes, checkpoint_every=max(1, episodes // 2))
    with tempfile.TemporaryDirectory() as folder:
        runs = compare_rotations(config, folder)
    for steps, run in runs.items():
        print(
            f"rotation_steps={steps:5d}: {run.syncs} syncs, {run.learner_changes} learner changes, "
            f"learners seen {sorted(set(run.learners))}; return spread over the second half "
            f"{run.second_half_spread:.2f}, mean episode-to-episode change {run.mean_jump:.2f}"
        )
    steadier = min(runs, key=lambda steps: runs[steps].second_half_spread)
    print(
        "steadier training return (smaller second-half spread, one seed): "
        f"rotation_steps={steadier}"
    )


if __name__ == "__main__":
    main()
