"""A training run behind ``mixedtraffic train``: configuration, progress bar, checkpoints, resume.

:class:`TrainingConfig` holds everything a run depends on (scenario, HV behaviour, SVO angle φ,
safety threshold, observation, extractor, budget, seed, SafeDQN hyper-parameters) and is written
to every checkpoint's JSON card. :func:`run_training` trains a
:class:`~mixedtraffic.learning.semi_sequential.SemiSequentialTrainer` with:

- a tqdm bar showing episodes, ε, the mean return of the last 20 episodes, the crash % of the
  last 100 episodes and env steps/s;
- ``episodes.csv``: one line per training episode (learner, return, length, crash, mission, ε);
- a resumable checkpoint in ``<out>/checkpoint`` every ``checkpoint_every`` episodes, and the
  final one in ``<out>/final``. With ``resume=True`` a run restarts from ``<out>/checkpoint``
  and continues to its budget.
"""

from __future__ import annotations

import csv
import math
import time
import warnings
from collections import deque
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from mixedtraffic import SCENARIO_IDS
from mixedtraffic.learning.checkpoints import restore_trainer, save_checkpoint
from mixedtraffic.learning.dqn import SafeDQN
from mixedtraffic.learning.semi_sequential import SemiSequentialTrainer
from mixedtraffic.rewards import SVOReward

__all__ = ["SMOKE", "TrainingConfig", "run_training"]

SMOKE: dict[str, Any] = {  # the --smoke budget: seconds, for tests
    "episodes": 4,
    "steps": None,
    "duration": 4.0,
    "humans": 6,
    "checkpoint_every": 2,
    "dqn": {"prefill_episodes": 1, "buffer_size": 200, "batch_size": 8},
}


