"""A gymnasium wrapper that puts the paper §7 safety prioritizer in front of any policy.

Before each step the wrapper reads the env's scene (``env.unwrapped.scene()``), scores every
agent's meta-actions with a :class:`~mixedtraffic.safety.SafetyMask` (minimum predicted
time-to-collision, ``TTC = gap / closing speed``), and replaces each unsafe action
(:func:`~mixedtraffic.safety.selection.replace_unsafe`, the rule for actions without Q-values). What
it replaced is returned in ``info["safety_interventions"]``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from mixedtraffic.safety.mask import SafetyAssessment, SafetyMask
from mixedtraffic.safety.selection import REPLACEMENT_ORDER, Intervention, replace_unsafe
from mixedtraffic.scene import Scene

__all__ = ["SafeActions"]


class SafeActions(gym.Wrapper[Any, tuple[int, ...], Any, tuple[int, ...]]):
    """Apply a :class:`SafetyMask` to the tuple of per-AV meta-actions of a multi-agent env.

    A safe action passes unchanged. An unsafe one is replaced by the best safe action in the
    order ``preference`` (or, if none is safe, by the action with the highest score).

    ``info`` gains ``safety_interventions`` (a tuple of :class:`Intervention`),
    ``safety_scores`` (N, 5) [s], ``safety_mask`` (N, 5) and ``executed_action``.

    :param env: an env whose unwrapped form has ``scene()`` and takes a tuple of N ints
    :param mask: the safety prioritizer (its ``threshold = 0`` makes the wrapper a no-op)
    :param preference: order in which replacement actions are preferred

    Typical use in a notebook: ``env = SafeActions(env, SafetyMask(threshold=1.5))``.
    """

    def __init__(
        self,
        env: gym.Env[Any, Any],
        mask: SafetyMask | None = None,
        preference: tuple[int, ...] = REPLACEMENT_ORDER,
    ) -> None:
        super().__init__(env)
        scene = getattr(env.unwrapped, "scene", None)
        if not callable(scene):
            raise TypeError(f"env={env!r} must provide scene() on its unwrapped env")
        self._scene: Callable[[], Scene] = scene
        self.mask = mask if mask is not None else SafetyMask()
        self.preference = preference
        self.last_assessment: SafetyAssessment | None = None
        self.last_interventions: tuple[Intervention, ...] = ()
        self.interventions_count = 0
        self.decisions_count = 0

    def assess(self) -> SafetyAssessment:
        """Score the env's current scene."""
        return self.mask.evaluate(self._scene())

    def action_masks(self) -> np.ndarray:
        """(N, 5) True = safe, sb3-contrib's convention."""
        return self.assess().mask

    def step(
        self, action: tuple[int, ...]
    ) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Replace the unsafe actions, then step the env with the executed ones."""
        assessment = self.assess()
        executed, interventions = replace_unsafe(action, assessment, self.preference)
        self.last_assessment, self.last_interventions = assessment, interventions
        self.interventions_count += len(interventions)
        self.decisions_count += executed.size
        observation, reward, terminated, truncated, info = self.env.step(
            tuple(int(a) for a in executed)
        )
        info = dict(info)
        info.update(
            safety_interventions=interventions,
            safety_scores=assessment.scores,
            safety_mask=assessment.mask,
            executed_action=tuple(int(a) for a in executed),
        )
        return observation, reward, terminated, truncated, info
