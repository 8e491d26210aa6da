"""Reward-term algebra and the ego traffic metrics, paper §5 (the r_i of eq. decentralized reward).

A reward term is a small frozen dataclass with a ``name`` and ``__call__(ctx, agent) -> float``,
evaluated for AV ``agent`` (an index in agent order) on the :class:`RewardContext` of one step.
Terms compose with ``+``, ``-`` and scalar ``*`` into :class:`Sum` and :class:`Scaled`, so the
ego utility ``r_i = Σ_m ω_m x_m`` is written as it reads::

    ego = Speed() - 5 * Crash() - 0.05 * LaneChange() + 10 * MissionAccomplished()

A :class:`VehicleMetric` (``Speed``, ``Crash``, ``MissionAccomplished``) is a normalised metric
x_m that can be evaluated for *any* vehicle, not only the ego, through ``values(ctx) -> (n,)``.
Sums and multiples of metrics are metrics too: that is what the social terms of
:mod:`mixedtraffic.rewards` use as the utility u_k of another vehicle.

``decompose(ctx, agent)`` returns a dict with each leaf term's weighted value; they add up to
``term(ctx, agent)``. ``repr`` prints the formula.

Write your own term by subclassing :class:`RewardTerm` (see :mod:`mixedtraffic.rewards` for a
harsh-braking example).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mixedtraffic.actions import LANE_CHANGES
from mixedtraffic.scene import Scene

__all__ = [
    "Crash",
    "LaneChange",
    "MissionAccomplished",
    "RewardContext",
    "RewardTerm",
    "Scaled",
    "Speed",
    "Sum",
    "VehicleMetric",
    "recent_mission_credit",
]

_TIME_TOLERANCE = 1e-6  # [s] slack when comparing simulation times


@dataclass(frozen=True, eq=False)
class RewardContext:
    """What a reward term may look at for the current step.

    :param scene: the traffic after the step
    :param actions: (N,) meta-action index each AV executed this step
    :param mission_accomplished_at: simulation time [s] at which the mission vehicle's mission
        was accomplished, or None while it is pending or failed
    :param new_crashes: (n,) vehicles whose crash happened during this step
    :param dt: duration of a policy step [s]
    :param previous_scene: the traffic before the step, if known (for accelerations)
    :param missions_accomplished_at: other accomplished missions, vehicle slot -> time [s] (for
        example an AV with a mission of its own)
    """

    scene: Scene
    actions: np.ndarray
    mission_accomplished_at: float | None = None
    new_crashes: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    dt: float = 1.0
    previous_scene: Scene | None = None
    missions_accomplished_at: Mapping[int, float] = field(default_factory=dict)
    _cache: dict[Any, Any] = field(default_factory=dict, init=False, repr=False)

    def cached(self, key: Any, compute: Callable[[], Any]) -> Any:
        """``compute()``, computed once per context (the N agents of a step share it)."""
        if key not in self._cache:
            self._cache[key] = compute()
        return self._cache[key]

    def value(self, term: RewardTerm, agent: int) -> float:
        """``term(self, agent)``, computed once per context: the reward and its
        :meth:`~RewardTerm.decompose` (``info["reward_terms"]``) share the leaf values."""
        # keyed by identity (terms need not be hashable); the entry holds the term, so that its
        # id cannot be reused by another term while this context lives
        entry = self.cached(("value", id(term), agent), lambda: (term, float(term(self, agent))))
        value: float = entry[1]
        return value

    def per_vehicle_values(self, term: RewardTerm) -> np.ndarray:
        """(n,) ``term.values(self)``, computed once per context for hashable terms (terms
        equal by value share the entry)."""
        try:
            hash(term)
        except TypeError:  # a term of your own with an unhashable field: no caching
            return term.values(self)
        values: np.ndarray = self.cached(("values", term), lambda: term.values(self))
        return values

    def distances(self, agent: int) -> np.ndarray:
        """(n,) centre-to-centre distance of every vehicle to AV ``agent`` [m]."""

        def compute() -> np.ndarray:
            offset = self.scene.position - self.scene.position[self.agent_slot(agent)]
            return np.hypot(offset[:, 0], offset[:, 1])

        distance: np.ndarray = self.cached(("distances", agent), compute)
        return distance

    def agent_slot(self, agent: int) -> int:
        """Vehicle slot of AV ``agent``."""
        return int(self.scene.agents[agent])

    def mission_times(self) -> dict[int, float]:
        """Accomplished missions as vehicle slot -> accomplishment time [s]."""
        times = dict(self.missions_accomplished_at)
        slot = self.scene.mission_slot
        if slot is not None and self.mission_accomplished_at is not None:
            times[slot] = float(self.mission_accomplished_at)
        return times

    @property
    def acceleration(self) -> np.ndarray:
        """(n,) longitudinal acceleration over the step [m/s²]; zeros without ``previous_scene``.

        Vehicles are matched between the two scenes by id; a vehicle new in this step gets 0.
        """
        scene, before = self.scene, self.previous_scene
        if before is None:
            return np.zeros(scene.count)
        if before.ids == scene.ids:
            previous = before.speed
        else:
            index = {vid: i for i, vid in enumerate(before.ids)}
            previous = np.array(
                [
                    before.speed[index[v]] if v in index else s
                    for v, s in zip(scene.ids, scene.speed, strict=True)
                ]
            )
        return (scene.speed - previous) / self.dt


class RewardTerm:
    """Base of every reward term: ``__call__(ctx, agent) -> float`` plus composition.

    Subclasses are frozen dataclasses declared with ``repr=False`` (so that ``repr`` prints
    :meth:`formula`) and a ``name`` field.
    """

    name: str

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        raise NotImplementedError

    def decompose(self, ctx: RewardContext, agent: int) -> dict[str, float]:
        """Each leaf term's weighted value; the values add up to ``self(ctx, agent)``."""
        return {self.name: ctx.value(self, agent)}

    def formula(self) -> str:
        """The term as it would be written in the reward formula."""
        return self.name

    @property
    def per_vehicle(self) -> bool:
        """Whether :meth:`values` can evaluate the term for every vehicle."""
        return False

    def values(self, ctx: RewardContext) -> np.ndarray:
        """(n,) the term evaluated for every vehicle (only for vehicle metrics)."""
        raise TypeError(f"{self!r} is not a per-vehicle metric (Speed, Crash, MissionAccomplished)")

    def __repr__(self) -> str:
        return self.formula()

    def __add__(self, other: object) -> RewardTerm:
        if not isinstance(other, RewardTerm):
            return NotImplemented
        return Sum(_summands(self) + _summands(other))

    def __radd__(self, other: object) -> RewardTerm:
        if isinstance(other, int | float) and other == 0:  # sum([...]) starts from 0
            return self
        return NotImplemented

    def __sub__(self, other: object) -> RewardTerm:
        if not isinstance(other, RewardTerm):
            return NotImplemented
        return self + Scaled(-1.0, other)

    def __neg__(self) -> RewardTerm:
        return Scaled(-1.0, self)

    def __mul__(self, weight: object) -> RewardTerm:
        if isinstance(weight, bool) or not isinstance(weight, int | float):
            return NotImplemented
        return Scaled(float(weight), self)

    __rmul__ = __mul__


