"""Human-driver behaviours: paper §3, IDM + MOBIL presets and graded aggressiveness.

Longitudinal control is the Intelligent Driver Model (IDM)::

    dv/dt = a_max [1 - (v / v0)^δ - (d* / d)^2]
    d*    = d0 + v T + v Δv / (2 sqrt(a_max a_des))

with ``d`` the *bumper-to-bumper* gap to the leader. Lateral control is MOBIL: a lane change is
made when the new follower's imposed braking stays below ``b_safe`` and::

    a'_ego - a_ego + p [(a'_n - a_n) + (a'_o - a_o)] > Δa_th

Mapping onto highway-env's :class:`~highway_env.vehicle.behavior.IDMVehicle` (see
:func:`idm_attributes`): highway-env measures gaps centre to centre, so its ``DISTANCE_WANTED``
is ``d0 + LENGTH`` (one vehicle length, 5 m); ``COMFORT_ACC_MAX = a_max``,
``COMFORT_ACC_MIN = -a_des``; ``ACC_MAX`` (the symmetric clip on the commanded acceleration)
is ``max(a_max, a_des, EMERGENCY_BRAKING)`` so that neither IDM's free-road acceleration nor its
braking up to ``a_des`` is ever cut, and every driver can brake at least at 6 m/s² in an
emergency. A behaviour may set that clip itself (``acc_clip``): the paper authors' public set-up
kept highway-env's ``ACC_MAX = 6`` with a comfort acceleration of 9 m/s², so its aggressive
drivers (:data:`PAPER_AGGRESSIVE`, ``"paper_aggressive"``) never command more than 6 m/s² either
way. The clip is symmetric, as highway-env's ``ACC_MAX`` is.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

__all__ = [
    "AGGRESSIVE",
    "CONSERVATIVE",
    "MODERATE",
    "PAPER_AGGRESSIVE",
    "PRESETS",
    "TYPICAL",
    "VARIANTS",
    "DriverBehaviour",
    "EMERGENCY_BRAKING",
    "HumanDriver",
    "graded",
    "idm_attributes",
    "preset",
    "resolve_behaviour",
]

EMERGENCY_BRAKING = 6.0  # [m/s²] lower bound of every driver's braking clip (highway-env's ACC_MAX)


@dataclass(frozen=True)
class DriverBehaviour:
    """IDM + MOBIL parameters of one human driver, in the paper's units.

    :param politeness: MOBIL politeness p [-], in [0, 1]
    :param min_acc_gain: MOBIL incentive threshold Δa_th [m/s²]
    :param max_braking_imposed: MOBIL safety limit b_safe on the new follower's braking [m/s²]
    :param time_gap: IDM desired time gap T [s]
    :param min_gap: IDM minimum bumper-to-bumper gap d0 [m]
    :param acc_max: IDM maximum acceleration a_max [m/s²]
    :param comfort_decel: IDM comfortable deceleration a_des, a positive number [m/s²]
    :param desired_speed: IDM desired speed v0 [m/s]
    :param delta: IDM acceleration exponent δ [-]
    :param name: label shown in plots and recordings
    :param acc_clip: symmetric clip on the commanded acceleration, ``|a| <= acc_clip`` [m/s²]
        (highway-env's ``ACC_MAX``); None (default): ``max(acc_max, comfort_decel,
        EMERGENCY_BRAKING)``, which never cuts IDM's own acceleration or comfortable braking
    """

    politeness: float
    min_acc_gain: float
    max_braking_imposed: float
    time_gap: float
    min_gap: float
    acc_max: float
    comfort_decel: float
    desired_speed: float = 30.0
    delta: float = 4.0
    name: str = "custom"
    acc_clip: float | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.politeness <= 1.0:
            raise ValueError(f"politeness={self.politeness!r} must lie in [0, 1]")
        positive = ("time_gap", "acc_max", "comfort_decel", "desired_speed", "delta")
        for key in positive:
            value = getattr(self, key)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{key}={value!r} must be a positive number")
        for key in ("min_acc_gain", "max_braking_imposed", "min_gap"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{key}={value!r} must be a non-negative number")
        clip = self.acc_clip
        if clip is not None and (
            isinstance(clip, bool)
            or not isinstance(clip, int | float)
            or not (np.isfinite(clip) and clip > 0)
        ):
            raise ValueError(f"acc_clip={clip!r} must be a positive number [m/s²] or None")

    def as_dict(self) -> dict[str, Any]:
        """The parameters as a plain dict (for JSON configs)."""
        return asdict(self)


AGGRESSIVE = DriverBehaviour(
    politeness=0.0, min_acc_gain=0.0, max_braking_imposed=12.0,
    time_gap=0.5, min_gap=1.0, acc_max=7.0, comfort_decel=12.0, name="aggressive",
)  # fmt: skip
MODERATE = DriverBehaviour(
    politeness=0.3, min_acc_gain=0.1, max_braking_imposed=6.0,
    time_gap=1.0, min_gap=2.0, acc_max=3.0, comfort_decel=7.0, name="moderate",
)  # fmt: skip
CONSERVATIVE = DriverBehaviour(
    politeness=1.0, min_acc_gain=0.4, max_braking_imposed=2.0,
    time_gap=3.0, min_gap=6.0, acc_max=1.0, comfort_decel=2.0, name="conservative",
)  # fmt: skip
TYPICAL = DriverBehaviour(
    politeness=0.5, min_acc_gain=0.1, max_braking_imposed=4.0,
    time_gap=1.5, min_gap=2.0, acc_max=1.0, comfort_decel=1.5, name="typical",
)  # fmt: skip
"""The textbook IDM/MOBIL values of paper §3, for reference (not one of the three presets)."""
PAPER_AGGRESSIVE = DriverBehaviour(
    politeness=0.0, min_acc_gain=0.0, max_braking_imposed=12.0,
    time_gap=0.5, min_gap=1.0, acc_max=9.0, comfort_decel=12.0, name="paper_aggressive",
    acc_clip=EMERGENCY_BRAKING,
)  # fmt: skip
"""The aggressive drivers of the paper authors' public set-up: the aggressive preset with a
comfort acceleration a_max of 9 m/s² and every command clipped at ±6 m/s² (highway-env's default
``ACC_MAX``). Not one of the three presets: ``"mixed"`` never draws it."""

PRESETS: dict[str, DriverBehaviour] = {
    "aggressive": AGGRESSIVE,
    "moderate": MODERATE,
    "conservative": CONSERVATIVE,
}
VARIANTS: dict[str, DriverBehaviour] = {"paper_aggressive": PAPER_AGGRESSIVE}
"""Named behaviours outside the three presets (accepted wherever a preset name is)."""
BEHAVIOUR_NAMES = (*PRESETS, *VARIANTS, "mixed")

_MOBIL_FIELDS = ("politeness", "min_acc_gain", "max_braking_imposed")
_IDM_FIELDS = ("time_gap", "min_gap", "acc_max", "comfort_decel")


def preset(name: str) -> DriverBehaviour:
    """The preset called ``name`` (aggressive, moderate or conservative)."""
    try:
        return PRESETS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"behaviour={name!r} is not a preset; choose one of {sorted(PRESETS)}"
        ) from None


def _check_level(key: str, level: float) -> float:
    if isinstance(level, bool) or not isinstance(level, int | float) or not 0 <= level <= 1:
        raise ValueError(f"{key}={level!r} must be a number in [0, 1]")
    return float(level)


def graded(*, lateral: float, longitudinal: float) -> DriverBehaviour:
    """Interpolate between conservative (level 0) and aggressive (level 1), paper §3.

    :param lateral: aggressiveness of the MOBIL parameters (p, Δa_th, b_safe), in [0, 1]
    :param longitudinal: aggressiveness of the IDM parameters (T, d0, a_max, a_des), in [0, 1]
    """
    levels = {
        "lateral": _check_level("lateral", lateral),
        "longitudinal": _check_level("longitudinal", longitudinal),
    }
    values: dict[str, Any] = {}
    for group, keys in (("lateral", _MOBIL_FIELDS), ("longitudinal", _IDM_FIELDS)):
        level = levels[group]
        for key in keys:
            low, high = getattr(CONSERVATIVE, key), getattr(AGGRESSIVE, key)
            values[key] = (1 - level) * low + level * high
    name = f"graded(lateral={levels['lateral']:g}, longitudinal={levels['longitudinal']:g})"
    return DriverBehaviour(**values, name=name)


def resolve_behaviour(spec: Any) -> DriverBehaviour | str:
    """Validate a ``behaviour`` config value.

    Accepts a preset name, a :data:`VARIANTS` name (``"paper_aggressive"``), ``"mixed"``, a
    :class:`DriverBehaviour`, a graded level in [0, 1]
    (both axes) or a dict ``{"lateral": x, "longitudinal": y}``. Returns a DriverBehaviour, or
    the string ``"mixed"``.
    """
    if isinstance(spec, DriverBehaviour):
        return spec
    if isinstance(spec, str):
        if spec == "mixed":
            return spec
        if spec in PRESETS:
            return PRESETS[spec]
        if spec in VARIANTS:
            return VARIANTS[spec]
        raise ValueError(
            f"behaviour={spec!r} is unknown; choose one of {list(BEHAVIOUR_NAMES)}, "
            "a DriverBehaviour, a graded level in [0, 1] or {'lateral': x, 'longitudinal': y}"
        )
    if isinstance(spec, dict):
        unknown = set(spec) - {"lateral", "longitudinal"}
        if unknown or len(spec) != 2:
            raise ValueError(
                f"behaviour={spec!r}: a graded behaviour needs exactly the keys "
                "'lateral' and 'longitudinal'"
            )
        return graded(lateral=spec["lateral"], longitudinal=spec["longitudinal"])
    if isinstance(spec, int | float) and not isinstance(spec, bool):
        level = _check_level("behaviour", spec)
        return graded(lateral=level, longitudinal=level)
    raise ValueError(
        f"behaviour={spec!r} has an unsupported type {type(spec).__name__}; "
        f"choose one of {list(BEHAVIOUR_NAMES)}, a DriverBehaviour or a graded level"
    )


def sample_behaviours(
    spec: DriverBehaviour | str, count: int, rng: np.random.Generator
) -> list[DriverBehaviour]:
    """One behaviour per HV; ``"mixed"`` draws each uniformly among the three presets."""
    if spec == "mixed":
        names = list(PRESETS)
        return [PRESETS[names[int(i)]] for i in rng.integers(len(names), size=count)]
    assert isinstance(spec, DriverBehaviour)
    return [spec] * count


def idm_attributes(behaviour: DriverBehaviour) -> dict[str, float]:
    """highway-env IDMVehicle attributes that implement ``behaviour``.

    Gaps: highway-env's IDM uses centre-to-centre distances, so the bumper gap d0 becomes
    ``DISTANCE_WANTED = d0 + Vehicle.LENGTH``.
    """
    return {
        "COMFORT_ACC_MAX": behaviour.acc_max,
        "COMFORT_ACC_MIN": -behaviour.comfort_decel,
        "ACC_MAX": (
            max(behaviour.acc_max, behaviour.comfort_decel, EMERGENCY_BRAKING)
            if behaviour.acc_clip is None
            else float(behaviour.acc_clip)
        ),
        "DISTANCE_WANTED": behaviour.min_gap + Vehicle.LENGTH,
        "TIME_WANTED": behaviour.time_gap,
        "DELTA": behaviour.delta,
        "POLITENESS": behaviour.politeness,
        "LANE_CHANGE_MIN_ACC_GAIN": behaviour.min_acc_gain,
        "LANE_CHANGE_MAX_BRAKING_IMPOSED": behaviour.max_braking_imposed,
    }


class HumanDriver(IDMVehicle):
    """An HV that drives with one :class:`DriverBehaviour` (IDM + MOBIL).

    Lanes listed in ``road.restricted_lanes`` (an on-ramp's merge lane, an off-ramp's exit lane)
    are never chosen by MOBIL unless the driver's mission needs them (see ``mission_lanes``).

    With ``GAP_CHECK`` set (the env's ``hv_gap_check``, default on), MOBIL also needs the centre
    distances to the new leader and the new follower to exceed ``DISTANCE_WANTED`` (a bumper gap
    above d0 between 5 m cars), and its own IDM braking behind the new leader to stay within
    ``LANE_CHANGE_MAX_BRAKING_IMPOSED`` (b_safe): highway-env's MOBIL tests the new follower's
    braking only (its own enters the incentive, which an aggressive driver's zero politeness and
    threshold let through), and behind a faster leader IDM's desired gap turns negative, so it
    changes lane into a car alongside, or into a short gap behind a much slower car.
    """

    GAP_CHECK = 0.0
    """1.0: MOBIL refuses a lane change without a bumper gap of d0 to both new neighbours."""

    def __init__(
        self,
        road: Any,
        position: Any,
        heading: float = 0,
        speed: float = 0,
        behaviour: DriverBehaviour = MODERATE,
        **kwargs: Any,
    ) -> None:
        super().__init__(road, position, heading, speed, **kwargs)
        self.mission_lanes: set[tuple[str, str, int]] = set()
        self.set_behaviour(behaviour)

    def set_behaviour(self, behaviour: DriverBehaviour) -> None:
        """Apply ``behaviour``'s parameters to this vehicle only."""
        self.behaviour = behaviour
        for attribute, value in idm_attributes(behaviour).items():
            setattr(self, attribute, value)
        self.target_speed = behaviour.desired_speed

    @classmethod
    def create_from(cls, vehicle: Any) -> HumanDriver:
        driver = super().create_from(vehicle)
        assert isinstance(driver, HumanDriver)
        driver.set_behaviour(getattr(vehicle, "behaviour", MODERATE))
        return driver

    def mobil(self, lane_index: Any) -> bool:
        restricted = getattr(self.road, "restricted_lanes", ())
        if lane_index in restricted and lane_index not in self.mission_lanes:
            return False
        if self.GAP_CHECK and not self.gaps_clear(lane_index):
            return False
        return bool(super().mobil(lane_index))

    def gaps_clear(self, lane_index: Any, new_follower: bool = False) -> bool:
        """Whether the centre distances to the new leader and follower in ``lane_index``, along
        that lane, both exceed ``DISTANCE_WANTED`` (a bumper gap above d0 between 5 m cars; no
        neighbour: clear), and its own IDM acceleration behind the new leader is at least
        ``-LANE_CHANGE_MAX_BRAKING_IMPOSED``.

        :param new_follower: also the new follower's IDM acceleration behind it (MOBIL's own
            safety test, for a check made outside MOBIL)
        """
        leader, follower = self.road.neighbour_vehicles(self, lane_index)
        lane = self.road.network.get_lane(lane_index)
        s_self = lane.local_coordinates(self.position)[0]
        for other, sign in ((leader, 1.0), (follower, -1.0)):
            if (
                other is not None
                and sign * (lane.local_coordinates(other.position)[0] - s_self)
                <= self.DISTANCE_WANTED
            ):
                return False
        limit = -self.LANE_CHANGE_MAX_BRAKING_IMPOSED
        if (
            new_follower
            and follower is not None
            and self.acceleration(ego_vehicle=follower, front_vehicle=self) < limit
        ):
            return False
        return bool(self.acceleration(ego_vehicle=self, front_vehicle=leader) >= limit)


def behaviour_fields() -> tuple[str, ...]:
    """Names of the DriverBehaviour parameters, in order."""
    return tuple(f.name for f in fields(DriverBehaviour))
