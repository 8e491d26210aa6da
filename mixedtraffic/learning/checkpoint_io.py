"""Checkpoints of a semi-sequential training run (paper §6): an SB3 zip plus a JSON card.

A checkpoint is a folder::

    model.zip         the SafeDQN (SB3's own format: network, optimiser, counters, ε schedule)
    checkpoint.json   the full run configuration, the library and SB3 versions, the observation
                      shape and action count, and the progress (episodes, steps, learner)
    replay.pkl        the replay buffer (main and rare), to resume training   [optional]
    frozen.pt         the partners' frozen network w⁻, to resume training     [optional]
    random_state.json the random streams to resume on: the env generator's state before the
                      next episode's reset, numpy's and torch's global generators (replay
                      sampling), as plain JSON                                  [optional]

:func:`load_policy` reads a checkpoint for evaluation; :func:`restore_trainer` puts one back
into a :class:`~mixedtraffic.learning.semi_sequential.SemiSequentialTrainer` to resume. Both
refuse, with :class:`IncompatibleCheckpointError`, an env whose observation shape or action
count differs from the checkpoint's, and say which differs.

Security: ``model.zip`` (stable-baselines3's format) and ``replay.pkl`` hold Python pickles, and
unpickling can run code stored in them. :func:`load_policy` (what ``mixedtraffic evaluate``, the
demo, the notebooks and :mod:`mixedtraffic.checkpoints` use) unpickles nothing unless told
``allow_pickle=True``: it reads the JSON card and the network's weights only. Resuming a run
(:func:`restore_trainer`, ``mixedtraffic train --resume``) loads the whole model and the replay
buffer, which are pickles: resume only your own runs, or checkpoints from a source you trust.
"""

from __future__ import annotations

import io
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch as th

from mixedtraffic._version import __version__
from mixedtraffic.learning.dqn import SafeDQN
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.views.learner import LearnerView

if TYPE_CHECKING:
    from mixedtraffic.learning.semi_sequential import SemiSequentialTrainer

__all__ = [
    "CARD",
    "IncompatibleCheckpointError",
    "check_compatible",
    "load_policy",
    "read_card",
    "recover_checkpoint",
    "restore_trainer",
    "save_checkpoint",
]

CARD, MODEL, REPLAY, FROZEN = "checkpoint.json", "model.zip", "replay.pkl", "frozen.pt"
RANDOM = "random_state.json"


class IncompatibleCheckpointError(ValueError):
    """The checkpoint was trained for another observation shape or action count."""


RUN_POLICIES = ("best", "final")
"""What a run folder given as a checkpoint stands for: its policy chosen on validation
(``best/``), or without one its final policy."""


def _folder(path: str | os.PathLike[str]) -> Path:
    """The checkpoint folder ``path`` names: itself, the folder of a ``model.zip``, or for a run
    folder its ``best/`` (else ``final/``) checkpoint."""
    path = Path(path)
    if path.suffix == ".zip":
        path = path.parent
    if not (path / MODEL).is_file():
        for name in RUN_POLICIES:
            if (path / name / MODEL).is_file():
                return path / name
        raise FileNotFoundError(
            f"checkpoint={str(path)!r} has no {MODEL}; give a checkpoint folder "
            f"(or a run folder holding {' or '.join(f'{n}/' for n in RUN_POLICIES)})"
        )
    return path


