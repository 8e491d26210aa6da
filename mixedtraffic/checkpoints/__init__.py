"""Pretrained SafeDQN policies shipped with the package (paper §6, semi-sequential training).

Each folder here is the ``final`` checkpoint of one ``mixedtraffic train`` run: ``model.zip``
(the SB3 model), ``checkpoint.json`` (its card: the full TrainingConfig, library and SB3
versions, observation shape, action count, progress) and ``COMMAND.txt`` (the exact command
that made it and how long it took). ``README.md`` gives the budgets and the test results.

::

    from mixedtraffic import checkpoints

    checkpoints.list_pretrained()  # ['exit-egoistic', 'exit-social', 'merge-egoistic', ...]
    model = checkpoints.pretrained("merge-social")  # a SafeDQN, ready to predict
    config = checkpoints.training_config("merge-social")  # the run's TrainingConfig

Loading checks nothing about the env unless one is given: ``pretrained(name, env)`` raises
:class:`~mixedtraffic.learning.checkpoint_io.IncompatibleCheckpointError` when the env's
observation shape or action count differs from the checkpoint's. Torch is imported only when a
model is loaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import gymnasium as gym

    from mixedtraffic.learning.dqn import SafeDQN
    from mixedtraffic.learning.training_config import TrainingConfig

__all__ = ["FOLDER", "card", "list_pretrained", "pretrained", "pretrained_path", "training_config"]

FOLDER = Path(__file__).parent
"""Where the shipped checkpoints live."""


def list_pretrained() -> list[str]:
    """Names of the shipped checkpoints ("<scenario>-<social|egoistic>"), sorted."""
    return sorted(p.name for p in FOLDER.iterdir() if (p / "model.zip").is_file())


def pretrained_path(name: str) -> Path:
    """The folder of a shipped checkpoint (give it to ``mixedtraffic evaluate``).

    :raises ValueError: if ``name`` is not shipped (the message lists the shipped ones)
    """
    names = list_pretrained()
    if name not in names:
        raise ValueError(f"name={name!r} is not a shipped checkpoint; choose one of {names}")
    return FOLDER / name


def card(name: str) -> dict[str, Any]:
    """The JSON card of a shipped checkpoint (config, versions, shapes, progress)."""
    from mixedtraffic.learning.checkpoint_io import read_card

    return read_card(pretrained_path(name))


def training_config(name: str) -> TrainingConfig:
    """The :class:`~mixedtraffic.learning.training_config.TrainingConfig` the checkpoint was trained
    with; ``training_config(name).env_config()`` is its env config."""
    from mixedtraffic.learning.training_config import TrainingConfig

    return TrainingConfig.from_json(card(name)["config"])


def pretrained(name: str, env: gym.Env[Any, Any] | None = None) -> SafeDQN:
    """Load a shipped checkpoint's SafeDQN for prediction (CPU).

    :param name: one of :func:`list_pretrained`
    :param env: if given, the checkpoint must fit its observation shape and action count
    :raises IncompatibleCheckpointError: if it does not fit ``env``
    """
    from mixedtraffic.learning.checkpoint_io import load_policy

    model, _ = load_policy(pretrained_path(name), env)
    return model
