"""Semi-sequential multi-agent training, paper §6 (Algorithm 1).

One Q-network w is shared by all N AVs. At any time one AV is the *learner*: it acts and learns
with w⁺ (the SB3 model, through a :class:`~mixedtraffic.views.training.TrainingView`).
The other AVs are *partners*: they act with a frozen copy w⁻, greedily among their safe actions
(Algorithm 3's test rule), all partners in one batched forward pass. Every ``rotation_steps``
env steps::

    w⁻ ← w⁺                        (the partners catch up with what the learner learnt)
    learner ← (learner + 1) mod N  (at the next episode start, so an episode has one learner)

Between two syncs the partners' policy is stationary, which tames the non-stationarity of N
independent learners. With ``share_experience=True`` the partners' transitions go into the
replay buffer too (DQN is off-policy, and the network is shared, so they are valid data).

The rotation is an SB3 callback (:class:`RotationCallback`), so SB3's ``learn`` loop runs as is.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from torch import nn

from mixedtraffic.env.core import MixedTrafficEnv, multi_agent_env
from mixedtraffic.learning.dqn import SafeDQN
from mixedtraffic.safety.selection import select_action
from mixedtraffic.views.training import TrainingView

__all__ = ["FrozenPartners", "RotationCallback", "SemiSequentialTrainer", "StopAfterEpisodes"]


class FrozenPartners:
    """``partner_policy(observations, agents)``: masked greedy actions of a frozen Q-network.

    :param network: the frozen copy w⁻ (any module mapping a batch of observations to Q-values)
    :param env: the multi-agent env (for the partners' safety masks and scores)
    :param safety: apply the env's mask (Algorithm 3, test rule)

    After each call, ``last_proposed`` maps every partner to its unmasked greedy action.
    """

    def __init__(self, network: nn.Module, env: MixedTrafficEnv, safety: bool = True) -> None:
        self.network = network
        self.env = env
        self.safety = safety
        self.last_proposed: dict[int, int] = {}

    def __call__(self, observations: Sequence[np.ndarray], agents: Sequence[int]) -> list[int]:
        batch = th.as_tensor(np.stack(observations), dtype=th.float32)
        with th.no_grad():
            q = self.network(batch).cpu().numpy()
        proposed = q.argmax(axis=1)
        assessment = self.env.safety_assessment() if self.safety else None
        if assessment is None:
            executed = proposed
        else:
            rows = list(agents)
            executed = select_action(q, assessment.mask[rows], assessment.scores[rows])
        self.last_proposed = {int(j): int(a) for j, a in zip(agents, proposed, strict=True)}
        return [int(a) for a in executed]


class RotationCallback(BaseCallback):
    """Every ``rotation_steps`` env steps: sync w⁻ ← w⁺ and pass the learner role on.

    :param trainer: the trainer whose frozen copy and view it updates
    :param rotation_steps: N_iterations of paper §6 [env steps]
    """

    def __init__(self, trainer: SemiSequentialTrainer, rotation_steps: int) -> None:
        super().__init__()
        self.trainer = trainer
        self.rotation_steps = rotation_steps

    def _on_step(self) -> bool:
        if self.num_timesteps % self.rotation_steps == 0:
            self.trainer.sync()
            self.trainer.rotate()
        return True


class StopAfterEpisodes(BaseCallback):
    """Stop ``learn`` once the model has completed ``episodes`` episodes in total.

    :param episodes: target of ``SafeDQN.completed_episodes``
    """

    def __init__(self, episodes: int) -> None:
        super().__init__()
        self.episodes = episodes

    def _on_step(self) -> bool:
        return bool(self.model.completed_episodes < self.episodes)  # type: ignore[attr-defined]


class SemiSequentialTrainer:
    """One shared Q-network trained by rotating the learner role among the AVs.

    :param env_id: gymnasium id, e.g. "mixedtraffic/merge-v0"
    :param config: env config overrides
    :param agent_kwargs: SafeDQN arguments (hyper-parameters, ``safety``, ``unsafe_reward``...)
    :param rotation_steps: env steps between syncs w⁻ ← w⁺ and learner rotations
    :param share_experience: also store the partners' transitions in the buffer
    :param seed: seed of the env and the learner

    >>> trainer = SemiSequentialTrainer(  # doctest: +SKIP
    ...     "mixedtraffic/merge-v0", {"duration": 10}, {"prefill_episodes": 5}, rotation_steps=200
    ... )
    >>> model = trainer.train(episodes=100)  # doctest: +SKIP
    """

    def __init__(
        self,
        env_id: str = "mixedtraffic/merge-v0",
        config: dict[str, Any] | None = None,
        agent_kwargs: dict[str, Any] | None = None,
        rotation_steps: int = 1_000,
        share_experience: bool = False,
        seed: int | None = None,
    ) -> None:
        if (
            isinstance(rotation_steps, bool)
            or not isinstance(rotation_steps, int)
            or rotation_steps < 1
        ):
            raise ValueError(
                f"rotation_steps={rotation_steps!r} must be an integer >= 1 [env steps]"
            )
        kwargs = dict(agent_kwargs or {})
        for key in ("env", "share_experience", "seed"):
            if key in kwargs:
                raise ValueError(f"agent_kwargs must not set {key!r}; the trainer sets it")
        self.env_id = env_id
        self.config = dict(config or {})
        self.rotation_steps = rotation_steps
        self.share_experience = share_experience
        self.env = gym.make(env_id, config=self.config)
        self.multi_agent: MixedTrafficEnv = multi_agent_env(self.env)
        self.partners = FrozenPartners(nn.Identity(), self.multi_agent, kwargs.get("safety", True))
        self.view = TrainingView(self.env, 0, self.partners, record_partners=share_experience)
        self.model = SafeDQN(env=self.view, share_experience=share_experience, seed=seed, **kwargs)
        self.partners.network = self._frozen_copy()
        self.syncs = 0

    @property
    def agents_count(self) -> int:
        """Number of AVs N."""
        return self.view.agents_count

    @property
    def learner(self) -> int:
        """The AV the learner network drives now."""
        return self.view.learner

    @property
    def frozen_network(self) -> nn.Module:
        """The partners' frozen copy w⁻."""
        return self.partners.network

    def _frozen_copy(self) -> nn.Module:
        network = copy.deepcopy(self.model.q_net)
        network.set_training_mode(False)
        for parameter in network.parameters():
            parameter.requires_grad_(False)
        return network

    def sync(self) -> None:
        """w⁻ ← w⁺."""
        self.partners.network.load_state_dict(self.model.q_net.state_dict())
        self.syncs += 1

    def rotate(self) -> None:
        """Pass the learner role to the next AV from the next episode on."""
        current = (
            self.view.next_learner if self.view.next_learner is not None else self.view.learner
        )
        self.view.rotate_to((current + 1) % self.agents_count)

    def train(
        self,
        episodes: int | None = None,
        steps: int | None = None,
        callbacks: Sequence[BaseCallback] = (),
    ) -> SafeDQN:
        """Train for ``episodes`` more episodes or ``steps`` more env steps (exactly one).

        With an episode budget, ε decays over the episodes of :attr:`SafeDQN.episode_budget`
        (set here to the episodes done so far plus ``episodes`` unless a resumed run set it).
        """
        if (episodes is None) == (steps is None):
            raise ValueError(f"give exactly one budget: episodes={episodes!r}, steps={steps!r}")
        model = self.model
        fresh = model.num_timesteps == 0
        chain: list[BaseCallback] = [RotationCallback(self, self.rotation_steps), *callbacks]
        if episodes is not None:
            if episodes < 1:
                raise ValueError(f"episodes={episodes!r} must be >= 1")
            target = model.completed_episodes + episodes
            if model.episode_budget is None or model.episode_budget < target:
                model.episode_budget = target
            chain.append(StopAfterEpisodes(target))
            duration = (
                self.multi_agent.config["duration"] * self.multi_agent.config["policy_frequency"]
            )
            total = (episodes + 1) * int(np.ceil(duration)) + 1
        else:
            if steps is None or steps < 1:
                raise ValueError(f"steps={steps!r} must be >= 1")
            total = steps
        model.learn(total_timesteps=total, callback=CallbackList(chain), reset_num_timesteps=fresh)
        return model
