"""The one rollout loop: play a seeded episode with a policy, and record it.

:func:`run_rollout` is what every consumer runs: :func:`~mixedtraffic.evaluation.metrics.evaluate`
(one :class:`~mixedtraffic.evaluation.records.EpisodeRecord` per rollout), the rerun recorder,
the widgets, the demo and the CLI. Its :class:`~mixedtraffic.evaluation.records.Rollout` keeps,
besides the env's own ``info``:

- the decision frames, or every simulation frame (15 per policy step by default) so that an
  animation or a rerun timeline moves smoothly between the 1 Hz decisions;
- per policy step: the actions chosen and executed, the safety mask's TTC scores per action at
  decision time, its interventions (original → replacement), the per-agent rewards and their
  decomposition (``info["reward_terms"]``), crashes and the mission status;
- each vehicle's distance travelled (DT): the path length through its positions at the decision
  times.

**The mask at test time** (Algorithm 3, :mod:`mixedtraffic.safety.selection`): with ``mask``
given (a :class:`~mixedtraffic.safety.SafetyMask`, or ``True`` for the env's own ``safety``
config) the policy reads the mask rows and scores in its
:class:`~mixedtraffic.policies.PolicyInput`; a learned policy that honours them selects among the
safe actions by Q itself (``select_action``), and the actions of any other policy are replaced
where unsafe (``replace_unsafe``). Without it the env's own mask, if configured, only scores.
The wrapper :class:`~mixedtraffic.safety.SafeActions` and ``SafeDQN``'s training apply the same
rules outside this loop.

The policy is anything :func:`mixedtraffic.policies.as_policy` accepts.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from mixedtraffic.actions import ACTIONS_COUNT
from mixedtraffic.env.config import safety_mask
from mixedtraffic.env.core import MixedTrafficEnv, multi_agent_env
from mixedtraffic.evaluation.records import CLASS_COLOURS, Frame, Rollout, StepRecord
from mixedtraffic.observations.registry import policy_observation
from mixedtraffic.policies.protocol import PolicyInput, as_policy
from mixedtraffic.safety.mask import SafetyAssessment, SafetyMask
from mixedtraffic.safety.selection import Intervention, replace_unsafe

__all__ = ["check_observation", "run_rollout", "vehicle_class"]


def check_observation(policy: Any, observation: Any) -> None:
    """Refuse an env whose observation type is not the one a learned policy reads.

    :raises ValueError: naming both types and the fix
    """
    needed = policy_observation(policy)
    given = observation.get("type") if isinstance(observation, dict) else type(observation).__name__
    if needed is not None and needed.get("type") != given:
        raise ValueError(
            f"the policy reads observation type {needed.get('type')!r} but the env gives "
            f"{given!r}; "
            "build the env with mixedtraffic.observations.env_config_for(policy, config)"
        )


# ---------------------------------------------------------------------- running


def vehicle_class(vehicle: Any, env: Any) -> str:
    """Class label of a highway-env vehicle: "av", "mission" or its behaviour's name."""
    if any(vehicle is av for av in getattr(env, "agents_vehicles", ())):
        return "av"
    if vehicle is getattr(env, "mission_vehicle", None):
        return "mission"
    name = getattr(getattr(vehicle, "behaviour", None), "name", "other")
    return name if name in CLASS_COLOURS else "other"


def _frame(env: MixedTrafficEnv, step: int) -> Frame:
    vehicles = env.road.vehicles
    return Frame(
        time=env.steps / env.config["simulation_frequency"],
        step=step,
        position=np.array([v.position for v in vehicles], dtype=float),
        velocity=np.array([v.velocity for v in vehicles], dtype=float),
        crashed=np.array([v.crashed for v in vehicles], dtype=bool),
        speed=np.array([v.speed for v in vehicles], dtype=float),
    )


