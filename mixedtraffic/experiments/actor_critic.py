"""The Conv3D + A2C baseline of the architecture comparison, paper §9 H3 (stable-baselines3's A2C).

One actor-critic network with the VelocityMap Conv3D extractor (paper §4) drives every AV:
AV 0 is the learner seen through a :class:`~mixedtraffic.views.LearnerView`, and the other
AVs sample their actions from the same live network (parameter sharing). Unlike the full
method there is no safety mask, no replay and no semi-sequential freezing. Its loss is SB3's::

    L = -log π(a|s) · A(s, a) + c_v (R - V(s))² - c_e H(π(·|s)),   A = R - V(s)
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

__all__ = ["train_a2c_and_test"]


class EpisodeLog(BaseCallback):
    """Writes ``episodes.csv`` (the columns :func:`~mixedtraffic.experiments.runs.learning_curve`
    reads) and stops after ``episodes`` episodes."""

    def __init__(self, path: Path, episodes: int) -> None:
        super().__init__()
        self.path, self.episodes = path, episodes
        self.done_episodes = 0
        self.episode_return = 0.0

    def _on_training_start(self) -> None:
        self.handle = self.path.open("w", newline="")
        self.writer = csv.writer(self.handle)
        self.writer.writerow(["episode", "timesteps", "return", "crashed", "mission"])

    def _on_step(self) -> bool:
        self.episode_return += float(self.locals["rewards"][0])
        if self.locals["dones"][0]:
            info = self.locals["infos"][0]
            self.done_episodes += 1
            self.writer.writerow(
                [
                    self.done_episodes,
                    self.num_timesteps,
                    f"{self.episode_return:.4f}",
                    int(bool(info["crashed"])),
                    info["mission"]["status"],
                ]
            )
            self.episode_return = 0.0
        return self.done_episodes < self.episodes

    def _on_training_end(self) -> None:
        self.handle.close()


def train_a2c_and_test(
    training: dict[str, Any],
    situations: list[dict[str, Any]],
    test_episodes: int,
    out: str,
    a2c: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Job function: train the Conv3D + A2C baseline, then test it in every situation.

    :param training: a TrainingConfig (as JSON): env, observation and episode budget
    :param situations: test situations ``{"name": ..., **overrides}``
    :param test_episodes: test episodes per situation
    :param out: job folder (``a2c.zip`` and ``episodes.csv`` go there; an existing ``a2c.zip``
        is reused)
    :param a2c: A2C keyword overrides (``n_steps``, ``learning_rate``, ...)
    """
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import A2C

    from mixedtraffic.experiments.runs import learning_curve, situation_config, test_policy
    from mixedtraffic.learning.extractors import extractor_for
    from mixedtraffic.views.learner import LearnerView

    th.set_num_threads(1)
    folder = Path(out)
    config = situation_config(training, {})
    saved = folder / "a2c.zip"
    if saved.exists():
        model = A2C.load(saved, device="cpu")
    else:
        env = gym.make(config.env_id, config=config.env_config())
        holder: dict[str, Any] = {}

        def partners(observations: Sequence[np.ndarray], agents: Sequence[int]) -> list[int]:
            actions, _ = holder["model"].predict(np.stack(observations), deterministic=False)
            return [int(a) for a in np.atleast_1d(actions)]

        view = LearnerView(env, learner=0, partner_policy=partners)
        extractor = extractor_for(
            view.observation_space, "conv3d" if config.observation == "velocity_map" else "auto"
        )
        settings: dict[str, Any] = {
            "gamma": 0.95,
            "learning_rate": 5e-4,
            "n_steps": 5,
            **(a2c or {}),
        }
        model = A2C(
            "MlpPolicy",
            view,
            policy_kwargs={"features_extractor_class": extractor},
            seed=config.seed,
            device="cpu",
            **settings,
        )
        holder["model"] = model
        episodes = int(config.episodes or 1)
        model.learn(total_timesteps=10**9, callback=EpisodeLog(folder / "episodes.csv", episodes))
        model.save(saved)
        view.close()
    # the most probable action of each AV, batched, no mask (as_policy wraps the SB3 model)
    tests = {
        s["name"]: test_policy(model, training, s, test_episodes, safe=False) for s in situations
    }
    (folder / "tests.json").write_text(json.dumps(tests, indent=2))
    return {
        "training": training,
        "tests": tests,
        "curve": learning_curve(folder),
        "source_episodes": 0,
    }
