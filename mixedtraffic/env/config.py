"""The env's configuration, paper §1–3: its keys and defaults, their bounds and validation.

:func:`default_config` lists every key :class:`~mixedtraffic.env.MixedTrafficEnv` accepts;
:func:`validate` checks a full config and names the key at fault; :func:`paper_setup` is the
config of the paper authors' public set-up. ``environment.md`` ("Configuration and defaults")
explains each key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np
from highway_env.envs.common.abstract import AbstractEnv

from mixedtraffic.actions import DEFAULT_TARGET_SPEEDS
from mixedtraffic.observations.registry import observation_from_config
from mixedtraffic.safety.mask import SafetyMask
from mixedtraffic.traffic.behaviours import DriverBehaviour, resolve_behaviour
from mixedtraffic.traffic.road import NEIGHBOUR_SEARCHES
from mixedtraffic.traffic.scenarios.base import MISSION_LANE_ENDS
from mixedtraffic.validation import increasing_speeds, is_finite_number

__all__ = [
    "AV_ACTIONS",
    "SPAWNS",
    "TERMINATE_ON",
    "default_config",
    "mission_behaviour",
    "paper_setup",
    "ramp_lengths",
    "safety_from_config",
    "safety_mask",
    "validate",
]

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

# upper bounds of the config, so that a typo cannot hang or exhaust memory
MAX_AVS = 64
MAX_HUMANS = 500
MAX_SIMULATION_FREQUENCY = 1000  # [Hz]
MAX_SPEED = 100.0  # [m/s]
MAX_SPAWN_SPACING = 1000.0  # [m]
MAX_DURATION = 3600.0  # [s]


def default_config() -> dict[str, Any]:
    """The env's default config: every key :class:`~mixedtraffic.env.MixedTrafficEnv` accepts."""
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
            # "wait": the mission HV holds MOBIL's safety test until it is over the line and
            # waits at the merge lane's end for a gap | "force": highway-env's MOBIL as it is
            "mission_lane_end": "wait",
            # True: HVs' MOBIL needs a bumper gap of d0 to the new leader and follower (no lane
            # change into a car alongside); False: highway-env's MOBIL (the authors' set-up)
            "hv_gap_check": True,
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


def _integer(config: dict[str, Any], key: str, low: int, high: int | None = None) -> None:
    value = config[key]
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{key}={value!r} must be an integer")
    if value < low or (high is not None and value > high):
        allowed = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{key}={value!r} must be {allowed}")


def _boolean(config: dict[str, Any], key: str) -> None:
    if not isinstance(config[key], bool):
        raise ValueError(f"{key}={config[key]!r} must be True or False")


def _bounded(config: dict[str, Any], key: str, low: float, high: float, allowed: str) -> None:
    value = config[key]
    if not is_finite_number(value) or not low <= value <= high:
        raise ValueError(f"{key}={value!r} {allowed}")


def _positive(config: dict[str, Any], key: str, high: float, unit: str) -> None:
    value = config[key]
    _bounded(config, key, 0.0, high, f"must be a positive number <= {high:g} [{unit}]")
    if not value > 0:
        raise ValueError(f"{key}={value!r} must be a positive number <= {high:g} [{unit}]")


def _choice(config: dict[str, Any], key: str, choices: tuple[str, ...]) -> None:
    if not isinstance(config[key], str) or config[key] not in choices:
        raise ValueError(f"{key}={config[key]!r} is unknown; choose one of {list(choices)}")


