"""A training run behind ``mixedtraffic train`` (paper §6): progress bar, checkpoints, resume.

:func:`run_training` trains, for a :class:`~mixedtraffic.learning.training_config.TrainingConfig`, a
:class:`~mixedtraffic.learning.semi_sequential.SemiSequentialTrainer` with:

- a tqdm bar showing episodes, ε, the mean return of the last 20 episodes, the crash % of the
  last 100 episodes and env steps/s;
- ``episodes.csv``: one line per training episode (learner, return, length, crash, mission, ε);
- a resumable checkpoint in ``<out>/checkpoint`` every ``checkpoint_every`` episodes, and the
  final one in ``<out>/final``. With ``resume=True`` a run restarts from ``<out>/checkpoint``
  and continues to its budget. With ``keep_snapshots`` each periodic checkpoint's policy also
  stays in ``<out>/snapshots/episode-NNNNN`` (network and card, a few MB), for choosing a
  checkpoint on validation episodes afterwards.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import socket
import sys
import time
import warnings
from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from mixedtraffic.env.core import av_crashed
from mixedtraffic.evaluation.metrics import evaluate
from mixedtraffic.learning.checkpoint_io import recover_checkpoint, restore_trainer, save_checkpoint
from mixedtraffic.learning.dqn import SafeDQN
from mixedtraffic.learning.replay import BalancedReplayBuffer
from mixedtraffic.learning.semi_sequential import SemiSequentialTrainer
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.traffic.behaviours import BEHAVIOUR_NAMES

__all__ = ["TrainingMonitor", "run_training", "snapshot_folder"]


def snapshot_folder(out: str | Path, episodes: int) -> Path:
    """Where a run keeps the snapshot of its policy after ``episodes`` training episodes."""
    return Path(out) / "snapshots" / f"episode-{episodes:05d}"


class TrainingMonitor(BaseCallback):
    """Progress bar, per-episode CSV log and periodic checkpoints.

    :param trainer: the trainer (for checkpoints)
    :param config: the run configuration
    :param out: the run folder
    :param progress: show the tqdm bar
    """

    def __init__(
        self, trainer: SemiSequentialTrainer, config: TrainingConfig, out: Path, progress: bool
    ) -> None:
        super().__init__()
        self.trainer, self.config, self.out = trainer, config, out
        self.returns: deque[float] = deque(maxlen=20)
        self.crashes: deque[bool] = deque(maxlen=100)
        self.episode_return = 0.0
        self.episode_length = 0
        self.last_saved = trainer.model.completed_episodes
        self.started = time.perf_counter()
        self.steps_at_start = trainer.model.num_timesteps
        self.bar: Any = None
        self.progress = progress
        self.log_path = out / "episodes.csv"
        self.learning_path = out / LEARNING_LOG

    def _on_training_start(self) -> None:
        self.trainer.model.episode_end_hook = self._checkpoint_if_due
        self.trainer.model.episode_counted_hook = self._snapshot_if_due
        new_file = not self.log_path.exists() or self.log_path.stat().st_size == 0
        self.log_file = self.log_path.open("a", newline="")
        self.log = csv.writer(self.log_file)
        if new_file:
            self.log.writerow(
                [
                    "episode",
                    "timesteps",
                    "learner",
                    "return",
                    "length",
                    "crashed",
                    "av_crashed",
                    "mission",
                    "epsilon",
                ]
            )
        new_learning = not self.learning_path.exists() or self.learning_path.stat().st_size == 0
        self.learning_file = self.learning_path.open("a", newline="")
        self.learning = csv.writer(self.learning_file)
        if new_learning:
            self.learning.writerow(LEARNING_COLUMNS)
        if self.progress:
            from tqdm.auto import tqdm

            budget = self.config.episodes or self.config.steps
            unit = "episode" if self.config.episodes else "step"
            model: Any = self.model  # a SafeDQN: it counts its completed episodes
            done = model.completed_episodes if self.config.episodes else model.num_timesteps
            self.bar = tqdm(total=budget, initial=done, unit=unit, desc="train")

    def _on_step(self) -> bool:
        model: SafeDQN = self.model  # type: ignore[assignment]
        reward, done, info = (
            self.locals["rewards"][0],
            self.locals["dones"][0],
            self.locals["infos"][0],
        )
        self.episode_return += float(reward)
        self.episode_length += 1
        if self.bar is not None and not self.config.episodes:
            self.bar.update(1)
        if done:
            self._end_episode(model, info)
        return True

    def _checkpoint_if_due(self) -> None:
        """Called by SafeDQN at a clean episode boundary (:meth:`SafeDQN.collect_rollouts`: an
        episode ended on the last step of a collection, and its gradient steps are done): the
        first such boundary at least ``checkpoint_every`` episodes after the last checkpoint. The
        card's timesteps are the last episode's end, and a resumed run goes on exactly as the
        uninterrupted one."""
        model = self.trainer.model
        if model.completed_episodes - self.last_saved >= self.config.checkpoint_every:
            self.last_saved = model.completed_episodes
            save_checkpoint(self.out / "checkpoint", self.trainer, self.config.to_json())

    def _snapshot_if_due(self) -> None:
        """Called by SafeDQN as soon as an episode is counted: at every multiple of
        ``checkpoint_every`` episodes, the snapshot of the policy (``keep_snapshots``) and the
        validation. They need no clean boundary (nothing of them is resumed from), so they fall
        on the exact episode counts, wherever the episode ended within a collection."""
        model = self.trainer.model
        if model.completed_episodes % self.config.checkpoint_every == 0:
            if self.config.keep_snapshots:
                snapshot = snapshot_folder(self.out, model.completed_episodes)
                save_checkpoint(snapshot, self.trainer, self.config.to_json(), resumable=False)
            validate(self.trainer, self.config, self.out)

    def _end_episode(self, model: SafeDQN, info: dict[str, Any]) -> None:
        crashed = bool(info["crashed"])
        self.returns.append(self.episode_return)
        self.crashes.append(crashed)
        self.log.writerow(
            [
                model.completed_episodes + 1,
                model.num_timesteps,
                info.get("learner", ""),
                f"{self.episode_return:.4f}",
                self.episode_length,
                int(crashed),
                int(av_crashed(info)),
                info["mission"]["status"],
                f"{model.exploration_rate:.4f}",
            ]
        )
        self.log_file.flush()  # a killed run keeps every finished episode
        stats = model.take_train_stats()
        buffer = model.replay_buffer
        kept = getattr(buffer, "kept", None)
        self.learning.writerow(
            [
                model.completed_episodes + 1,
                int(stats["updates"]),
                *(f"{stats[key]:.5g}" for key in ("loss", "q_mean", "grad_norm")),
                model.interventions_count,
                model.unsafe_stored_count,
                buffer.size() if buffer is not None else 0,
                buffer.rare.size() if isinstance(buffer, BalancedReplayBuffer) else 0,
                kept.size() if kept is not None else 0,
            ]
        )
        self.learning_file.flush()
        self.episode_return, self.episode_length = 0.0, 0
        if self.bar is not None:
            elapsed = max(time.perf_counter() - self.started, 1e-9)
            self.bar.set_postfix(
                eps=f"{model.exploration_rate:.2f}",
                ret=f"{np.mean(self.returns):.2f}",
                crash=f"{100 * np.mean(self.crashes):.0f}%",
                sps=f"{(model.num_timesteps - self.steps_at_start) / elapsed:.1f}",
                refresh=False,
            )
            if self.config.episodes:
                self.bar.update(1)

    def _on_training_end(self) -> None:
        self.trainer.model.episode_end_hook = None
        self.trainer.model.episode_counted_hook = None
        self.log_file.close()
        self.learning_file.close()
        if self.bar is not None:
            self.bar.close()


VALIDATION_LOG = "validation.csv"
"""The validation curve: one row per validation and behaviour (see :func:`validate`)."""

VALIDATION_COLUMNS = (
    "episode",
    "behaviour",
    "episodes",
    "seed",
    "MF",
    "C",
    "C_av",
    "DT",
    "score",
    "best",
)


def validation_rows(out: str | Path) -> list[dict[str, str]]:
    """The rows of a run's ``validation.csv`` (none if it has none)."""
    path = Path(out) / VALIDATION_LOG
    if not path.exists() or path.stat().st_size == 0:
        return []
    with path.open(newline="") as file:
        return list(csv.DictReader(file))


