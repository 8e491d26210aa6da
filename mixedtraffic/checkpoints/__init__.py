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

The φ family (``phi-family/<scenario>-phi<NN>``) holds small policies trained at several SVO
angles with the same command but ``--phi`` (kinematics observation, course budget, the
validation-chosen ``best`` of each run): ``phi_family("merge")`` maps each trained φ [°] to its
folder and ``pretrained_phi("merge", 35)`` loads the one trained nearest to 35° (the panels'
"trained at φ" policy). ``phi-family/README.md`` gives the command and what each one does.

Loading checks nothing about the env unless one is given: ``pretrained(name, env)`` raises
:class:`~mixedtraffic.learning.checkpoint_io.IncompatibleCheckpointError` when the env's
observation shape or action count differs from the checkpoint's. Torch is imported only when a
model is loaded.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import gymnasium as gym

    from mixedtraffic.learning.dqn import SafeDQN
    from mixedtraffic.learning.training_config import TrainingConfig

__all__ = [
    "FOLDER",
    "PHI_FOLDER",
    "card",
    "list_pretrained",
    "nearest_phi",
    "phi_family",
    "pretrained",
    "pretrained_path",
    "pretrained_phi",
    "training_config",
]

FOLDER = Path(__file__).parent
"""Where the shipped checkpoints live."""

PHI_FOLDER = FOLDER / "phi-family"
"""Where the φ family lives: ``<scenario>-phi<degrees>`` folders."""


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


def phi_family(scenario: str) -> dict[float, Path]:
    """The φ family of a scenario: trained SVO angle [°] -> checkpoint folder, by angle.

    :raises ValueError: if no policy of the family was trained in ``scenario``
    """
    family: dict[float, Path] = {}
    for folder in PHI_FOLDER.glob(f"{scenario}-phi*"):
        degrees = folder.name.removeprefix(f"{scenario}-phi")
        if degrees.isdigit() and (folder / "model.zip").is_file():
            family[float(degrees)] = folder
    if not family:
        shipped = sorted({p.name.split("-phi")[0] for p in PHI_FOLDER.glob("*-phi*")})
        raise ValueError(f"scenario={scenario!r} has no φ family; the family covers {shipped}")
    return dict(sorted(family.items()))


def _nearest(family: dict[float, Path], phi_degrees: float) -> float:
    return min(family, key=lambda trained: (abs(trained - phi_degrees), trained))


def nearest_phi(scenario: str, phi_degrees: float) -> float:
    """The trained φ [°] of the family member nearest to ``phi_degrees`` (ties: the smaller)."""
    return _nearest(phi_family(scenario), phi_degrees)


@cache
def _phi_model(folder: Path) -> SafeDQN:
    from mixedtraffic.learning.checkpoint_io import load_policy

    return load_policy(folder)[0]


def pretrained_phi(scenario: str, phi_degrees: float) -> tuple[SafeDQN, float]:
    """Load the family member trained nearest to ``phi_degrees`` (each loaded once).

    :return: the model and the φ [°] it was trained at
    """
    family = phi_family(scenario)
    trained = _nearest(family, phi_degrees)
    return _phi_model(family[trained]), trained