def run_rollout(
    env: gym.Env[Any, Any],
    policy: Any,
    seed: int,
    mask: SafetyMask | bool | None = None,
    substeps: bool = True,
) -> Rollout:
    """Play one seeded episode and record it.

    :param env: a mixed-traffic env (``gym.make("mixedtraffic/merge-v0", ...)``), maybe wrapped
        in :class:`~mixedtraffic.safety.wrapper.SafeActions`
    :param policy: see :func:`~mixedtraffic.policies.as_policy`
    :param seed: episode seed
    :param mask: the safety mask to apply (Algorithm 3, test rule), its interventions recorded:
        a SafetyMask, or True for the env's own (config ``safety``; none if it has none). None or
        False: no mask is applied, and the env's own mask, if any, only scores
    :param substeps: record every simulation frame, not only the decision frames
    :raises ValueError: if a learned policy reads another observation than the env gives
    """
    actor = as_policy(policy)
    unwrapped = multi_agent_env(env)
    check_observation(policy, unwrapped.config.get("observation"))
    reset = getattr(actor, "reset", None)
    if callable(reset):
        reset()
    observations, info = env.reset(seed=seed)
    env_mask = safety_mask(unwrapped.config)  # the env's own, with its target speeds
    applied = isinstance(mask, SafetyMask) or (mask is True and env_mask is not None)
    rollout = _new_rollout(unwrapped, seed, mask if isinstance(mask, SafetyMask) else env_mask)
    step = 0
    rollout.frames.append(_frame(unwrapped, step))
    if substeps:  # highway-env calls this hook between the frames of one policy step
        unwrapped._automatic_rendering = lambda: rollout.frames.append(_frame(unwrapped, step))
    crashed_before: tuple[str, ...] = ()
    try:
        done = False
        while not done:
            scene = unwrapped.scene()
            assessment: SafetyAssessment | None = (
                mask.evaluate(scene)
                if isinstance(mask, SafetyMask)
                else unwrapped.safety_assessment()
            )
            chosen, executed, interventions = _decide(
                actor, scene, tuple(observations), assessment if applied else None
            )
            observations, _, terminated, truncated, info = env.step(executed)
            after = unwrapped.scene()
            if after.ids != scene.ids:
                raise RuntimeError(
                    "vehicles appeared or left during an episode; cannot track distances"
                )
            assert rollout.distance is not None
            rollout.distance += np.hypot(*(after.position - scene.position).T)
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
                    no_safe_action=()
                    if assessment is None
                    else tuple(int(i) for i in np.flatnonzero(assessment.all_unsafe)),
                    agents_crashed=tuple(bool(c) for c in info["agents_crashed"]),
                )
            )
            crashed_before = crashed
            step += 1
            rollout.frames.append(_frame(unwrapped, step))
            done = bool(terminated or truncated)
    finally:
        unwrapped.__dict__.pop("_automatic_rendering", None)
    return rollout


def _new_rollout(unwrapped: MixedTrafficEnv, seed: int, shown: SafetyMask | None) -> Rollout:
    """An empty record of the episode the env was just reset to (``shown``: the mask that
    scores)."""
    vehicles = list(unwrapped.road.vehicles)
    return Rollout(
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
        safety_threshold=None if shown is None else float(shown.threshold),
        safety_horizon=None if shown is None else float(shown.horizon),
        distance=np.zeros(len(vehicles)),
    )


def _decide(
    actor: Any,
    scene: Any,
    observations: tuple[np.ndarray, ...],
    assessment: SafetyAssessment | None,
) -> tuple[tuple[int, ...], tuple[int, ...], tuple[Intervention, ...]]:
    """One decision: (chosen, executed, interventions), the mask applied when ``assessment`` is
    given.

    A policy that honours the mask reads its rows and scores and picks among the safe actions;
    the interventions are then the actions it gave up (its ``propose``). Any other policy's
    unsafe actions are replaced (:func:`~mixedtraffic.safety.selection.replace_unsafe`).
    """
    if assessment is None:
        state = PolicyInput(scene, observations, np.ones((scene.agents.size, ACTIONS_COUNT), bool))
        chosen = tuple(int(a) for a in actor.act(state))
        return chosen, chosen, ()
    state = PolicyInput(scene, observations, assessment.mask, assessment.scores)
    chosen = tuple(int(a) for a in actor.act(state))
    if not getattr(actor, "honours_mask", False):
        replaced, replacements = replace_unsafe(chosen, assessment)
        return chosen, tuple(int(a) for a in replaced), replacements
    propose = getattr(actor, "propose", None)
    proposed = propose(state) if callable(propose) else None
    scores = assessment.scores
    gave_up = tuple(
        Intervention(i, int(p), float(scores[i, p]), int(c), float(scores[i, c]))
        for i, (p, c) in enumerate(zip(proposed or chosen, chosen, strict=True))
        if p != c
    )
    return chosen, chosen, gave_up
