"""The mixed-traffic environment, paper §1-§2: N AVs, M HVs and one mission HV on highway-env.

``MixedTrafficEnv`` is a highway-env :class:`~highway_env.envs.common.abstract.AbstractEnv`
whose scenario (merge or exit) builds the road and the traffic. Unlike highway-env's own envs,
which score only the first controlled vehicle, every per-agent quantity is computed here for
each AV:

- action: a tuple of N meta-actions (0 LANE_LEFT, 1 IDLE, 2 LANE_RIGHT, 3 FASTER, 4 SLOWER);
- observation: a tuple of N per-AV observations (see :mod:`mixedtraffic.observations`);
- with ``av_actions="longitudinal"`` LANE_LEFT and LANE_RIGHT act as IDLE: the step simulates,
  rewards and reports (``info["action"]``) the executed IDLE, and the scene marks no lane change
  as possible for the AVs (``can_change_left`` / ``can_change_right`` False), so the safety mask
  predicts them as IDLE too; the action space stays ``Discrete(5)`` per AV;
- ``info["agents_rewards"]``: the N rewards ``reward(ctx, i)``; the scalar reward returned by
  ``step`` is their mean;
- ``info["agents_terminated"]``, ``info["agents_crashed"]``, ``info["crashed"]`` (ids of every
  crashed vehicle), ``info["mission"]`` (status and the step it changed).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.action import MultiAgentAction

from mixedtraffic.actions import ACTIONS, IDLE, LANE_CHANGES
from mixedtraffic.env.config import (
    default_config,
    mission_behaviour,
    ramp_lengths,
    safety_from_config,
    validate,
)
from mixedtraffic.gym_ids import SCENARIO_IDS
from mixedtraffic.observations.registry import ObservationModel, observation_from_config
from mixedtraffic.rewards.svo import RewardContext, default_reward
from mixedtraffic.safety.mask import SafetyAssessment, SafetyMask
from mixedtraffic.scene import AV, HV, MISSION, RoadLayout, Scene
from mixedtraffic.sim.fast_road import FAST_CLASSES, reachable_side_lanes
from mixedtraffic.traffic.behaviours import (
    HumanDriver,
    resolve_behaviour,
    sample_behaviours,
)
from mixedtraffic.traffic.scenarios import (
    PLAIN_CLASSES,
    MissionDriver,
    MissionStatus,
    Scenario,
    scenario_from_name,
)

__all__ = ["ACTIONS", "SCENARIO_IDS", "MixedTrafficEnv", "av_crashed", "multi_agent_env"]


def av_crashed(info: Mapping[str, Any]) -> bool:
    """Whether an AV has crashed so far in the episode: the one AV-crash predicate, read from
    ``info["agents_crashed"]`` (the AVs' crash flags, which stay set once raised)."""
    return any(info["agents_crashed"])

class _ObservationAdapter:
    """Presents our observation model where highway-env expects an ObservationType."""

    def __init__(self, env: MixedTrafficEnv, model: ObservationModel) -> None:
        self.env, self.model = env, model

    def space(self) -> spaces.Tuple:
        return spaces.Tuple(
            [self.model.space() for _ in range(self.env.config["controlled_vehicles"])]
        )

    def observe(self) -> tuple[np.ndarray, ...]:
        return tuple(self.model.observe(self.env.scene()))


class MixedTrafficEnv(AbstractEnv):
    """N AVs help (or hinder) a human driver's merge or exit among M other HVs.

    :param scenario: "merge" or "exit"
    :param config: overrides of :meth:`default_config`; nested dicts are merged, unknown keys
        raise ValueError
    :param render_mode: None, "rgb_array" or "human"
    """

    config: dict[str, Any]

    def __init__(
        self,
        scenario: str = "merge",
        config: dict[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        self._mission_status: MissionStatus = "pending"
        self._mission_step: int | None = None
        self._mission_time: float | None = None
        self.agents_vehicles: list[Any] = []
        self.mission_vehicle: MissionDriver | None = None
        self._scene_cache: Scene | None = None
        self._crash_step: dict[str, int] = {}
        self._policy_steps = 0
        self._last_rewards: tuple[float, ...] = ()
        if config is not None and not isinstance(config, dict):
            raise TypeError(f"config={config!r} must be a dict of config keys or None")
        super().__init__(config={"scenario": scenario, **(config or {})}, render_mode=render_mode)

    # ------------------------------------------------------------------ configuration

    @classmethod
    def default_config(cls) -> dict[str, Any]:
        return default_config()

    def configure(self, config: dict[str, Any] | None) -> None:
        """Merge ``config`` into the current configuration, after validating it."""
        if config is None:
            return
        if not isinstance(config, dict):
            raise TypeError(f"config={config!r} must be a dict of config keys or None")
        if not config:
            return
        allowed = self.default_config()
        unknown = sorted(set(config) - set(allowed))
        if unknown:
            raise ValueError(f"unknown config keys {unknown}; allowed keys: {sorted(allowed)}")
        merged = copy.copy(self.config)
        for key, value in config.items():
            current = merged.get(key)
            if (
                isinstance(value, dict)
                and isinstance(current, dict)
                and value.get("type", current.get("type")) == current.get("type")
            ):
                merged[key] = {**current, **value}  # same type: merge, do not replace
            else:
                merged[key] = value
        if merged["offscreen_rendering"] is None:
            merged["offscreen_rendering"] = self.render_mode != "human"
        validate(merged)
        self.config = merged

    # ------------------------------------------------------------------ spaces

    def define_spaces(self) -> None:
        self._observation_model = observation_from_config(self.config["observation"])
        self.observation_type = _ObservationAdapter(self, self._observation_model)
        self.action_type = MultiAgentAction(
            self,
            {"type": "DiscreteMetaAction", "target_speeds": list(self.config["av_target_speeds"])},
        )
        self.observation_space = self.observation_type.space()
        self.action_space = spaces.Tuple(
            [spaces.Discrete(len(ACTIONS)) for _ in range(self.config["controlled_vehicles"])]
        )

    # ------------------------------------------------------------------ episode

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[tuple[np.ndarray, ...], dict[str, Any]]:
        gym.Env.reset(self, seed=seed)
        if options:
            unknown = sorted(set(options) - {"config"})
            if unknown:
                raise ValueError(f"unknown reset options {unknown}; allowed: ['config']")
            self.configure(options.get("config"))
        self.update_metadata()
        self.time = self.steps = 0
        self._policy_steps = 0
        self.done = False
        self._reset()
        self.define_spaces()
        scene = self.scene()
        self._observation_model.reset(scene)
        obs = tuple(self._observation_model.observe(scene))
        info = self._info(obs, action=None)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def _reset(self) -> None:
        config = self.config
        # the exact fast subclasses, or highway-env's own paths
        classes = FAST_CLASSES if config["fast"] else PLAIN_CLASSES
        self.scenario: Scenario = scenario_from_name(
            config["scenario"],
            config["lanes_count"],
            config["speed_limit"],
            classes,
            mission_behaviour=mission_behaviour(config),
            ramp_lengths=ramp_lengths(config),
            exit_length=float(config["exit_length"]),
        )
        self.reward_function = (
            config["reward"] if config["reward"] is not None else default_reward()
        )
        self.scenario.check_capacity(config)  # the worst draw of any seed, before this seed's
        self.road = self.scenario.make_road(self)
        behaviours = sample_behaviours(
            resolve_behaviour(config["behaviour"]), config["humans_count"], self.np_random
        )
        avs, humans, mission = self.scenario.make_vehicles(self, behaviours)
        for i, av in enumerate(avs):
            av.vid = f"av_{i}"
        for i, human in enumerate(humans):
            human.vid = f"hv_{i}"
            human.GAP_CHECK = 1.0 if config["hv_gap_check"] else 0.0
        mission.vid = "mission"
        mission.lane_end = config["mission_lane_end"]  # sets its own GAP_CHECK: a waiting driver's
        self.controlled_vehicles = list(avs)
        self.agents_vehicles = list(avs)
        self.mission_vehicle = mission
        self._mission_status, self._mission_step, self._mission_time = "pending", None, None
        self._crash_step = {}
        self._scene_cache = None
        self._last_rewards = (0.0,) * len(avs)
        self._last_terms: tuple[dict[str, float], ...] = ()
        self._safety: SafetyMask | None = safety_from_config(config)
        self._safety_cache: SafetyAssessment | None = None
        self._layout = self._road_layout()

    def _road_layout(self) -> RoadLayout:
        centrelines, widths, slots = [], [], []
        for _from, to_dict in self.road.network.graph.items():
            for _to, lanes in to_dict.items():
                for _id, lane in enumerate(lanes):
                    s = np.linspace(0.0, lane.length, max(2, int(lane.length // 10) + 1))
                    centrelines.append(np.array([lane.position(si, 0.0) for si in s]))
                    widths.append(float(lane.width_at(0.0)))
                    slots.append(self.scenario.lane_slot((_from, _to, _id)))
        return RoadLayout(
            tuple(centrelines), tuple(widths), tuple(slots), self.config["lanes_count"]
        )

    def step(
        self, action: Any
    ) -> tuple[tuple[np.ndarray, ...], float, bool, bool, dict[str, Any]]:
        if self.road is None or not self.controlled_vehicles:
            raise RuntimeError("call reset() before step()")
        actions = self._executed(self._check_action(action))
        self.time += 1 / self.config["policy_frequency"]
        self._policy_steps += 1
        previous_scene = self.scene()
        self._simulate(actions)
        self._update_events()
        self._scene_cache = None
        scene = self.scene()
        obs = tuple(self._observation_model.observe(scene))
        ctx = RewardContext(
            scene=scene,
            actions=np.asarray(actions, dtype=int),
            mission_accomplished_at=self._mission_time
            if self._mission_status == "accomplished"
            else None,
            new_crashes=scene.crashed & ~previous_scene.crashed,
            dt=1 / self.config["policy_frequency"],
            previous_scene=previous_scene,
        )
        self._last_rewards = tuple(self._reward(ctx, i) for i in range(len(actions)))
        decompose = getattr(self.reward_function, "decompose", None)
        self._last_terms = (
            tuple(decompose(ctx, i) for i in range(len(actions))) if decompose is not None else ()
        )
        self._safety_cache = None
        terminated = self._is_terminated()
        truncated = self._is_truncated()
        if (terminated or truncated) and self._mission_status == "pending":
            self._set_mission("failed")
        info = self._info(obs, action=actions)
        if self.render_mode == "human":
            self.render()
        return obs, float(np.mean(self._last_rewards)), terminated, truncated, info

    def _check_action(self, action: Any) -> tuple[int, ...]:
        n = self.config["controlled_vehicles"]
        if isinstance(action, int | np.integer) and n == 1:
            action = (action,)
        try:
            values = tuple(action)
        except TypeError:
            raise ValueError(
                f"action={action!r} must be a tuple of {n} meta-actions in 0..{len(ACTIONS) - 1}"
            ) from None
        if len(values) != n:
            raise ValueError(
                f"action={action!r} has {len(values)} entries; expected {n} (one per AV)"
            )
        checked = []
        for i, value in enumerate(values):
            if (
                isinstance(value, bool)
                or not isinstance(value, int | np.integer)
                or not 0 <= value < len(ACTIONS)
            ):
                raise ValueError(
                    f"action[{i}]={value!r} must be an integer in 0..{len(ACTIONS) - 1} {ACTIONS}"
                )
            checked.append(int(value))
        return tuple(checked)

    def _reward(self, ctx: RewardContext, agent: int) -> float:
        """AV ``agent``'s reward, checked: a reward must return a finite real number."""
        value = self.reward_function(ctx, agent)
        number = (
            np.asarray(value) if isinstance(value, np.ndarray | np.generic | int | float) else None
        )
        if (
            number is None
            or isinstance(value, bool)
            or number.shape != ()
            or number.dtype.kind not in "iuf"
        ):
            raise TypeError(
                f"the reward returned {value!r} for agent {agent}; it must return a finite number"
            )
        if not np.isfinite(number):
            raise ValueError(
                f"the reward returned {value!r} for agent {agent}; it must return a finite number"
            )
        return float(number)

    def _executed(self, actions: tuple[int, ...]) -> tuple[int, ...]:
        """The actions the AVs execute: with ``av_actions="longitudinal"`` a lane change is IDLE."""
        if self.config["av_actions"] == "all":
            return actions
        return tuple(IDLE if a in LANE_CHANGES else a for a in actions)

    def _update_events(self) -> None:
        for vehicle in self.road.vehicles:
            if vehicle.crashed and vehicle.vid not in self._crash_step:
                self._crash_step[vehicle.vid] = self._policy_steps
        if self._mission_status == "pending" and self.mission_vehicle is not None:
            status = self.scenario.mission_status(self.mission_vehicle)
            if status != "pending":
                self._set_mission(status)

    def _set_mission(self, status: MissionStatus) -> None:
        self._mission_status, self._mission_step, self._mission_time = (
            status,
            self._policy_steps,
            float(self.time),
        )

    def _is_terminated(self) -> bool:
        rule = self.config["terminate_on"]
        if rule == "av_crash":
            return any(v.crashed for v in self.agents_vehicles)
        if rule == "any_crash":
            return any(v.crashed for v in self.road.vehicles)
        return False

    def _is_truncated(self) -> bool:
        return bool(self.time >= self.config["duration"])

    def _info(self, obs: Any, action: Any = None) -> dict[str, Any]:
        crashed_avs = tuple(bool(v.crashed) for v in self.agents_vehicles)
        terminated = self._is_terminated()
        return {
            "agents_rewards": self._last_rewards,
            "agents_terminated": tuple(c or terminated for c in crashed_avs),
            "agents_crashed": crashed_avs,
            "crashed": tuple(
                sorted(self._crash_step, key=lambda vid: (self._crash_step[vid], vid))
            ),
            "mission": {
                "status": self._mission_status,
                "step": self._mission_step,
                "time": self._mission_time,
            },
            "speeds": tuple(float(v.speed) for v in self.agents_vehicles),
            "action": action,
            "reward_terms": self._last_terms,
            "safety": self._safety_info(),
        }

    # ------------------------------------------------------------------ safety (paper §7)

    def safety_assessment(self) -> SafetyAssessment | None:
        """The safety mask's scores and mask for the current scene (None if disabled)."""
        if self._safety is None:
            return None
        if self._safety_cache is None:
            self._safety_cache = self._safety.evaluate(self.scene())
        return self._safety_cache

    def action_masks(self) -> np.ndarray:
        """(N, 5) bool, True = safe (sb3-contrib's convention); all True without a mask."""
        assessment = self.safety_assessment()
        if assessment is None:
            return np.ones((len(self.agents_vehicles), len(ACTIONS)), dtype=bool)
        return assessment.mask

    def _safety_info(self) -> dict[str, np.ndarray] | None:
        assessment = self.safety_assessment()
        if assessment is None:
            return None
        return {"scores": assessment.scores, "mask": assessment.mask}

    # ------------------------------------------------------------------ snapshot

    def scene(self) -> Scene:
        """The current traffic as arrays (cached until the next step)."""
        if self._scene_cache is not None:
            return self._scene_cache
        vehicles = self.road.vehicles
        network = self.road.network
        restricted: set[tuple[str, str, int]] = getattr(self.road, "restricted_lanes", set())
        slot = self.scenario.lane_slot
        sides = reachable_side_lanes(self.road, restricted) if self.config["fast"] else None
        agents = {id(v) for v in self.agents_vehicles}
        kind: list[int] = []
        left: Any = []
        right: Any = []
        for v in vehicles:
            kind.append(AV if id(v) in agents else MISSION if v is self.mission_vehicle else HV)
            if sides is not None:
                continue
            lane_index = v.lane_index
            lanes = network.graph[lane_index[0]][lane_index[1]]
            can_left = can_right = False
            if lane_index[2] > 0:
                can_left = lanes[lane_index[2] - 1].is_reachable_from(v.position)
            if lane_index[2] + 1 < len(lanes):
                target = (lane_index[0], lane_index[1], lane_index[2] + 1)
                can_right = target not in restricted and lanes[lane_index[2] + 1].is_reachable_from(
                    v.position
                )
            left.append(can_left)
            right.append(can_right)
        if sides is not None:
            left, right = sides
        left, right = np.array(left, dtype=bool), np.array(right, dtype=bool)
        if self.config["av_actions"] == "longitudinal":  # the AVs never change lane
            is_av = np.array(kind, dtype=np.int8) == AV
            left, right = left & ~is_av, right & ~is_av
        index = {id(v): i for i, v in enumerate(vehicles)}
        heading = np.array([v.heading for v in vehicles], dtype=float)
        speed = np.array([v.speed for v in vehicles], dtype=float)
        # v.velocity (speed * [cos, sin] of the heading, elementwise), for all vehicles at once
        velocity = np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=-1).reshape(
            -1, 2
        )
        self._scene_cache = Scene(
            position=np.array([v.position for v in vehicles], dtype=float),
            velocity=velocity,
            heading=heading,
            speed=speed,
            length=np.array([v.LENGTH for v in vehicles], dtype=float),
            width=np.array([v.WIDTH for v in vehicles], dtype=float),
            kind=np.array(kind, dtype=np.int8),
            crashed=np.array([v.crashed for v in vehicles], dtype=bool),
            lane=np.array([slot(v.lane_index) for v in vehicles], dtype=int),
            target_lane=np.array([slot(v.target_lane_index) for v in vehicles], dtype=int),
            target_speed=np.array([v.target_speed for v in vehicles], dtype=float),
            agents=np.array([index[id(v)] for v in self.agents_vehicles], dtype=int),
            ids=tuple(v.vid for v in vehicles),
            can_change_left=left,
            can_change_right=right,
            time=float(self.time),
            road=self._layout,
            mission_status=self._mission_status,
            mission_behaviour=getattr(self.mission_vehicle, "behaviour", None),
        )
        return self._scene_cache

    @property
    def humans(self) -> list[HumanDriver]:
        """The HVs, the mission HV included."""
        return [v for v in self.road.vehicles if isinstance(v, HumanDriver)]


def multi_agent_env(env: gym.Env[Any, Any]) -> MixedTrafficEnv:
    """The :class:`MixedTrafficEnv` behind gymnasium's wrappers (``gym.make`` adds a few).

    :raises TypeError: if ``env`` does not wrap a mixed-traffic env (naming what it wraps)
    """
    unwrapped = env.unwrapped
    if not isinstance(unwrapped, MixedTrafficEnv):
        raise TypeError(
            f"env={env!r} must wrap a MixedTrafficEnv (gym.make('mixedtraffic/merge-v0'), ...); "
            f"it wraps a {type(unwrapped).__name__}"
        )
    return unwrapped
