"""Safe-action selection, paper §7 (Algorithm 3): the two rules that apply the mask's verdict.

A :class:`~mixedtraffic.safety.mask.SafetyAssessment` says which meta-actions are safe (TTC score
at or above the threshold). What to execute follows one of two rules:

* :func:`select_action`, **select among the safe actions by Q**: for each agent the safe action
  with the highest preference (Q-values); if no action is safe, the one with the highest score
  (ties: the highest preference). The safest action is never preferred to a safe greedy one::

      a = argmax_{a safe} Q(s, a)        if some action is safe
      a = argmax_{a: score(a) = max score} Q(s, a)   otherwise

  Since an overlap scores below 0, the sooner the lower (:mod:`~mixedtraffic.safety.mask`),
  the fallback takes the action that puts a predicted overlap off longest.

  It applies wherever a policy has action values: a Q-network policy in the rollout loop
  (:class:`~mixedtraffic.policies.PredictPolicy`), :class:`~mixedtraffic.learning.SafeDQN`'s
  ``predict`` and its training steps (its preference then being the ε-greedy draw: random
  values with probability ε, the Q-values otherwise), and the frozen partners of
  semi-sequential training.
* :func:`replace_unsafe`, **replace a scripted action by a safe one**: a safe action is kept; an
  unsafe one becomes the first safe action in a fixed preference order (IDLE, SLOWER, FASTER,
  LANE_LEFT, LANE_RIGHT), which is :func:`select_action` with the chosen action ranked first and
  the order after it. Each replacement is an :class:`Intervention`. It applies to policies
  without action values: scripted or random AVs in the rollout loop
  (:func:`~mixedtraffic.evaluation.rollout.run_rollout`) and any actions passed through the
  :class:`~mixedtraffic.safety.wrapper.SafeActions` wrapper.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mixedtraffic.actions import ACTIONS, ACTIONS_COUNT, FASTER, IDLE, LANE_LEFT, LANE_RIGHT, SLOWER
from mixedtraffic.safety.mask import SafetyAssessment

__all__ = ["REPLACEMENT_ORDER", "Intervention", "replace_unsafe", "select_action"]

REPLACEMENT_ORDER: tuple[int, ...] = (IDLE, SLOWER, FASTER, LANE_LEFT, LANE_RIGHT)
"""The order in which :func:`replace_unsafe` tries replacements for an unsafe action."""


@dataclass(frozen=True)
class Intervention:
    """One action the mask replaced: what the learner stores as ``(s, a_unsafe, r_unsafe, done)``.

    :param agent: agent index (position in ``Scene.agents``)
    :param original: the unsafe meta-action the policy chose
    :param original_score: its safety score [s]
    :param replacement: the meta-action executed instead
    :param replacement_score: the replacement's safety score [s]
    """

    agent: int
    original: int
    original_score: float
    replacement: int
    replacement_score: float

    def __str__(self) -> str:
        return (
            f"agent {self.agent}: {ACTIONS[self.original]} (TTC {self.original_score:.2f} s)"
            f" -> {ACTIONS[self.replacement]} (TTC {self.replacement_score:.2f} s)"
        )


def select_action(q_values: np.ndarray, mask: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """Select among the safe actions by Q: the meta-action to execute for each agent.

    The safe action with the highest Q-value; an agent with no safe action takes the one with the
    highest score (ties: the highest Q). The safest action is never preferred to a safe greedy
    one.

    :param q_values: (N, 5) or (5,) action values (any preference, higher is better)
    :param mask: same shape, True = safe
    :param scores: same shape, safety scores [s]
    :return: (N,) actions, or a 0-d array for 1-d input
    """
    q = np.atleast_2d(np.asarray(q_values, dtype=float))
    safe = np.atleast_2d(np.asarray(mask, dtype=bool))
    score = np.atleast_2d(np.asarray(scores, dtype=float))
    if not q.shape == safe.shape == score.shape:
        raise ValueError(
            f"q_values {q.shape}, mask {safe.shape} and scores {score.shape} must have one shape"
        )
    greedy = np.where(safe, q, -np.inf).argmax(axis=1)
    best_score = score.max(axis=1, keepdims=True)
    fallback = np.where(score == best_score, q, -np.inf).argmax(axis=1)
    chosen = np.where(safe.any(axis=1), greedy, fallback)
    return chosen.reshape(np.shape(q_values)[:-1])


def replace_unsafe(
    actions: np.ndarray | tuple[int, ...] | list[int],
    assessment: SafetyAssessment,
    preference: tuple[int, ...] = REPLACEMENT_ORDER,
) -> tuple[np.ndarray, tuple[Intervention, ...]]:
    """Replace a scripted action by a safe one: keep each agent's action if safe, else the first
    safe action in ``preference`` (:func:`select_action` with the chosen action ranked first).

    :param actions: (N,) meta-actions chosen by the policy
    :param assessment: the mask's verdict on the current scene
    :param preference: order in which replacements are preferred
    :return: the executed actions (N,) and one :class:`Intervention` per replaced action
    """
    chosen = np.asarray(actions, dtype=int).reshape(-1)
    if chosen.shape[0] != assessment.mask.shape[0]:
        raise ValueError(
            f"actions has {chosen.shape[0]} entries, expected {assessment.mask.shape[0]}"
        )
    if sorted(preference) != list(range(ACTIONS_COUNT)):
        raise ValueError(f"preference={preference!r} must order all of 0..{ACTIONS_COUNT - 1}")
    rank = np.empty(ACTIONS_COUNT)
    rank[list(preference)] = -np.arange(ACTIONS_COUNT, dtype=float)
    q = np.repeat(rank[None, :], chosen.size, axis=0)
    q[np.arange(chosen.size), chosen] = 1.0
    executed = select_action(q, assessment.mask, assessment.scores)
    interventions = tuple(
        Intervention(
            agent=int(i),
            original=int(chosen[i]),
            original_score=float(assessment.scores[i, chosen[i]]),
            replacement=int(executed[i]),
            replacement_score=float(assessment.scores[i, executed[i]]),
        )
        for i in np.flatnonzero(executed != chosen)
    )
    return executed, interventions