def validate(config: dict[str, Any]) -> None:
    """Check a full config (every key of :func:`default_config`); a ValueError names the key and
    what it allows."""
    scenario = config["scenario"]
    if scenario not in ("merge", "exit"):
        raise ValueError(f"scenario={scenario!r} is unknown; choose one of ['exit', 'merge']")
    # upper bounds keep memory and time finite (environment.md, "Configuration and defaults")
    _integer(config, "controlled_vehicles", 1, MAX_AVS)
    _integer(config, "humans_count", 1, MAX_HUMANS)
    if scenario == "merge":
        _integer(config, "lanes_count", 1, 6)
    else:
        value = config["lanes_count"]
        if isinstance(value, int | np.integer) and not isinstance(value, bool) and value == 1:
            raise ValueError(
                "lanes_count=1 must be in [2, 6] in exit (the mission HV must cross a lane); "
                "1 is allowed in merge only"
            )
        _integer(config, "lanes_count", 2, 6)
    _integer(config, "simulation_frequency", 1, MAX_SIMULATION_FREQUENCY)
    _integer(config, "policy_frequency", 1, MAX_SIMULATION_FREQUENCY)
    _positive(config, "speed_limit", MAX_SPEED, "m/s")
    _positive(config, "initial_speed", MAX_SPEED, "m/s")
    _positive(config, "spawn_spacing", MAX_SPAWN_SPACING, "m")
    _positive(config, "duration", MAX_DURATION, "s")
    if config["simulation_frequency"] % config["policy_frequency"]:
        raise ValueError(
            f"simulation_frequency={config['simulation_frequency']} must be a multiple of "
            f"policy_frequency={config['policy_frequency']}"
        )
    if config["spawn_spacing"] < 12:
        raise ValueError(f"spawn_spacing={config['spawn_spacing']!r} must be >= 12 m")
    _boolean(config, "human_lane_changes")
    _choice(config, "av_actions", AV_ACTIONS)
    _choice(config, "spawn", SPAWNS)
    _bounded(config, "av_spacing", 12, np.inf, "must be a number >= 12 [m] (centre to centre)")
    ramp_lengths(config)
    _bounded(config, "exit_length", 10, 500, "must be a number in [10, 500] [m]")
    increasing_speeds("av_target_speeds", config["av_target_speeds"], 0.0, MAX_SPEED)
    _choice(config, "terminate_on", TERMINATE_ON)
    resolve_behaviour(config["behaviour"])
    mission_behaviour(config)
    _choice(config, "mission_lane_end", MISSION_LANE_ENDS)
    _choice(config, "neighbour_search", NEIGHBOUR_SEARCHES)
    _boolean(config, "fast")
    _boolean(config, "hv_gap_check")
    try:
        observation_from_config(config["observation"])
    except ValueError as error:
        message = str(error)
        raise ValueError(
            message if message.startswith("observation") else f"observation.{message}"
        ) from None
    reward = config["reward"]
    if reward is not None and not callable(reward):
        raise ValueError(f"reward={reward!r} must be a callable reward(ctx, agent) or None")
    safety_from_config(config)


def ramp_lengths(config: dict[str, Any]) -> tuple[float, float, float]:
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

def mission_behaviour(config: dict[str, Any]) -> DriverBehaviour | None:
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

def safety_mask(
    config: Mapping[str, Any] | None = None, threshold: float | None = None
) -> SafetyMask | None:
    """The one safety-mask factory: the mask an env with ``config`` applies (its ``safety``, with
    the AVs' target speeds and the decision period as look-ahead), or None without one.

    Every caller that builds a mask for an env (the rollouts, the demo, the panels, the policy
    comparisons) takes it from here, so the mask predicts the AVs' FASTER and SLOWER with the
    env's own target speeds.

    :param config: env config overrides (the defaults fill the rest)
    :param threshold: replace the config's TTC threshold [s] (its other mask parameters stay);
        0 means no mask
    """
    full = {**default_config(), **(config or {})}
    if threshold is not None:
        if not threshold >= 0:
            raise ValueError(f"threshold={threshold!r} must be >= 0 [s]")
        spec = full.get("safety")
        if threshold == 0:
            full["safety"] = None
        elif isinstance(spec, SafetyMask):
            full["safety"] = replace(spec, threshold=float(threshold))
        else:
            full["safety"] = {
                **(spec if isinstance(spec, dict) else {}),
                "threshold": float(threshold),
            }
    return safety_from_config(full)


def safety_from_config(config: dict[str, Any]) -> SafetyMask | None:
    """The safety mask the config asks for (``safety``), validated, or None."""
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
        raise ValueError(
            f"safety={spec!r} must be a dict of SafetyMask parameters, a SafetyMask or None"
        )
    allowed = {f for f in SafetyMask.__dataclass_fields__ if f != "target_speeds"}
    unknown = sorted(set(spec) - allowed)
    if unknown:
        raise ValueError(f"safety got unknown keys {unknown}; allowed: {sorted(allowed)}")
    spec = {"look_ahead": 1.0 / config["policy_frequency"], **spec}  # the next decision
    try:
        return SafetyMask(**spec, target_speeds=speeds)
    except ValueError as error:
        raise ValueError(f"safety.{error}") from None


def paper_setup(scenario: str, behaviour: Any = "paper_aggressive") -> dict[str, Any]:
    """The config of the paper authors' public set-up for ``scenario``, a variant of our default.

    Use it as ``gym.make("mixedtraffic/merge-v0", config=paper_setup("merge"))`` (the dict names
    its scenario, so it also works with ``MixedTrafficEnv(config=...)``); every key it does not
    set keeps :func:`default_config`'s value. Compared with our default:

    - one highway lane in merge, two in exit; 11 HVs (10 in traffic plus the mission HV);
    - the HVs never change lane (``human_lane_changes=False``; the mission HV still merges or
      exits) and all start behind the AVs (``spawn="avs_ahead"``: AVs 30 m apart, everyone at
      30 m/s);
    - AVs with longitudinal actions only and three speed set-points, 20, 25 and 30 m/s;
    - one fixed mission driver (moderate) with highway-env's own MOBIL
      (``mission_lane_end="force"``) and aggressive HVs with a comfort acceleration of 9 m/s² and
      every command clipped at ±6 m/s² (:data:`~mixedtraffic.traffic.behaviours.PAPER_AGGRESSIVE`);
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
        "mission_lane_end": "force",
        "hv_gap_check": False,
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
