"""Notebook 05, exercise 3: continue a training run where it stopped.

``run_training(config, out, resume=True)`` restores ``<out>/checkpoint`` (network, replay buffer,
frozen copy w⁻, learner role) and trains on to the new budget; ``episodes.csv`` keeps growing.
The checkpoint holds the last multiple of ``checkpoint_every`` episodes and the end of the run.
"""

from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

from mixedtraffic.learning.config import TrainingConfig
from mixedtraffic.learning.training import run_training


def train_then_resume(config: TrainingConfig, out: str | Path, more_episodes: int) -> tuple[int, int]:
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
