"""One seeded rollout, recorded for display: what the rerun log, the animation and the widgets show.

:func:`run_rollout` plays one episode of a policy and keeps, besides the env's own ``info``:

- every simulation frame (15 per policy step by default), so that an animation or a rerun
  timeline moves smoothly between the 1 Hz decisions;
- per policy step: the actions chosen and executed, the safety mask's TTC scores per action at
  decision time, its interventions (original → replacement), the per-agent rewards and their
  decomposition (``info["reward_terms"]``), crashes and the mission status.

The policy can be a scripted ``policy(scene) -> actions`` (:mod:`mixedtraffic.policies`), an
object with ``act(state: PolicyInput) -> actions`` (the general protocol, :class:`RolloutPolicy`),
or a stable-baselines3-style model with ``predict(obs)`` applied to each AV's observation
(:class:`PredictPolicy`). :func:`as_policy` turns any of them into a :class:`RolloutPolicy`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

from mixedtraffic.actions import ACTIONS_COUNT
from mixedtraffic.observations import policy_observation
from mixedtraffic.safety import (
    Intervention,
    SafetyAssessment,
    SafetyMask,
    apply_safety,
    select_action,
)
from mixedtraffic.scene import RoadLayout, Scene

__all__ = [
    "CLASS_COLOURS",
    "Frame",
    "PolicyInput",
    "PredictPolicy",
    "Rollout",
    "RolloutPolicy",
    "ScenePolicy",
    "StepRecord",
    "check_observation",
    "as_policy",
    "run_rollout",
    "vehicle_class",
]

CLASS_COLOURS: dict[str, tuple[int, int, int]] = {
    "av": (50, 200, 0),
    "mission": (200, 0, 150),
    "aggressive": (220, 60, 60),
    "moderate": (230, 170, 40),
    "conservative": (60, 120, 220),
    "other": (150, 150, 150),
}
"""Display colour per vehicle class (the env's own colours; graded and custom HVs in grey)."""


# ---------------------------------------------------------------------- policies


@dataclass(frozen=True, eq=False)
class PolicyInput:
    """What a policy may read at one decision.

    :param scene: the traffic as arrays
    :param observations: one observation per AV (what a learned policy reads)
    :param action_masks: (N, 5) True where an action is safe (all True without a mask)
    :param safety_scores: (N, 5) the mask's scores [s] (None without a mask): with no safe
        action, the test rule takes the action of highest score
    """

    scene: Scene
    observations: tuple[np.ndarray, ...]
    action_masks: np.ndarray
    safety_scores: np.ndarray | None = None


@runtime_checkable
class RolloutPolicy(Protocol):
    """The general policy protocol: one meta-action per AV from a :class:`PolicyInput`."""

    def act(self, state: PolicyInput) -> Sequence[int]: ...


class ScenePolicy(Protocol):
    """A scripted policy: ``policy(scene) -> actions`` (see :mod:`mixedtraffic.policies`)."""

    def __call__(self, scene: Scene) -> Sequence[int]: ...


@dataclass(frozen=True)
class _SceneAdapter:
    policy: Callable[[Scene], Sequence[int]]

    def act(self, state: PolicyInput) -> Sequence[int]:
        return self.policy(state.scene)


@dataclass(frozen=True)
class PredictPolicy:
    """A learned model with stable-baselines3's ``predict(obs, deterministic=...)``, per AV.

    Each AV's observation goes through the same shared network (paper §6): an SB3 model gets
    all AVs' observations in one batched call, any other model one call per AV. When ``predict``
    accepts ``action_masks`` (sb3-contrib's convention), the safety mask rows are passed.

    :param model: anything with ``predict(observation, deterministic=True) -> (action, state)``
    :param deterministic: greedy actions (test mode)
    """

    model: Any
    deterministic: bool = True

    def act(self, state: PolicyInput) -> Sequence[int]:
        masks = state.action_masks if self._takes_masks else None
        if self._q_network:  # Algorithm 3's test rule on one forward pass for all AVs
            scores = state.safety_scores if state.safety_scores is not None else state.action_masks.astype(float)
            return tuple(int(a) for a in select_action(self._q(state), state.action_masks, scores, mode="test"))
        if self._batched:  # one forward pass for all AVs
            return self._actions(np.stack(state.observations), masks)
        return tuple(
            self._action(observation, None if masks is None else masks[i])
            for i, observation in enumerate(state.observations)
        )

    def propose(self, state: PolicyInput) -> Sequence[int] | None:
        """The greedy actions without the mask, or None when the mask never reaches the model.

        :func:`run_rollout` records an intervention wherever the mask inside ``predict`` made the
        model take another action than this one (as :class:`~mixedtraffic.metrics.QNetworkPolicy`
        counts them).
        """
        if not self._takes_masks or not self.deterministic or state.action_masks.all():
            return None
        if self._q_network:
            return tuple(int(a) for a in self._q(state).argmax(axis=1))
        if self._batched:
            return self._actions(np.stack(state.observations))
        return tuple(self._action(observation) for observation in state.observations)

    def _actions(self, observations: np.ndarray, masks: np.ndarray | None = None) -> tuple[int, ...]:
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
        """A greedy Q-network with the mask's test rule (SafeDQN: ``q_values`` and masked ``predict``)."""
        return self.deterministic and self._takes_masks and callable(getattr(self.model, "q_values", None))

    @cached_property
    def _batched(self) -> bool:
        """Whether ``predict`` takes a batch (an SB3 model: its policy tells batches apart)."""
        return callable(getattr(getattr(self.model, "policy", None), "is_vectorized_observation", None))

    @cached_property
    def _takes_masks(self) -> bool:
        """Whether ``predict`` accepts ``action_masks`` (read once from its signature)."""
        return "action_masks" in inspect.signature(self.model.predict).parameters


def as_policy(policy: Any) -> RolloutPolicy:
    """Turn a scripted policy, a :class:`RolloutPolicy` or an SB3-style model into a RolloutPolicy.

    :raises TypeError: if ``policy`` has neither ``act``, ``predict`` nor ``__call__``
    """
    if isinstance(policy, RolloutPolicy):
        return policy
    if callable(getattr(policy, "predict", None)):
        return PredictPolicy(policy)
    if callable(policy):
        return _SceneAdapter(policy)
    raise TypeError(
        f"policy={policy!r} must be a callable policy(scene) -> actions, have act(state) "
        "or predict(observation)"
    )


def check_observation(policy: Any, observation: Any) -> None:
    """Refuse an env whose observation type is not the one a learned policy reads.

    :raises ValueError: naming both types and the fix
    """
    needed = policy_observation(policy)
    given = observation.get("type") if isinstance(observation, dict) else type(observation).__name__
    if needed is not None and needed.get("type") != given:
        raise ValueError(
            f"the policy reads observation type {needed.get('type')!r} but the env gives {given!r}; "
            "build the env with mixedtraffic.observations.env_config_for(policy, config)"
        )


# ---------------------------------------------------------------------- records


@dataclass(frozen=True, eq=False)
class Frame:
    """All vehicles at one simulation frame.

    :param time: simulation time [s]
    :param step: index of the policy decision being executed (0-based)
    :param position: (n, 2) positions [m]
    :param velocity: (n, 2) velocities [m/s]
    :param crashed: (n,) crashed so far
    """

    time: float
    step: int
    position: np.ndarray
    velocity: np.ndarray
    crashed: np.ndarray


@dataclass(frozen=True, eq=False)
class StepRecord:
    """One policy step: the decision at ``time`` and what came of it one step later.

    :param step: decision index (0-based)
    :param time: decision time [s]
    :param speeds: (N,) AV speeds at decision time [m/s]
    :param chosen: the policy's actions
    :param executed: the actions executed (differ where the mask intervened)
    :param interventions: the mask's replacements
    :param safety_scores: (N, 5) TTC per action at decision time [s] (inf = no conflict), or None
    :param rewards: (N,) rewards earned in the step
    :param reward_terms: per AV, the decomposition of its reward
    :param mission: ``info["mission"]`` after the step
    :param crashed: ids of every vehicle crashed so far, in crash order
    :param new_crashes: ids that crashed during this step
    """

    step: int
    time: float
    speeds: np.ndarray
    chosen: tuple[int, ...]
    executed: tuple[int, ...]
    interventions: tuple[Intervention, ...]
    safety_scores: np.ndarray | None
    rewards: tuple[float, ...]
    reward_terms: tuple[dict[str, float], ...]
    mission: dict[str, Any]
    crashed: tuple[str, ...]
    new_crashes: tuple[str, ...]


@dataclass(eq=False)
class Rollout:
    """A recorded episode. Vehicle arrays are indexed by slot, as in :class:`Scene`.

    :param scenario: "merge" or "exit"
    :param seed: the episode seed
    :param ids: vehicle ids per slot
    :param classes: vehicle class per slot ("av", "mission" or the HV's behaviour name)
    :param length: (n,) vehicle lengths [m]
    :param width: (n,) vehicle widths [m]
    :param agents: (N,) slots of the AVs
    :param road: lane geometry
    :param obstacles: (k, 4) static obstacles as x, y, length, width [m]
    :param policy_period: seconds between decisions [s]
    :param safety_threshold: TTC threshold of the mask that scored the actions [s], or None
    :param safety_horizon: its prediction horizon [s], or None
    :param distance: (n,) distance travelled by each vehicle [m]: the path length through its
        positions at the decision times, as :func:`mixedtraffic.metrics.run_episode` measures DT
    """

    scenario: str
    seed: int
    ids: tuple[str, ...]
    classes: tuple[str, ...]
    length: np.ndarray
    width: np.ndarray
    agents: np.ndarray
    road: RoadLayout | None
    obstacles: np.ndarray
    policy_period: float
    safety_threshold: float | None = None
    safety_horizon: float | None = None
    frames: list[Frame] = field(default_factory=list)
    steps: list[StepRecord] = field(default_factory=list)
    distance: np.ndarray | None = None

    @property
    def agent_ids(self) -> tuple[str, ...]:
        """Ids of the AVs, in agent order."""
        return tuple(self.ids[int(slot)] for slot in self.agents)

    @property
    def colours(self) -> np.ndarray:
        """(n, 3) uint8 display colour per vehicle (:data:`CLASS_COLOURS`)."""
        return np.array(
            [CLASS_COLOURS.get(c, CLASS_COLOURS["other"]) for c in self.classes], np.uint8
        )

    @property
    def mission(self) -> dict[str, Any]:
        """The final mission record (status, step, time)."""
        return (
            self.steps[-1].mission
            if self.steps
            else {"status": "pending", "step": None, "time": None}
        )

    def term_series(self, agent: int) -> dict[str, np.ndarray]:
        """Every reward term of one AV over the episode, one (steps,) array per term."""
        names: list[str] = []
        for record in self.steps:
            if record.reward_terms:
                names += [n for n in record.reward_terms[agent] if n not in names]
        return {
            name: np.array(
                [
                    r.reward_terms[agent].get(name, np.nan) if r.reward_terms else np.nan
                    for r in self.steps
                ]
            )
            for name in names
        }

    def metrics(self) -> dict[str, Any]:
        """Episode metrics: mission status, crash, distance travelled [m], AV return, interventions."""
        distance = self.distance if self.distance is not None else np.zeros(len(self.ids))
        returns = (
            np.sum([r.rewards for r in self.steps], axis=0)
            if self.steps
            else np.zeros(len(self.agents))
        )
        crashed = self.steps[-1].crashed if self.steps else ()
        return {
            "seed": self.seed,
            "mission": self.mission["status"],
            "mission_time_s": self.mission["time"],
            "crash": bool(crashed),
            "av_crash": any(c in self.agent_ids for c in crashed),
            "distance_m": float(np.mean(distance)),
            "av_return": float(np.mean(returns)),
            "interventions": sum(len(r.interventions) for r in self.steps),
            "steps": len(self.steps),
        }


# ---------------------------------------------------------------------- running


def vehicle_class(vehicle: Any, env: Any) -> str:
    """Class label of a highway-env vehicle: "av", "mission" or its behaviour's name."""
    if any(vehicle is av for av in getattr(env, "agents_vehicles", ())):
        return "av"
    if vehicle is getattr(env, "mission_vehicle", None):
        return "mission"
    name = getattr(getattr(vehicle, "behaviour", None), "name", "other")
    return name if name in CLASS_COLOURS else "other"


def _frame(env: Any, step: int) -> Frame:
    vehicles = env.road.vehicles
    return Frame(
        time=env.steps / env.config["simulation_frequency"],
        step=step,
        position=np.array([v.position for v in vehicles], dtype=float),
        velocity=np.array([v.velocity for v in vehicles], dtype=float),
        crashed=np.array([v.crashed for v in vehicles], dtype=bool),
    )


def _configured_mask(spec: Any) -> SafetyMask | None:
    """The env's own mask from its ``safety`` config (a SafetyMask, a dict of its parameters, None)."""
    if spec is None or isinstance(spec, SafetyMask):
        return spec
    return SafetyMask(**spec)


def run_rollout(
    env: gym.Env[Any, Any],
    policy: Any,
    seed: int,
    mask: SafetyMask | None = None,
    substeps: bool = True,
) -> Rollout:
    """Play one seeded episode and record it.

    :param env: a mixed-traffic env (``gym.make("mixedtraffic/merge-v0", ...)``), maybe wrapped
        in :class:`~mixedtraffic.safety_wrapper.SafeActions`
    :param policy: see :func:`as_policy`
    :param seed: episode seed
    :param mask: if given, unsafe actions are replaced (Algorithm 3, test rule) and the
        replacements recorded; without it the env's own mask (config ``safety``) only scores
    :param substeps: record every simulation frame, not only the decision frames
    """
    actor = as_policy(policy)
    unwrapped: Any = env.unwrapped
    check_observation(policy, unwrapped.config.get("observation"))
    observations, info = env.reset(seed=seed)
    vehicles = list(unwrapped.road.vehicles)
    own_mask = mask if mask is not None else _configured_mask(unwrapped.config.get("safety"))
    rollout = Rollout(
        scenario=str(unwrapped.config["scenario"]),
        seed=seed,
        ids=tuple(str(v.vid) for v in vehicles),
        classes=tuple(vehicle_class(v, unwrapped) for v in vehicles),
        length=np.array([v.LENGTH for v in vehicles], dtype=float),
        width=np.array([v.WIDTH for v in vehicles], dtype=float),
        agents=np.array([vehicles.index(v) for v in unwrapped.agents_vehicles], dtype=int),
        road=unwrapped.scene().road,
        obstacles=np.array(
            [[*o.position, o.LENGTH, o.WIDTH] for o in unwrapped.road.objects], dtype=float
        ).reshape(-1, 4),
        policy_period=1.0 / unwrapped.config["policy_frequency"],
        safety_threshold=None if own_mask is None else float(own_mask.threshold),
        safety_horizon=None if own_mask is None else float(own_mask.horizon),
    )
    step = 0
    rollout.frames.append(_frame(unwrapped, step))
    rollout.distance = np.zeros(len(vehicles))
    if substeps:  # highway-env calls this hook between the frames of one policy step
        unwrapped._automatic_rendering = lambda: rollout.frames.append(_frame(unwrapped, step))
    crashed_before: tuple[str, ...] = ()
    try:
        done = False
        while not done:
            scene = unwrapped.scene()
            assessment: SafetyAssessment | None = (
                mask.evaluate(scene) if mask is not None else unwrapped.safety_assessment()
            )
            masks = (
                assessment.mask if assessment is not None else np.ones((scene.agents.size, ACTIONS_COUNT), bool)
            )
            state = PolicyInput(
                scene, tuple(observations), masks, None if assessment is None else assessment.scores
            )
            chosen = tuple(int(a) for a in actor.act(state))
            executed: tuple[int, ...] = chosen
            interventions: tuple[Intervention, ...] = ()
            propose = getattr(actor, "propose", None)
            proposed = propose(state) if propose is not None and assessment is not None else None
            if proposed is not None and assessment is not None:  # the mask acted inside the policy
                scores = assessment.scores
                interventions = tuple(
                    Intervention(i, int(p), float(scores[i, p]), int(c), float(scores[i, c]))
                    for i, (p, c) in enumerate(zip(proposed, chosen, strict=True))
                    if p != c
                )
            if mask is not None and assessment is not None:
                replaced, replacements = apply_safety(chosen, assessment)
                executed = tuple(int(a) for a in replaced)
                interventions = interventions + replacements
            observations, _, terminated, truncated, info = env.step(executed)
            rollout.distance += np.hypot(*(unwrapped.scene().position - scene.position).T)
            if "executed_action" in info:  # a SafeActions wrapper replaced them
                executed = tuple(info["executed_action"])
                interventions = interventions + tuple(info["safety_interventions"])
            crashed = tuple(info["crashed"])
            rollout.steps.append(
                StepRecord(
                    step=step,
                    time=float(scene.time),
                    speeds=scene.speed[scene.agents].copy(),
                    chosen=chosen,
                    executed=executed,
                    interventions=interventions,
                    safety_scores=None if assessment is None else assessment.scores.copy(),
                    rewards=tuple(float(r) for r in info["agents_rewards"]),
                    reward_terms=tuple(dict(t) for t in info["reward_terms"]),
                    mission=dict(info["mission"]),
                    crashed=crashed,
                    new_crashes=tuple(c for c in crashed if c not in crashed_before),
                )
            )
            crashed_before = crashed
            step += 1
            rollout.frames.append(_frame(unwrapped, step))
            done = bool(terminated or truncated)
    finally:
        unwrapped.__dict__.pop("_automatic_rendering", None)
    return rollout
