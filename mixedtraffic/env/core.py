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
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from highway_env.envs.common.abstract import AbstractEnv
from highway_env.envs.common.action import MultiAgentAction

from mixedtraffic.actions import ACTIONS, DEFAULT_TARGET_SPEEDS, IDLE, LANE_CHANGES
from mixedtraffic.observations.registry import ObservationModel, observation_from_config
from mixedtraffic.registry import SCENARIO_IDS
from mixedtraffic.rewards.svo import RewardContext, default_reward
from mixedtraffic.safety.mask import SafetyAssessment, SafetyMask
from mixedtraffic.scene import AV, HV, MISSION, RoadLayout, Scene
from mixedtraffic.traffic.behaviours import (
    DriverBehaviour,
    HumanDriver,
    resolve_behaviour,
    sample_behaviours,
)
from mixedtraffic.traffic.road import NEIGHBOUR_SEARCHES
from mixedtraffic.traffic.scenarios import (
    MissionDriver,
    MissionStatus,
    Scenario,
    scenario_from_name,
)
from mixedtraffic.validation import increasing_speeds, is_finite_number

__all__ = ["ACTIONS", "AV_ACTIONS", "SCENARIO_IDS", "MixedTrafficEnv", "SPAWNS", "TERMINATE_ON", "paper_setup"]

TERMINATE_ON = ("av_crash", "any_crash", "never")
AV_ACTIONS = ("all", "longitudinal")
SPAWNS = ("interleaved", "avs_ahead")

_RENDER_KEYS = (
    "screen_width",
    "screen_height",
    "centering_position",
    "scaling",
    "show_trajectories",
    "render_agent",
    "offscreen_rendering",
    "manual_control",
    "real_time_rendering",
)


class _ObservationAdapter:
    """Presents our observation model where highway-env expects an ObservationType."""

    def __init__(self, env: MixedTrafficEnv, model: ObservationModel) -> None:
        self.env, self.model = env, model

    def space(self) -> spaces.Tuple:
        return spaces.Tuple([self.model.space() for _ in range(self.env.config["controlled_vehicles"])])

    def observe(self) -> tuple[np.ndarray, ...]:
        return tuple(self.model.observe(self.env.scene()))


