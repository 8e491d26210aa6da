"""Notebook 05, exercise 3: continue a training run where it stopped.

``run_training(config, out, resume=True)`` restores ``<out>/checkpoint`` (network, replay buffer,
frozen copy w⁻, learner role) and trains on to the new budget; ``episodes.csv`` keeps growing.
The checkpoint holds the last multiple of ``checkpoint_every`` episodes and the end of the run.

So a finished run restarts from its last episode: ``main`` trains notebook 05's run for 20
episodes, resumes it to 30, and the new lines of ``episodes.csv`` go on from episode 21 (the
log's ``episode`` column counts from 1), with the ε schedule, the buffer and the learner role
where they were.
"""

from __future__ import annotations

import csv
import tempfile
from dataclasses import replace
from pathlib import Path

from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.learning.training_run import run_training


def train_then_resume(
    config: TrainingConfig, out: str | Path, more_episodes: int
) -> tuple[int, int]:
    """Train ``config``, then resume for ``more_episodes``; episodes done after each part."""
    first = run_training(config, out, progress=False).model.completed_episodes
    assert config.episodes is not None
    longer = replace(config, episodes=config.episodes + more_episodes)
    second = run_training(longer, out, resume=True, progress=False).model.completed_episodes
    return first, second


def logged_episodes(out: str | Path) -> int:
    """Lines of ``episodes.csv``: one per training episode, over all parts of the run."""
    with (Path(out) / "episodes.csv").open() as handle:
        return sum(1 for _ in csv.DictReader(handle))


def logged_episode_numbers(out: str | Path) -> list[int]:
    """The ``episode`` column of ``episodes.csv``."""
    with (Path(out) / "episodes.csv").open() as handle:
        return [int(row["episode"]) for row in csv.DictReader(handle)]


def main(episodes: int = 20, more_episodes: int = 10) -> None:
    config = TrainingConfig(
        scenario="merge", behaviour="mixed", phi_degrees=45, humans=18, duration=20.0,
        episodes=episodes, rotation_steps=300, checkpoint_every=max(1, episodes // 2), seed=0,
        dqn={"prefill_episodes": 10},
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as out:
        first, second = train_then_resume(config, out, more_episodes)
        numbers = logged_episode_numbers(out)
    print(f"first part: {first} episodes; after resume=True: {second} episodes")
    print(f"episodes.csv: {len(numbers)} lines, episodes {numbers[0]}..{numbers[-1]}; "
          f"the resumed part starts at episode {numbers[first]}")


if __name__ == "__main__":
    main()