@dataclass
class TrainingConfig:
    """Everything a training run depends on (stored in each checkpoint's card).

    :param scenario: "merge" or "exit"
    :param behaviour: HV behaviour ("aggressive", "moderate", "conservative", "mixed")
    :param phi_degrees: SVO angle φ [°] in [0, 90]; 0 is egoistic
    :param safety_threshold: TTC threshold safe_th [s]; 0 turns the mask off
    :param observation: "kinematics" or "velocity_map"
    :param observation_params: parameters of the observation model
    :param extractor: "auto", "mlp", "conv3d" or "conv2d"
    :param agents: number of AVs N
    :param humans: number of HVs M (the mission HV included)
    :param duration: episode length [s]
    :param episodes: budget in episodes (or None with ``steps``)
    :param steps: budget in env steps (or None with ``episodes``)
    :param seed: seed of the learner and the env
    :param rotation_steps: env steps between syncs w⁻ ← w⁺ and learner rotations
    :param share_experience: store the partners' transitions too
    :param checkpoint_every: episodes between checkpoints
    :param dqn: SafeDQN keyword overrides (e.g. ``prefill_episodes``, ``unsafe_reward``)
    """

    scenario: str = "merge"
    behaviour: str = "mixed"
    phi_degrees: float = 45.0  # [°]
    safety_threshold: float = 1.5  # [s]
    observation: str = "kinematics"
    observation_params: dict[str, Any] = field(default_factory=dict)
    extractor: str = "auto"
    agents: int = 4
    humans: int = 18
    duration: float = 20.0  # [s]
    episodes: int | None = 10_000
    steps: int | None = None
    seed: int = 0
    rotation_steps: int = 1_000  # [env steps]
    share_experience: bool = False
    checkpoint_every: int = 500  # [episodes]
    dqn: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIO_IDS:
            raise ValueError(f"scenario={self.scenario!r} is unknown; choose one of {sorted(SCENARIO_IDS)}")
        if (self.episodes is None) == (self.steps is None):
            raise ValueError(
                f"give exactly one budget: episodes={self.episodes!r}, steps={self.steps!r}"
            )
        if not 0 <= self.phi_degrees <= 90:
            raise ValueError(f"phi_degrees={self.phi_degrees!r} must lie in [0, 90] [°]")
        if not self.safety_threshold >= 0:
            raise ValueError(f"safety_threshold={self.safety_threshold!r} must be >= 0 [s]")
        if self.observation not in ("kinematics", "velocity_map"):
            raise ValueError(
                f"observation={self.observation!r} is unknown; choose 'kinematics' or 'velocity_map'"
            )

    @property
    def env_id(self) -> str:
        return SCENARIO_IDS[self.scenario]

    def env_config(self) -> dict[str, Any]:
        """The env config overrides of this run."""
        return {
            "controlled_vehicles": self.agents,
            "humans_count": self.humans,
            "behaviour": self.behaviour,
            "duration": self.duration,
            "observation": {"type": self.observation, **self.observation_params},
            "reward": SVOReward.from_degrees(self.phi_degrees),
            "safety": {"threshold": self.safety_threshold} if self.safety_threshold > 0 else None,
        }

    def agent_kwargs(self) -> dict[str, Any]:
        """SafeDQN arguments of this run."""
        return {"extractor": self.extractor, "safety": self.safety_threshold > 0, **self.dqn}

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrainingConfig:
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})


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

    def _on_training_start(self) -> None:
        new_file = not self.log_path.exists()
        self.log_file = self.log_path.open("a", newline="")
        self.log = csv.writer(self.log_file)
        if new_file:
            self.log.writerow(
                ["episode", "timesteps", "learner", "return", "length", "crashed", "av_crashed", "mission", "epsilon"]
            )
        if self.progress:
            from tqdm.auto import tqdm

            budget = self.config.episodes or self.config.steps
            unit = "episode" if self.config.episodes else "step"
            done = self.model.completed_episodes if self.config.episodes else self.model.num_timesteps  # type: ignore[attr-defined]
            self.bar = tqdm(total=budget, initial=done, unit=unit, desc="train")

    def _on_step(self) -> bool:
        model: SafeDQN = self.model  # type: ignore[assignment]
        reward, done, info = self.locals["rewards"][0], self.locals["dones"][0], self.locals["infos"][0]
        self.episode_return += float(reward)
        self.episode_length += 1
        if self.bar is not None and not self.config.episodes:
            self.bar.update(1)
        if done:
            self._end_episode(model, info)
        if model.completed_episodes - self.last_saved >= self.config.checkpoint_every:
            self.last_saved = model.completed_episodes
            save_checkpoint(self.out / "checkpoint", self.trainer, self.config.to_json())
        return True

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
                int(any(str(v).startswith("av_") for v in info["crashed"])),
                info["mission"]["status"],
                f"{model.exploration_rate:.4f}",
            ]
        )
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
        self.log_file.close()
        if self.bar is not None:
            self.bar.close()


def run_training(
    config: TrainingConfig,
    out: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    torch_threads: int | None = 1,
) -> SemiSequentialTrainer:
    """Train (or resume) a run and write ``<out>/final``; returns the trainer.

    :param config: the run configuration
    :param out: the run folder (created)
    :param resume: continue from ``<out>/checkpoint`` if it exists
    :param progress: show the progress bar
    :param torch_threads: torch CPU threads (1: the small networks gain nothing from more, and
        the simulator needs the cores); None leaves torch's default
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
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
    if resume and (checkpoint / "model.zip").is_file():
        card = restore_trainer(trainer, checkpoint)
        saved = TrainingConfig.from_json(card["config"]).to_json()
        budget = {"episodes", "steps", "checkpoint_every"}
        changed = sorted(k for k, v in config.to_json().items() if saved.get(k) != v and k not in budget)
        if changed:
            warnings.warn(f"resuming {str(checkpoint)!r} with changed settings {changed}", stacklevel=2)
    (out / "config.json").write_text(_json(config.to_json()))
    model = trainer.model
    monitor = TrainingMonitor(trainer, config, out, progress)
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
    save_checkpoint(out / "final", trainer, config.to_json(), resumable=False)
    save_checkpoint(checkpoint, trainer, config.to_json())
    return trainer


def _json(data: dict[str, Any]) -> str:
    import json

    return json.dumps(data, indent=2, default=lambda v: None if isinstance(v, float) and math.isnan(v) else str(v))