def validate(trainer: SemiSequentialTrainer, config: TrainingConfig, out: Path) -> float | None:
    """Validate the current policy and keep it in ``<out>/best`` if it scores best so far.

    Every AV drives the current network, with the run's mask, on ``config.validation_episodes``
    seeded episodes (from ``config.validation_seed``) of each of ``config.validation_behaviours``.
    The score is the mean over the behaviours of MF + C [%] (lower is better); a policy that
    ties the best keeps the earlier one. The rows go to ``validation.csv``. The random state of
    the run (numpy's and torch's global generators, the learner's own) is restored afterwards,
    so a run with validation learns exactly what it learns without it.

    :return: the score, or None when validation is off or this episode count was validated
    """
    model = trainer.model
    episodes = model.completed_episodes
    rows = validation_rows(out)
    if config.validation_episodes == 0 or any(int(row["episode"]) == episodes for row in rows):
        return None
    best = min((float(row["score"]) for row in rows), default=math.inf)
    state = (np.random.get_state(), th.get_rng_state(), model._rng.bit_generator.state)  # noqa: NPY002  (SB3 samples with it)
    try:
        results = {}
        for behaviour in config.validation_behaviours:
            situation = TrainingConfig.from_json({**config.to_json(), "behaviour": behaviour})
            results[behaviour] = evaluate(
                model,
                situation.env_id,
                situation.env_config(),
                config.validation_episodes,
                config.validation_seed,
            ).summary()
    finally:
        np.random.set_state(state[0])  # noqa: NPY002
        th.set_rng_state(state[1])
        model._rng.bit_generator.state = state[2]
    score = float(np.mean([r["MF"] + r["C"] for r in results.values()]))
    improved = score < best
    if improved:
        best_folder = save_checkpoint(out / "best", trainer, config.to_json(), resumable=False)
        (best_folder / "validation.json").write_text(
            _json({"episode": episodes, "score": score, "results": results})
        )
    path = out / VALIDATION_LOG
    new_file = not path.exists() or path.stat().st_size == 0
    with path.open("a", newline="") as file:
        writer = csv.writer(file)
        if new_file:
            writer.writerow(VALIDATION_COLUMNS)
        for behaviour, r in results.items():
            writer.writerow(
                [
                    episodes,
                    behaviour,
                    config.validation_episodes,
                    config.validation_seed,
                    f"{r['MF']:.2f}",
                    f"{r['C']:.2f}",
                    f"{r['C_av']:.2f}",
                    f"{r['DT']:.2f}",
                    f"{score:.2f}",
                    int(improved),
                ]
            )
    return score


