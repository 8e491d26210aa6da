"""The one policy protocol: one meta-action per AV from what a policy may read at a decision.

:class:`Policy` is what every consumer drives (the rollout loop of
:mod:`mixedtraffic.evaluation`, hence ``evaluate``, the recorder, the widgets, the demo and the
CLI): ``act(state: PolicyInput) -> actions``. :func:`as_policy` turns whatever a user has into
one:

- a scripted ``policy(scene) -> actions`` (:mod:`mixedtraffic.policies.scripted`), which reads
  the scene and never the mask: the loop applies the mask to its actions;
- a stable-baselines3-style model with ``predict(observation, ...)``, wrapped in
  :class:`PredictPolicy`. A Q-network with ``q_values`` and masked ``predict`` (a
  :class:`~mixedtraffic.learning.SafeDQN`) takes the mask's test rule itself (Algorithm 3: the
  safe action of highest Q; with none safe, the action of highest TTC score) on one forward pass
  for all AVs;
- an object that already has ``act(state)``.

A policy that applies the mask itself says so with ``honours_mask = True``; the loop then only
records what the mask changed (``propose(state)``: the actions without the mask).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

import numpy as np

from mixedtraffic.safety.selection import select_action
from mixedtraffic.scene import Scene

__all__ = ["Policy", "PolicyInput", "PredictPolicy", "ScenePolicy", "as_policy", "is_learned"]


@dataclass(frozen=True, eq=False)
class PolicyInput:
    """What a policy may read at one decision.

    :param scene: the traffic as arrays
    :param observations: one observation per AV (what a learned policy reads)
    :param action_masks: (N, 5) True where an action is safe (all True when no mask is applied)
    :param safety_scores: (N, 5) the mask's scores [s] (None when no mask is applied): with no
        safe action, the test rule takes the action of highest score
    """

    scene: Scene
    observations: tuple[np.ndarray, ...]
    action_masks: np.ndarray
    safety_scores: np.ndarray | None = None


@runtime_checkable
class Policy(Protocol):
    """The policy protocol: one meta-action per AV from a :class:`PolicyInput`.

    Optional: ``honours_mask`` (True if ``act`` applies ``state.action_masks`` itself),
    ``propose(state)`` (its actions without the mask, to record interventions) and ``reset()``
    (called at each episode start).
    """

    def act(self, state: PolicyInput) -> Sequence[int]: ...


class ScenePolicy(Protocol):
    """A scripted policy: ``policy(scene) -> actions`` (see
    :mod:`mixedtraffic.policies.scripted`)."""

    def __call__(self, scene: Scene) -> Sequence[int]: ...


@dataclass(frozen=True)
class _SceneAdapter:
    policy: Callable[[Scene], Sequence[int]]
    honours_mask = False

    def act(self, state: PolicyInput) -> Sequence[int]:
        return self.policy(state.scene)

    def reset(self) -> None:
        reset = getattr(self.policy, "reset", None)
        if callable(reset):
            reset()


@dataclass(frozen=True)
class PredictPolicy:
    """A learned model with stable-baselines3's ``predict(obs, deterministic=...)``, or a
    Q-network with ``q_values(batch) -> (B, 5)``.

    Each AV's observation goes through the same shared network (paper §6): an SB3 model gets
    all AVs' observations in one batched call, any other model one call per AV. When ``predict``
    accepts ``action_masks`` (sb3-contrib's convention), the safety mask rows are passed.

    :param model: anything with ``predict(observation, deterministic=True) -> (action, state)``
        or ``q_values``
    :param deterministic: greedy actions (test mode)
    """

    model: Any
    deterministic: bool = True

    @property
    def honours_mask(self) -> bool:
        """Whether the model gets the mask (a Q-network, or ``predict`` takes ``action_masks``)."""
        return self._q_network or self._takes_masks

    def act(self, state: PolicyInput) -> Sequence[int]:
        masks = state.action_masks if self._takes_masks else None
        if self._q_network:  # Algorithm 3's test rule on one forward pass for all AVs
            scores = (
                state.safety_scores
                if state.safety_scores is not None
                else state.action_masks.astype(float)
            )
            return tuple(int(a) for a in select_action(self._q(state), state.action_masks, scores))
        if self._batched:  # one forward pass for all AVs
            return self._actions(np.stack(state.observations), masks)
        return tuple(
            self._action(observation, None if masks is None else masks[i])
            for i, observation in enumerate(state.observations)
        )

    def propose(self, state: PolicyInput) -> Sequence[int] | None:
        """The greedy actions without the mask, or None when the mask never reaches the model.

        The rollout loop records an intervention wherever the mask inside ``predict`` made the
        model take another action than this one.
        """
        if not self.honours_mask or not self.deterministic or state.action_masks.all():
            return None
        if self._q_network:
            return tuple(int(a) for a in self._q(state).argmax(axis=1))
        if self._batched:
            return self._actions(np.stack(state.observations))
        return tuple(self._action(observation) for observation in state.observations)

    def _actions(
        self, observations: np.ndarray, masks: np.ndarray | None = None
    ) -> tuple[int, ...]:
        """All AVs' actions from one batched ``predict`` call."""
        kwargs: dict[str, Any] = {"deterministic": self.deterministic}
        if masks is not None:
            kwargs["action_masks"] = masks
        actions, _ = self.model.predict(observations, **kwargs)
        return tuple(int(a) for a in np.asarray(actions).reshape(-1))

    def _action(self, observation: np.ndarray, mask: np.ndarray | None = None) -> int:
        """One AV's action from ``predict``, with its mask row if given."""
        kwargs: dict[str, Any] = {"deterministic": self.deterministic}
        if mask is not None:
            kwargs["action_masks"] = mask
        action, _ = self.model.predict(observation, **kwargs)
        return int(np.asarray(action).reshape(-1)[0])

    def _q(self, state: PolicyInput) -> np.ndarray:
        """Q-values (N, 5) of all AVs at ``state``, computed once per state."""
        cached = self.__dict__.get("_last_q")
        if cached is None or cached[0] is not state:
            cached = (state, np.asarray(self.model.q_values(np.stack(state.observations))))
            object.__setattr__(self, "_last_q", cached)
        return cached[1]

    @cached_property
    def _q_network(self) -> bool:
        """A greedy Q-network with the mask's test rule (SafeDQN: ``q_values`` and masked
        ``predict``)."""
        has_q = callable(getattr(self.model, "q_values", None))
        return (
            self.deterministic
            and has_q
            and (self._takes_masks or not callable(getattr(self.model, "predict", None)))
        )

    @cached_property
    def _batched(self) -> bool:
        """Whether ``predict`` takes a batch (an SB3 model: its policy tells batches apart)."""
        return callable(
            getattr(getattr(self.model, "policy", None), "is_vectorized_observation", None)
        )

    @cached_property
    def _takes_masks(self) -> bool:
        """Whether ``predict`` accepts ``action_masks`` (read once from its signature)."""
        predict = getattr(self.model, "predict", None)
        return callable(predict) and "action_masks" in inspect.signature(predict).parameters


def as_policy(policy: Any) -> Policy:
    """Turn a scripted policy, a :class:`Policy` or an SB3-style model into a :class:`Policy`.

    :raises TypeError: if ``policy`` has neither ``act``, ``predict`` nor ``__call__``, or is a
        path (load a checkpoint with :func:`mixedtraffic.learning.checkpoint_io.load_policy`)
    """
    if isinstance(policy, Policy):
        return policy
    if callable(getattr(policy, "predict", None)) or callable(getattr(policy, "q_values", None)):
        return PredictPolicy(policy)
    if isinstance(policy, str) or hasattr(policy, "__fspath__"):
        raise TypeError(
            f"policy={str(policy)!r} is a path; load the checkpoint first: "
            "model, card = mixedtraffic.learning.checkpoint_io.load_policy(path)"
        )
    if callable(policy):
        return _SceneAdapter(policy)
    raise TypeError(
        f"policy={policy!r} must be a callable policy(scene) -> actions, have act(state) "
        "or predict(observation)"
    )


def is_learned(policy: Any) -> bool:
    """Whether ``policy`` is a learned model (it predicts), not a scripted one."""
    adapted = as_policy(policy)
    return isinstance(adapted, PredictPolicy) or bool(getattr(adapted, "honours_mask", False))
