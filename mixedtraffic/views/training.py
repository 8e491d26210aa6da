"""The learner's view with what training needs, paper §6 (semi-sequential training) and §7.

:class:`TrainingView` is a :class:`~mixedtraffic.views.LearnerView` (one AV exposed to SB3, the
partners driven by ``partner_policy``) that adds, without changing the env:

- ``safety_scores()``: the learner's five TTC safety scores [s], next to ``action_masks()``, so
  that Algorithm 3 can fall back on the highest score when no action is safe;
- ``rotate_to(agent)``: hand the learner role to another AV *at the next reset*, so that an
  episode's transitions all belong to one AV (an observation of AV 0 never meets a next
  observation of AV 1);
- ``info["learner"]`` (the learner's index) and ``info["rare_event"]`` (the learner crashed, or
  the mission was accomplished, in this step), read by the balanced replay buffer;
- with ``record_partners=True``, ``info["partner_transitions"]``: one :class:`PartnerTransition`
  per partner AV still driving, for ``share_experience`` (DQN is off-policy, so the frozen AVs'
  experience is valid training data too).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from mixedtraffic.views.learner import LearnerView, PartnerPolicy

__all__ = ["PartnerTransition", "TrainingView"]


@dataclass(frozen=True, eq=False)
class PartnerTransition:
    """One partner AV's step ``(s, a, r, s', terminated)``.

    :param agent: the partner's index
    :param observation: s
    :param action: a, the executed meta-action
    :param reward: r, the partner's own reward R_j
    :param next_observation: s'
    :param terminated: the partner crashed or the episode terminated (no bootstrapping)
    :param rare: a rare event for that partner (crash, or mission accomplished)
    :param unsafe_action: the action the partner's policy proposed if the mask replaced it
    """

    agent: int
    observation: np.ndarray
    action: int
    reward: float
    next_observation: np.ndarray
    terminated: bool
    rare: bool
    unsafe_action: int | None = None


class TrainingView(LearnerView):
    """A :class:`LearnerView` with safety scores, deferred rotation and rare-event flags.

    :param env: the multi-agent env
    :param learner: index of the first learner AV
    :param partner_policy: how the other AVs act; if it has ``last_proposed`` (a dict agent →
        proposed action) after each call, mask replacements are reported in partner transitions
    :param record_partners: put ``info["partner_transitions"]`` in every step's info
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        learner: int = 0,
        partner_policy: PartnerPolicy | None = None,
        record_partners: bool = False,
    ) -> None:
        super().__init__(env, learner=learner, partner_policy=partner_policy)
        self.record_partners = record_partners
        self.next_learner: int | None = None
        self.random_state_at_reset: dict[str, Any] | None = None
        self._resume_random_state: dict[str, Any] | None = None
        self._crashed: tuple[bool, ...] = ()
        self._done: tuple[bool, ...] = ()
        self._mission_status = "pending"

    def rotate_to(self, agent: int) -> None:
        """Make ``agent`` the learner from the next reset on."""
        if not 0 <= agent < self.agents_count:
            raise ValueError(f"agent={agent!r} must be in [0, {self.agents_count})")
        self.next_learner = int(agent)

    def safety_scores(self) -> np.ndarray:
        """(5,) the learner's safety scores [s] (inf everywhere without a mask)."""
        assessment = self.multi_agent.safety_assessment()
        if assessment is None:
            return np.full(self.action_space.n, np.inf)  # type: ignore[attr-defined]
        return np.asarray(assessment.scores[self.learner])

    def resume_random_state(self, state: dict[str, Any]) -> None:
        """Make the next reset draw its episode from ``state`` (the env generator's state that a
        checkpoint saved from :attr:`random_state_at_reset`), whatever seed it is given: a resumed
        run then meets the traffic the uninterrupted run met."""
        self._resume_random_state = copy.deepcopy(state)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if self.next_learner is not None:
            self.learner, self.next_learner = self.next_learner, None
        generator = getattr(self.multi_agent, "_np_random", None)
        if self._resume_random_state is not None and generator is not None:
            generator.bit_generator.state = self._resume_random_state
            self._resume_random_state, seed = None, None
        # what this reset draws from: a checkpoint taken before the next reset saves it
        self.random_state_at_reset = (
            None if generator is None else copy.deepcopy(generator.bit_generator.state)
        )
        observation, info = super().reset(seed=seed, options=options)
        self._crashed = (False,) * self.agents_count
        self._done = (False,) * self.agents_count
        self._mission_status = info["mission"]["status"]
        info = {**info, "learner": self.learner, "rare_event": False}
        return observation, info

    def step(self, action: int) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        before = self._observations
        partners = [j for j in self.partners if not self._done[j]]
        observation, reward, terminated, truncated, info = super().step(action)
        crashed = tuple(bool(c) for c in info["agents_crashed"])
        accomplished = (
            self._mission_status == "pending" and info["mission"]["status"] == "accomplished"
        )
        new_crash = [c and not was for c, was in zip(crashed, self._crashed, strict=True)]
        done = tuple(
            bool(t) or terminated for t in info["agents_terminated"]
        )
        info = {
            **info,
            "learner": self.learner,
            "rare_event": new_crash[self.learner] or accomplished,
        }
        if self.record_partners:
            proposed = getattr(self.partner_policy, "last_proposed", {}) or {}
            executed = info["action"]
            info["partner_transitions"] = tuple(
                PartnerTransition(
                    agent=j,
                    observation=before[j],
                    action=int(executed[j]),
                    reward=float(info["agents_rewards"][j]),
                    next_observation=self._observations[j],
                    terminated=done[j],
                    rare=new_crash[j] or accomplished,
                    unsafe_action=(
                        int(proposed[j]) if j in proposed and proposed[j] != executed[j] else None
                    ),
                )
                for j in partners
            )
        self._crashed, self._done = crashed, done
        self._mission_status = info["mission"]["status"]
        return observation, reward, terminated, truncated, info