def read_card(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The JSON card of a checkpoint folder (or of the folder of a ``model.zip``)."""
    card_path = _folder(path) / CARD
    if not card_path.is_file():
        raise FileNotFoundError(f"checkpoint {str(card_path.parent)!r} has no {CARD}")
    try:
        card = json.loads(card_path.read_text())
    except (ValueError, UnicodeDecodeError) as error:
        raise ValueError(f"{str(card_path)!r} is not a readable checkpoint card: {error}") from None
    missing = [
        key
        for key in ("config", "observation_shape", "action_count")
        if not isinstance(card, dict) or key not in card
    ]
    if missing:
        raise ValueError(f"{str(card_path)!r} is not a checkpoint card: it lacks {missing}")
    result: dict[str, Any] = card
    return result


def check_compatible(
    card: dict[str, Any],
    observation_space: gym.Space[Any],
    action_space: gym.Space[Any],
    source: str,
) -> None:
    """Raise :class:`IncompatibleCheckpointError` naming what differs from the checkpoint."""
    problems = []
    saved_shape = tuple(card["observation_shape"])
    shape = tuple(observation_space.shape or ())
    if saved_shape != shape:
        observation = card.get("config", {}).get("observation", "?")
        problems.append(
            f"observation shape: checkpoint {saved_shape} (observation {observation!r}), env "
            f"{shape}"
        )
    saved_actions = int(card["action_count"])
    actions = int(getattr(action_space, "n", -1))
    if saved_actions != actions:
        problems.append(f"action count: checkpoint {saved_actions}, env {actions}")
    if problems:
        raise IncompatibleCheckpointError(
            f"checkpoint {source!r} does not fit this env configuration: " + "; ".join(problems)
        )


def save_checkpoint(
    folder: str | os.PathLike[str],
    trainer: SemiSequentialTrainer,
    config: dict[str, Any],
    *,
    resumable: bool = True,
) -> Path:
    """Write a checkpoint of ``trainer`` to ``folder`` (replaced atomically).

    :param folder: target folder
    :param trainer: the running trainer
    :param config: the full run configuration (JSON-serialisable)
    :param resumable: also write the replay buffer and the frozen network
    """
    folder = Path(folder)
    staging = folder.with_name(folder.name + ".partial")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    model = trainer.model
    model.save(staging / MODEL)
    if resumable:
        model.save_replay_buffer(staging / REPLAY)
        th.save(trainer.frozen_network.state_dict(), staging / FROZEN)
        (staging / RANDOM).write_text(json.dumps(_random_state(trainer)))
    card = {
        "library_version": __version__,
        "stable_baselines3_version": stable_baselines3.__version__,
        "config": config,
        "observation_shape": list(model.observation_space.shape or ()),
        "action_count": int(model.action_space.n),  # type: ignore[attr-defined]
        "progress": {
            "episodes": model.completed_episodes,
            "timesteps": model.num_timesteps,
            "episode_budget": model.episode_budget,
            "learner": trainer.view.learner,
            "next_learner": trainer.view.next_learner,
            "syncs": trainer.syncs,
            "interventions": model.interventions_count,
        },
    }
    (staging / CARD).write_text(json.dumps(card, indent=2, default=str))
    recover_checkpoint(folder)  # a save killed between its two renames left the last one as .old
    old = folder.with_name(folder.name + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if folder.exists():
        folder.rename(old)
    staging.rename(folder)
    shutil.rmtree(old, ignore_errors=True)
    return folder


def _random_state(trainer: SemiSequentialTrainer) -> dict[str, Any]:
    """The random streams a resumed run needs to go on as the uninterrupted one, as JSON."""
    name, keys, position, has_gauss, cached = np.random.get_state(legacy=True)  # noqa: NPY002  (SB3 samples with it)
    return {
        "env_before_next_reset": trainer.view.random_state_at_reset,
        "numpy": [name, [int(k) for k in keys], int(position), int(has_gauss), float(cached)],
        "torch": [int(b) for b in th.get_rng_state().tolist()],
    }


def _restore_random_state(trainer: SemiSequentialTrainer, state: dict[str, Any]) -> None:
    if state.get("env_before_next_reset") is not None:
        trainer.view.resume_random_state(state["env_before_next_reset"])
    name, keys, position, has_gauss, cached = state["numpy"]
    np.random.set_state((name, np.asarray(keys, dtype=np.uint32), position, has_gauss, cached))  # noqa: NPY002
    th.set_rng_state(th.tensor(state["torch"], dtype=th.uint8))


def recover_checkpoint(folder: str | os.PathLike[str]) -> bool:
    """Put back the previous checkpoint if a save was killed between its two renames.

    :func:`save_checkpoint` moves the current checkpoint to ``<folder>.old``, then the complete
    new one (``<folder>.partial``) into place. Killed in between, ``folder`` is missing and
    ``.old`` holds the newest complete checkpoint: it is renamed back.

    :return: whether a checkpoint was recovered
    """
    folder = Path(folder)
    old = folder.with_name(folder.name + ".old")
    complete = (old / MODEL).is_file() and (old / CARD).is_file()
    if folder.exists() or not complete:
        return False
    old.rename(folder)
    return True


def load_policy(
    path: str | os.PathLike[str],
    env: gym.Env[Any, Any] | None = None,
    *,
    allow_pickle: bool = False,
) -> tuple[SafeDQN, dict[str, Any]]:
    """Load a checkpoint's SafeDQN (for prediction), checking it fits ``env`` if given.

    By default nothing in the checkpoint is unpickled: the network is rebuilt from the JSON
    card's run configuration and only its weights are read (``torch.load(weights_only=True)``
    of ``policy.pth``; ``data`` is read as plain JSON and its pickled fields are ignored). Such a
    model predicts exactly as the full one; it has no optimiser state, replay buffer or
    schedule to train on (resuming a run, :func:`restore_trainer`, loads the whole model).

    :param path: a checkpoint folder or its ``model.zip``
    :param env: a single-agent env (e.g. a LearnerView) or a multi-agent one (agent 0's spaces)
    :param allow_pickle: load with ``SafeDQN.load`` instead, which unpickles the zip's
        serialized fields: only for a checkpoint from a source you trust
    :return: the model and the checkpoint's card
    """
    folder = _folder(path)
    card = read_card(folder)
    if env is not None:
        observation_space, action_space = env.observation_space, env.action_space
        if isinstance(observation_space, gym.spaces.Tuple):
            observation_space = observation_space[0]
            action_space = action_space[0]  # type: ignore[index]
        check_compatible(card, observation_space, action_space, str(folder))
    model = _load_model(folder / MODEL) if allow_pickle else _load_weights(folder, card)
    if model.observation_config is None:  # saved before models kept it: the card's config says
        model.observation_config = TrainingConfig.from_json(card["config"]).env_config()[
            "observation"
        ]
    return model, card


_PLAIN_FIELDS = ("num_timesteps", "completed_episodes", "exploration_rate", "interventions_count")


def _load_weights(folder: Path, card: dict[str, Any]) -> SafeDQN:
    """A SafeDQN rebuilt from the card, with the weights of ``model.zip``; nothing is unpickled."""
    path = folder / MODEL
    try:
        config = TrainingConfig.from_json(card["config"])
        env = gym.make(config.env_id, config=config.env_config())
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"{str(folder / CARD)!r} has a config this library cannot build: {error}"
        ) from None
    try:
        view = LearnerView(env.unwrapped)
        check_compatible(card, view.observation_space, view.action_space, str(folder))
        inference_only = {
            "buffer_size": 1,
            "rare_buffer_size": 1,
            "unsafe_buffer_size": 0,
            "prefill_episodes": 0,
        }
        model = SafeDQN(env=view, seed=config.seed, **{**config.agent_kwargs(), **inference_only})
    finally:
        env.close()
    model.env = None  # predicts only; the env it was built on is closed
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
            state = th.load(
                io.BytesIO(archive.read("policy.pth")), map_location="cpu", weights_only=True
            )
        model.policy.load_state_dict(state)
    except _UNREADABLE as error:
        raise _unreadable(path, error) from None
    for name in _PLAIN_FIELDS:  # counters stored as plain JSON numbers
        if isinstance(data.get(name), int | float) and not isinstance(data.get(name), bool):
            setattr(model, name, data[name])
    if (
        isinstance(data.get("observation_config"), dict)
        and ":serialized:" not in data["observation_config"]
    ):
        model.observation_config = data["observation_config"]
    model.policy.set_training_mode(False)
    return model


def _load_model(path: Path, **kwargs: Any) -> SafeDQN:
    """``SafeDQN.load`` (unpickles the zip's serialized fields), with a damaged file named in the
    error."""
    try:
        return SafeDQN.load(path, device="cpu", **kwargs)
    except _UNREADABLE as error:
        raise _unreadable(path, error) from None


_UNREADABLE = (
    ValueError,
    KeyError,
    EOFError,
    UnicodeDecodeError,
    RuntimeError,
    zipfile.BadZipFile,
    pickle.UnpicklingError,
)


def _unreadable(path: Path, error: BaseException) -> ValueError:
    """The one-line error for a damaged or refused model file (torch's refusals run over many
    lines)."""
    first_line = (str(error).strip().splitlines() or [""])[0]
    return ValueError(
        f"{str(path)!r} is not a readable SB3 model: {type(error).__name__}: {first_line}"
    )


def restore_trainer(trainer: SemiSequentialTrainer, path: str | os.PathLike[str]) -> dict[str, Any]:
    """Put a resumable checkpoint back into ``trainer`` (model, buffer, w⁻, learner role)."""
    folder = _folder(path)
    card = read_card(folder)
    check_compatible(card, trainer.view.observation_space, trainer.view.action_space, str(folder))
    model = _load_model(folder / MODEL, env=trainer.view)
    if (folder / REPLAY).is_file():
        model.load_replay_buffer(folder / REPLAY)
    trainer.model = model
    if (folder / FROZEN).is_file():
        trainer.frozen_network.load_state_dict(th.load(folder / FROZEN))
    if (folder / RANDOM).is_file():  # after the load, which reseeds the global generators
        try:
            _restore_random_state(trainer, json.loads((folder / RANDOM).read_text()))
        except (ValueError, KeyError, TypeError) as error:
            raise ValueError(
                f"{str(folder / RANDOM)!r} is not a readable random state: {error}"
            ) from None
    progress = card["progress"]
    trainer.view.learner = int(progress["learner"])
    if progress.get("next_learner") is not None:
        trainer.view.rotate_to(int(progress["next_learner"]))
    trainer.syncs = int(progress.get("syncs", 0))
    return card