# upper bounds of the config, so that a typo cannot hang or exhaust memory
MAX_AVS = 64
MAX_HUMANS = 500
MAX_SIMULATION_FREQUENCY = 1000  # [Hz]
MAX_SPEED = 100.0  # [m/s]
MAX_SPAWN_SPACING = 1000.0  # [m]
MAX_DURATION = 3600.0  # [s]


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
        base = AbstractEnv.default_config()
        config: dict[str, Any] = {key: base[key] for key in _RENDER_KEYS}
        config.update(
            {
                "scenario": "merge",  # "merge" | "exit" (set by the gymnasium id)
                "controlled_vehicles": 4,  # number of AVs N
                "humans_count": 18,  # number of HVs M, the mission HV included
                "behaviour": "mixed",  # preset name | "mixed" | DriverBehaviour | graded level
                # the mission HV's own driver: a preset name | DriverBehaviour | graded level, or
                # "traffic" (drawn like every other HV's behaviour)
                "mission_behaviour": "moderate",
                "lanes_count": 2,  # highway lanes: 2..6 (1 also allowed in merge)
                "human_lane_changes": True,  # False: MOBIL off for every HV but the mission HV
                # "all" | "longitudinal": LANE_LEFT / LANE_RIGHT act as IDLE (still Discrete(5))
                "av_actions": "all",
                # "interleaved": AVs among HVs around the mission HV | "avs_ahead": AVs in front,
                # av_spacing apart, every other HV behind them (the paper authors' set-up)
                "spawn": "interleaved",
                "av_spacing": 30.0,  # [m] AV centre-to-centre distance with spawn="avs_ahead"
                # [m] merge only: straight ramp, converging section, merge lane (node b at 480 m)
                "ramp_lengths": [200.0, 80.0, 150.0],
                "exit_length": 100.0,  # [m] exit only: exit lane (node 1 at 500 m)
                "speed_limit": 30.0,  # [m/s] every lane, ramp included
                "av_target_speeds": list(DEFAULT_TARGET_SPEEDS),  # [m/s] FASTER/SLOWER set-points
                "initial_speed": 25.0,  # [m/s] mean initial highway speed
                "spawn_spacing": 25.0,  # [m] mean centre-to-centre distance at spawn
                "duration": 20,  # [s] episode length (truncation)
                "simulation_frequency": 15,  # [Hz]
                "policy_frequency": 1,  # [Hz]
                "terminate_on": "av_crash",  # "av_crash" | "any_crash" | "never"
                "observation": {"type": "kinematics", "vehicles_count": 10, "perception_range": 100.0},
                "reward": None,  # None = rewards.default_reward(); any callable(ctx, agent)
                "safety": {"threshold": 1.5, "horizon": 3.0},  # SafetyMask params | SafetyMask | None
                "screen_width": 900,  # [px]
                "screen_height": 200,  # [px]
                "centering_position": [0.3, 0.5],
                "scaling": 4.0,
                "fast": True,  # compiled speed-ups of the frame loop, see mixedtraffic.sim
                # "lane_line": leaders and followers are found across lane segments (traffic/road.py);
                # "segment": highway-env's own search, blind past a segment's end
                "neighbour_search": "lane_line",
            }
        )
        return config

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
        self._validate(merged)
        self.config = merged

    def _validate(self, config: dict[str, Any]) -> None:
        scenario = config["scenario"]
        if scenario not in ("merge", "exit"):
            raise ValueError(f"scenario={scenario!r} is unknown; choose one of ['exit', 'merge']")

        def integer(key: str, low: int, high: int | None = None) -> None:
            value = config[key]
            if isinstance(value, bool) or not isinstance(value, int | np.integer):
                raise ValueError(f"{key}={value!r} must be an integer")
            if value < low or (high is not None and value > high):
                allowed = f">= {low}" if high is None else f"in [{low}, {high}]"
                raise ValueError(f"{key}={value!r} must be {allowed}")

        def boolean(key: str) -> None:
            if not isinstance(config[key], bool):
                raise ValueError(f"{key}={config[key]!r} must be True or False")

        def bounded(key: str, low: float, high: float, allowed: str) -> None:
            value = config[key]
            if not is_finite_number(value) or not low <= value <= high:
                raise ValueError(f"{key}={value!r} {allowed}")

        def positive(key: str, high: float, unit: str) -> None:
            value = config[key]
            bounded(key, 0.0, high, f"must be a positive number <= {high:g} [{unit}]")
            if not value > 0:
                raise ValueError(f"{key}={value!r} must be a positive number <= {high:g} [{unit}]")

        # upper bounds keep memory and time finite (environment.md, "Configuration and defaults")
        integer("controlled_vehicles", 1, MAX_AVS)
        integer("humans_count", 1, MAX_HUMANS)
        if scenario == "merge":
            integer("lanes_count", 1, 6)
        else:
            value = config["lanes_count"]
            if isinstance(value, int | np.integer) and not isinstance(value, bool) and value == 1:
                raise ValueError(
                    "lanes_count=1 must be in [2, 6] in exit (the mission HV must cross a lane); "
                    "1 is allowed in merge only"
                )
            integer("lanes_count", 2, 6)
        integer("simulation_frequency", 1, MAX_SIMULATION_FREQUENCY)
        integer("policy_frequency", 1, MAX_SIMULATION_FREQUENCY)
        positive("speed_limit", MAX_SPEED, "m/s")
        positive("initial_speed", MAX_SPEED, "m/s")
        positive("spawn_spacing", MAX_SPAWN_SPACING, "m")
        positive("duration", MAX_DURATION, "s")
        if config["simulation_frequency"] % config["policy_frequency"]:
            raise ValueError(
                f"simulation_frequency={config['simulation_frequency']} must be a multiple of "
                f"policy_frequency={config['policy_frequency']}"
            )
        if config["spawn_spacing"] < 12:
            raise ValueError(f"spawn_spacing={config['spawn_spacing']!r} must be >= 12 m")
        boolean("human_lane_changes")
        for key, choices in (("av_actions", AV_ACTIONS), ("spawn", SPAWNS)):
            if not isinstance(config[key], str) or config[key] not in choices:
                raise ValueError(f"{key}={config[key]!r} is unknown; choose one of {list(choices)}")
        bounded("av_spacing", 12, np.inf, "must be a number >= 12 [m] (centre to centre)")
        self._ramp_lengths(config)
        bounded("exit_length", 10, 500, "must be a number in [10, 500] [m]")
        increasing_speeds("av_target_speeds", config["av_target_speeds"], 0.0, MAX_SPEED)
        if config["terminate_on"] not in TERMINATE_ON:
            raise ValueError(
                f"terminate_on={config['terminate_on']!r} is unknown; choose one of {list(TERMINATE_ON)}"
            )
        resolve_behaviour(config["behaviour"])
        self._mission_behaviour(config)
        if config["neighbour_search"] not in NEIGHBOUR_SEARCHES:
            raise ValueError(
                f"neighbour_search={config['neighbour_search']!r} is unknown; choose one of "
                f"{list(NEIGHBOUR_SEARCHES)}"
            )
        boolean("fast")
        try:
            observation_from_config(config["observation"])
        except ValueError as error:
            message = str(error)
            raise ValueError(message if message.startswith("observation") else f"observation.{message}") from None
        reward = config["reward"]
        if reward is not None and not callable(reward):
            raise ValueError(f"reward={reward!r} must be a callable reward(ctx, agent) or None")
        self._safety_from_config(config)

    @staticmethod
    def _ramp_lengths(config: dict[str, Any]) -> tuple[float, float, float]:
        """``ramp_lengths`` as three floats [m], validated (straight ramp, converging, merge lane)."""
        spec = config["ramp_lengths"]
        message = (
            f"ramp_lengths={spec!r} must list three lengths [m]: the straight ramp (>= 40, the "
            "mission HV starts half-way along it), the converging section (> 0) and the merge lane "
            "(>= 10, <= 500), with ramp + converging <= 480 (node b is at 480 m)"
        )
        try:
            values = np.asarray(spec, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(message) from None
        if isinstance(spec, str | bytes) or values.shape != (3,) or not np.all(np.isfinite(values)):
            raise ValueError(message)
        ramp, converging, merge = (float(v) for v in values)
        if ramp < 40 or converging <= 0 or not 10 <= merge <= 500 or ramp + converging > 480:
            raise ValueError(message)
        return ramp, converging, merge

    @staticmethod
    def _mission_behaviour(config: dict[str, Any]) -> DriverBehaviour | None:
        """The mission HV's behaviour, or None when it is drawn like every other HV's."""
        spec = config["mission_behaviour"]
        if isinstance(spec, str) and spec == "traffic":
            return None
        if isinstance(spec, str) and spec == "mixed":
            raise ValueError(
                "mission_behaviour='mixed' is not a driver; use 'traffic' to draw the mission "
                "driver like every other HV, or a preset name, a DriverBehaviour or a graded level"
            )
        try:
            behaviour = resolve_behaviour(spec)
        except ValueError as error:
            raise ValueError(f"mission_behaviour: {error} (or 'traffic')") from None
        assert isinstance(behaviour, DriverBehaviour)
        return behaviour

    @staticmethod
    def _safety_from_config(config: dict[str, Any]) -> SafetyMask | None:
        spec = config["safety"]
        speeds = tuple(float(v) for v in config["av_target_speeds"])
        if isinstance(spec, SafetyMask) and tuple(spec.target_speeds) != speeds:
            raise ValueError(
                f"safety.target_speeds={spec.target_speeds!r} must equal av_target_speeds={speeds!r}"
                " (the mask predicts the AVs' FASTER and SLOWER with them)"
            )
        if spec is None or isinstance(spec, SafetyMask):
            return spec
        if not isinstance(spec, dict):
            raise ValueError(f"safety={spec!r} must be a dict of SafetyMask parameters, a SafetyMask or None")
        allowed = {f for f in SafetyMask.__dataclass_fields__ if f != "target_speeds"}
        unknown = sorted(set(spec) - allowed)
        if unknown:
            raise ValueError(f"safety got unknown keys {unknown}; allowed: {sorted(allowed)}")
        try:
            return SafetyMask(**spec, target_speeds=speeds)
        except ValueError as error:
            raise ValueError(f"safety.{error}") from None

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
        from mixedtraffic.sim.road import FAST_CLASSES  # exact fast subclasses
        from mixedtraffic.traffic.scenarios import PLAIN_CLASSES  # highway-env's own paths

        classes = FAST_CLASSES if config["fast"] else PLAIN_CLASSES
        self.scenario: Scenario = scenario_from_name(
            config["scenario"],
            config["lanes_count"],
            config["speed_limit"],
            classes,
            mission_behaviour=self._mission_behaviour(config),
            ramp_lengths=self._ramp_lengths(config),
            exit_length=float(config["exit_length"]),
        )
        self.reward_function = config["reward"] if config["reward"] is not None else default_reward()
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
        mission.vid = "mission"
        self.controlled_vehicles = list(avs)
        self.agents_vehicles = list(avs)
        self.mission_vehicle = mission
        self._mission_status, self._mission_step, self._mission_time = "pending", None, None
        self._crash_step = {}
        self._scene_cache = None
        self._last_rewards = (0.0,) * len(avs)
        self._last_terms: tuple[dict[str, float], ...] = ()
        self._safety: SafetyMask | None = self._safety_from_config(config)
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
        return RoadLayout(tuple(centrelines), tuple(widths), tuple(slots), self.config["lanes_count"])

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
            mission_accomplished_at=self._mission_time if self._mission_status == "accomplished" else None,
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
            raise ValueError(f"action={action!r} has {len(values)} entries; expected {n} (one per AV)")
        checked = []
        for i, value in enumerate(values):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 0 <= value < len(ACTIONS):
                raise ValueError(
                    f"action[{i}]={value!r} must be an integer in 0..{len(ACTIONS) - 1} {ACTIONS}"
                )
            checked.append(int(value))
        return tuple(checked)

    def _reward(self, ctx: RewardContext, agent: int) -> float:
        """AV ``agent``'s reward, checked: a reward must return a finite real number."""
        value = self.reward_function(ctx, agent)
        number = np.asarray(value) if isinstance(value, np.ndarray | np.generic | int | float) else None
        if number is None or isinstance(value, bool) or number.shape != () or number.dtype.kind not in "iuf":
            raise TypeError(f"the reward returned {value!r} for agent {agent}; it must return a finite number")
        if not np.isfinite(number):
            raise ValueError(f"the reward returned {value!r} for agent {agent}; it must return a finite number")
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
            "crashed": tuple(sorted(self._crash_step, key=lambda vid: (self._crash_step[vid], vid))),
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
        from mixedtraffic.sim.road import reachable_side_lanes  # one array test for all vehicles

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
                can_right = target not in restricted and lanes[lane_index[2] + 1].is_reachable_from(v.position)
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
        velocity = np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=-1).reshape(-1, 2)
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
        )
        return self._scene_cache

    @property
    def humans(self) -> list[HumanDriver]:
        """The HVs, the mission HV included."""
        return [v for v in self.road.vehicles if isinstance(v, HumanDriver)]