LEARNING_LOG = "learning.csv"
"""The per-episode log of what learning does (one row per training episode)."""

LEARNING_COLUMNS = (
    "episode",  # as in episodes.csv
    "updates",  # gradient steps during the episode
    "loss",  # mean TD loss of those steps
    "q_mean",  # mean Q(s, a; w) of the sampled pairs
    "grad_norm",  # mean gradient norm before clipping
    "interventions",  # mask interventions on the learner so far
    "unsafe_stored",  # unsafe pairs stored so far
    "buffer_rows",  # rows in the main replay buffer
    "rare_rows",  # rows in the rare buffer
    "kept_rows",  # unsafe pairs in the never-overwritten partition
)

RUN_FILES = (
    "config.json",
    "episodes.csv",
    LEARNING_LOG,
    VALIDATION_LOG,
    "best",
    "checkpoint",
    "checkpoint.old",
    "checkpoint.partial",
    "final",
    "snapshots",
)
"""What a run folder holds (``run_training`` refuses to train over them unless told)."""


def _holds(path: Path) -> bool:
    """Whether ``path`` is part of a run: a folder, or a file with something in it."""
    return path.is_dir() or (path.is_file() and path.stat().st_size > 0)


def run_training(
    config: TrainingConfig,
    out: str | Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    torch_threads: int | None = 1,
) -> SemiSequentialTrainer:
    """Train (or resume) a run and write ``<out>/final``; returns the trainer.

    :param config: the run configuration
    :param out: the run folder (created)
    :param resume: continue from ``<out>/checkpoint`` if it exists
    :param overwrite: replace the run ``out`` holds (its log, card, checkpoints and snapshots);
        without it or ``resume``, a folder that holds a run is refused
    :param progress: show the progress bar
    :param torch_threads: torch CPU threads (1: the small networks gain nothing from more, and
        the simulator needs the cores); None leaves torch's default
    :raises FileExistsError: ``out`` holds a run and neither ``resume`` nor ``overwrite`` is set
    :raises RuntimeError: another training run holds ``out`` (:func:`run_lock`)
    """
    unknown = [b for b in config.validation_behaviours if b not in BEHAVIOUR_NAMES]
    if unknown:  # before hours of training, not at the first validation
        raise ValueError(
            f"validation_behaviours has unknown behaviours {unknown}; choose among "
            f"{list(BEHAVIOUR_NAMES)}"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with run_lock(out):
        held = [name for name in RUN_FILES if _holds(out / name)]
        if held and not resume:
            if not overwrite:
                raise FileExistsError(
                    f"out={str(out)!r} already holds a run ({', '.join(held)}); pass resume=True "
                    "(--resume) to continue it or overwrite=True (--overwrite) to replace it"
                )
            for name in held:
                path = out / name
                shutil.rmtree(path) if path.is_dir() else path.unlink()
        return _train(config, out, resume, progress, torch_threads)


LOCK = ".lock"
"""The file a training run holds in its folder while it trains (its pid and host)."""


@contextmanager
def run_lock(out: Path) -> Iterator[None]:
    """Hold ``out/.lock`` while the block runs; a second run on ``out`` gets a named error.

    ``train``, ``evaluate --out`` and ``sweep`` hold it on their folders.

    A lock whose process is gone (a killed run, same host) is taken over; one held by a live
    process, or by another host, raises.

    :raises RuntimeError: another run trains into ``out``
    """
    path = out / LOCK
    mine = f"{os.getpid()} {socket.gethostname()}"
    for _ in range(2):
        try:
            with open(path, "x") as handle:  # atomic: exactly one process creates it
                handle.write(mine)
            break
        except FileExistsError:
            owner = path.read_text().split() if path.exists() else []
            pid = int(owner[0]) if owner and owner[0].isdigit() else -1
            host = owner[1] if len(owner) > 1 else ""
            if host == socket.gethostname() and not _alive(pid):
                path.unlink(missing_ok=True)  # left by a killed run: take it over
                continue
            raise RuntimeError(
                f"out={str(out)!r} is in use by another run (train, evaluate --out or sweep; "
                f"process {pid} on {host or '?'}; "
                f"lock file {str(path)!r}); wait for it, or delete the lock if that run is gone"
            ) from None
    else:  # pragma: no cover  (another process took the lock over between our two tries)
        raise RuntimeError(f"out={str(out)!r}: could not take the lock {str(path)!r}")
    try:
        yield
    finally:
        if path.exists() and path.read_text() == mine:
            path.unlink()


def _alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this host."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, under another user
        return True
    return True


def _train(
    config: TrainingConfig, out: Path, resume: bool, progress: bool, torch_threads: int | None
) -> SemiSequentialTrainer:
    """:func:`run_training`'s work, its folder checked and locked."""
    if torch_threads is not None:
        th.set_num_threads(torch_threads)
    trainer = SemiSequentialTrainer(
        config.env_id,
        config.env_config(),
        config.agent_kwargs(),
        rotation_steps=config.rotation_steps,
        share_experience=config.share_experience,
        seed=config.seed,
    )
    checkpoint = out / "checkpoint"
    if resume and recover_checkpoint(checkpoint):
        warnings.warn(
            f"{str(checkpoint)!r} was missing after an interrupted save; resuming from the "
            "previous one",
            stacklevel=2,
        )
    if resume and not (checkpoint / "model.zip").is_file():
        warnings.warn(
            f"resume: no checkpoint in {str(checkpoint)!r}; training starts from episode 0",
            stacklevel=2,
        )
    if resume and (checkpoint / "model.zip").is_file():
        card = restore_trainer(trainer, checkpoint)
        saved = TrainingConfig.from_json(card["config"]).to_json()
        budget = {"episodes", "steps", "checkpoint_every", "keep_snapshots"}
        changed = sorted(
            k for k, v in config.to_json().items() if saved.get(k) != v and k not in budget
        )
        if changed:
            warnings.warn(
                f"resuming {str(checkpoint)!r} with changed settings {changed}", stacklevel=2
            )
    (out / "config.json").write_text(_json(config.to_json()))
    model = trainer.model
    _truncate_log(out / "episodes.csv", model.completed_episodes)
    _truncate_log(out / LEARNING_LOG, model.completed_episodes)
    _truncate_log(out / VALIDATION_LOG, model.completed_episodes)
    monitor = TrainingMonitor(trainer, config, out, progress)
    try:
        if config.episodes is not None:
            remaining = config.episodes - model.completed_episodes
            model.episode_budget = config.episodes
            if remaining > 0:
                trainer.train(episodes=remaining, callbacks=[monitor])
        else:
            assert config.steps is not None
            remaining = config.steps - model.num_timesteps
            if remaining > 0:
                trainer.train(steps=remaining, callbacks=[monitor])
    except KeyboardInterrupt:  # Ctrl-C: keep what was learned; --resume goes on from here
        save_checkpoint(checkpoint, trainer, config.to_json())
        print(
            f"interrupted: checkpoint of {trainer.model.completed_episodes} episodes saved in "
            f"{checkpoint}; "
            "run the same command with --resume to go on",
            file=sys.stderr,
        )
        raise
    save_checkpoint(out / "final", trainer, config.to_json(), resumable=False)
    save_checkpoint(checkpoint, trainer, config.to_json())
    validate(trainer, config, out)
    return trainer


def _truncate_log(path: Path, episodes: int) -> None:
    """Keep the header and the first ``episodes`` episode rows of a training log.

    A run resumed from a checkpoint (or restarted without one) goes on from the model's
    episode count, so rows logged after that checkpoint would otherwise appear twice.
    """
    if not path.exists() or path.stat().st_size == 0:
        return
    with path.open(newline="") as file:
        rows = list(csv.reader(file))
    header, body = rows[0], [row for row in rows[1:] if row and int(row[0]) <= episodes]
    if len(body) == len(rows) - 1:
        return
    staging = path.with_name(path.name + ".partial")
    with staging.open("w", newline="") as file:
        csv.writer(file).writerows([header, *body])
    staging.replace(path)


def _json(data: dict[str, Any]) -> str:
    import json

    return json.dumps(
        data, indent=2, default=lambda v: None if isinstance(v, float) and math.isnan(v) else str(v)
    )
