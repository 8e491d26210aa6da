"""Notebook 05's training run at its default parameters, shared by the notebook-05 solutions."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from mixedtraffic.learning.training_config import TrainingConfig


def notebook_config(**changes: Any) -> TrainingConfig:
    """Notebook 05's run at its default parameters, with ``changes``."""
    base = TrainingConfig(
        scenario="merge", behaviour="mixed", phi_degrees=45, humans=18, duration=20.0,
        episodes=120, rotation_steps=300, checkpoint_every=60, seed=0, dqn={"prefill_episodes": 10},
    )  # fmt: skip
    return replace(base, **changes)