def _summands(term: RewardTerm) -> tuple[RewardTerm, ...]:
    return term.terms if isinstance(term, Sum) else (term,)


def _merge(into: dict[str, float], parts: dict[str, float]) -> None:
    for key, value in parts.items():
        unique, k = key, 2
        while unique in into:
            unique, k = f"{key}#{k}", k + 1
        into[unique] = value


@dataclass(frozen=True, repr=False)
class Sum(RewardTerm):
    """The sum of its terms.

    :param terms: the summands
    """

    terms: tuple[RewardTerm, ...]
    name: str = "sum"

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        return float(sum(ctx.value(term, agent) for term in self.terms))

    def decompose(self, ctx: RewardContext, agent: int) -> dict[str, float]:
        parts: dict[str, float] = {}
        for term in self.terms:
            _merge(parts, term.decompose(ctx, agent))
        return parts

    @property
    def per_vehicle(self) -> bool:
        return all(term.per_vehicle for term in self.terms)

    def values(self, ctx: RewardContext) -> np.ndarray:
        total = ctx.per_vehicle_values(self.terms[0])
        for term in self.terms[1:]:
            total = total + ctx.per_vehicle_values(term)
        return total

    def formula(self) -> str:
        text = ""
        for i, term in enumerate(self.terms):
            if isinstance(term, Scaled) and term.weight < 0:
                text += (" − " if i else "−") + Scaled(-term.weight, term.term).formula()
            else:
                text += (" + " if i else "") + term.formula()
        return text