def paper_setup(scenario: str, behaviour: Any = "paper_aggressive") -> dict[str, Any]:
    """The config of the paper authors' public set-up for ``scenario``, a variant of our default.

    Use it as ``gym.make("mixedtraffic/merge-v0", config=paper_setup("merge"))`` (the dict names
    its scenario, so it also works with ``MixedTrafficEnv(config=...)``); every key it does not
    set keeps :meth:`MixedTrafficEnv.default_config`'s value. Compared with our default:

    - one highway lane in merge, two in exit; 11 HVs (10 in traffic plus the mission HV);
    - the HVs never change lane (``human_lane_changes=False``; the mission HV still merges or
      exits) and all start behind the AVs (``spawn="avs_ahead"``: AVs 30 m apart, everyone at
      30 m/s);
    - AVs with longitudinal actions only and three speed set-points, 20, 25 and 30 m/s;
    - one fixed mission driver (moderate) and aggressive HVs with a comfort acceleration of
      9 m/s² and every command clipped at ±6 m/s² (:data:`~mixedtraffic.traffic.behaviours.PAPER_AGGRESSIVE`);
    - a shorter ramp (100 m straight, 120 m converging, 110 m merge lane) and exit lane (35 m);
    - 18 s episodes, ended by any crash.

    :param scenario: "merge" or "exit"
    :param behaviour: the other HVs' behaviour (any ``behaviour`` config value); the paper's
        robustness study varies it, its aggressive set-up is the default
    :raises ValueError: for an unknown scenario or behaviour
    """
    if scenario not in ("merge", "exit"):
        raise ValueError(f"scenario={scenario!r} is unknown; choose one of ['exit', 'merge']")
    resolve_behaviour(behaviour)
    return {
        "scenario": scenario,
        "controlled_vehicles": 4,
        "humans_count": 11,
        "lanes_count": 1 if scenario == "merge" else 2,
        "behaviour": behaviour,
        "mission_behaviour": "moderate",
        "human_lane_changes": False,
        "av_actions": "longitudinal",
        "av_target_speeds": [20.0, 25.0, 30.0],
        "spawn": "avs_ahead",
        "av_spacing": 30.0,
        "initial_speed": 30.0,
        "speed_limit": 30.0,
        "ramp_lengths": [100.0, 120.0, 110.0],
        "exit_length": 35.0,
        "duration": 18,
        "terminate_on": "any_crash",
    }