@dataclass(frozen=True, repr=False)
class Scaled(RewardTerm):
    """A term times a constant weight ω.

    :param weight: the weight ω (dimensionless)
    :param term: the weighted term
    """

    weight: float
    term: RewardTerm
    name: str = ""

    def __post_init__(self) -> None:
        if not math.isfinite(self.weight):
            raise ValueError(f"weight={self.weight!r} must be a finite number")
        if isinstance(self.term, Scaled):  # 2 * (3 * x) is 6 * x
            object.__setattr__(self, "weight", self.weight * self.term.weight)
            object.__setattr__(self, "term", self.term.term)
        if not self.name:
            object.__setattr__(self, "name", self.term.name)

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        return self.weight * ctx.value(self.term, agent) + 0.0  # + 0.0: no -0.0 in printouts

    def decompose(self, ctx: RewardContext, agent: int) -> dict[str, float]:
        parts = self.term.decompose(ctx, agent)
        return {key: self.weight * value + 0.0 for key, value in parts.items()}

    @property
    def per_vehicle(self) -> bool:
        return self.term.per_vehicle

    def values(self, ctx: RewardContext) -> np.ndarray:
        return self.weight * ctx.per_vehicle_values(self.term)

    def formula(self) -> str:
        inner = self.term.formula()
        if isinstance(self.term, Sum):
            inner = f"({inner})"
        return inner if self.weight == 1 else f"{self.weight:g}·{inner}"


class VehicleMetric(RewardTerm):
    """A normalised traffic metric x_m defined for every vehicle; the ego's value by default."""

    @property
    def per_vehicle(self) -> bool:
        return True

    def values(self, ctx: RewardContext) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        return float(ctx.per_vehicle_values(self)[ctx.agent_slot(agent)])


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f"{name}={value!r} must be a finite number")
    return float(value)


@dataclass(frozen=True, repr=False)
class Speed(VehicleMetric):
    """Normalised speed ``clip((v - low) / (high - low), 0, 1)``.

    :param low: speed mapped to 0 [m/s]
    :param high: speed mapped to 1 [m/s]
    """

    low: float = 20.0  # [m/s]
    high: float = 30.0  # [m/s]
    name: str = "speed"

    def __post_init__(self) -> None:
        if _number("high", self.high) <= _number("low", self.low):
            raise ValueError(f"high={self.high!r} must exceed low={self.low!r} [m/s]")

    def values(self, ctx: RewardContext) -> np.ndarray:
        return np.clip((ctx.scene.speed - self.low) / (self.high - self.low), 0.0, 1.0)

    def formula(self) -> str:
        return f"{self.name}[{self.low:g}–{self.high:g} m/s]"


@dataclass(frozen=True, repr=False)
class Crash(VehicleMetric):
    """1 if the vehicle has crashed, else 0.

    :param event_only: count only the step in which the crash happened (needs
        ``ctx.new_crashes``); by default every step while crashed counts
    """

    event_only: bool = False
    name: str = "crash"

    def values(self, ctx: RewardContext) -> np.ndarray:
        if not self.event_only:
            return ctx.scene.crashed.astype(float)
        if ctx.new_crashes.shape != (ctx.scene.count,):
            raise ValueError(
                f"Crash(event_only=True) needs ctx.new_crashes with one entry per vehicle "
                f"({ctx.scene.count}); got shape {ctx.new_crashes.shape}"
            )
        return ctx.new_crashes.astype(float)


def recent_mission_credit(ctx: RewardContext, window: float | None) -> np.ndarray:
    """(n,) credit of each vehicle's recently accomplished mission.

    A mission accomplished at ``t_a`` counts while ``t - window < t_a <= t``. Each counting
    step gets ``min(1, dt / window)``, so a mission is paid once in total over its window.

    :param window: the window [s]; None means one policy step (``ctx.dt``)
    """
    credit = np.zeros(ctx.scene.count)
    span = ctx.dt if window is None else window
    share = min(1.0, ctx.dt / span)
    now = ctx.scene.time
    for slot, accomplished in ctx.mission_times().items():
        if now - span + _TIME_TOLERANCE < accomplished <= now + _TIME_TOLERANCE:
            credit[slot] = share
    return credit


def _check_window(window: float | None) -> None:
    if window is not None and not _number("window", window) > 0:
        raise ValueError(f"window={window!r} must be None (one policy step) or positive [s]")


@dataclass(frozen=True, repr=False)
class MissionAccomplished(VehicleMetric):
    """The vehicle's own mission accomplished within the recent window (see
    :func:`recent_mission_credit`); 0 for vehicles without a mission.

    :param window: [s]; None means one policy step
    """

    window: float | None = None  # [s]
    name: str = "mission"

    def __post_init__(self) -> None:
        _check_window(self.window)

    def values(self, ctx: RewardContext) -> np.ndarray:
        return recent_mission_credit(ctx, self.window)


@dataclass(frozen=True, repr=False)
class LaneChange(RewardTerm):
    """1 if the ego's action this step is a lane change (LANE_LEFT or LANE_RIGHT), else 0."""

    name: str = "lane_change"

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        return float(int(ctx.actions[agent]) in LANE_CHANGES)
