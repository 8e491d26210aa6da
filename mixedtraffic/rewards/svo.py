"""Per-agent decentralised rewards, paper §5 (eq. decentralized reward), as composable terms.

Each AV i gets::

    R_i = cos φ · r_i + sin φ · [ Σ_j r^AV_ij + Σ_k r^HV_ik + Σ_v r^M_iv ]

    r_i     = Σ_m ω_m x_m                        ego utility (speed, crash, lane change, mission)
    r^HV_ik = W / d̂_ik^λ · u_k                   Sympathy, observed HVs k (mission HV included)
    r^AV_ij = W / d̂_ij^λ · u_j                   Cooperation, the other observed AVs j
    r^M_iv  = w / d̂_iv^μ  if v's mission was accomplished in the recent window (and, with
                         the default credit="follower", i is v's AV follower), else 0
    u_k     = Σ_m ω_m x_m of vehicle k           (default: speed - 5 · crash)
    d̂       = max(d, d_0) / d_0                  distance in units of the floor d_0 = 5 m

d is the centre-to-centre distance [m]. Only vehicles within ``perception_range`` (100 m) of
the ego count. Flooring at d_0 keeps the weights finite and at most W (or w) when two vehicles
touch; a vehicle at 2 d_0 weighs W / 2^λ. φ is the social value orientation in [0, π/2].

Mission credit. In the paper's form (``MissionBonus(credit="nearby")``) the bonus pays every AV
near the mission vehicle when the mission is accomplished, so an AV escorting it alongside earns
it and the AV that dropped back to open the gap (tens of metres behind by then) earns little:
measured on scripted AVs, blocking then out-earns gap opening at every φ. The default social
sum therefore credits the mission vehicle's *AV follower* (``credit="follower"``, see
:func:`mission_follower`): on the step the mission is accomplished, the nearest AV behind the
mission vehicle in the lane it entered or the lane it left, the one that held the traffic back;
it earns ``w`` (μ = 0) wherever it is within 100 m. It reads only ``ctx.scene`` and
``ctx.previous_scene``, which the env already passes: nothing new is needed from the env.
The defaults (w = 200, μ = 0, follower credit, sympathy and cooperation averaged) were chosen by the
discounted
returns of scripted AVs; see :data:`DEFAULT_MISSION_WEIGHT`.

With ``average=True`` the two utility terms divide by the number of vehicles they sum over
(W_k = W / |observed|), so that an AV does not earn sympathy just by having more vehicles around
it; :func:`social_sum` builds the social sum with these parameters.

The env builds one :class:`RewardContext` per policy step and calls ``reward(ctx, agent)`` for
each AV; ``reward.decompose(ctx, agent)`` gives every term's value for ``info["reward_terms"]``.

A term of your own, here a comfort penalty on harsh braking, composes with the rest:

>>> from dataclasses import dataclass
>>> @dataclass(frozen=True, repr=False)
... class HarshBraking(RewardTerm):
...     threshold: float = 3.0  # [m/s²] deceleration above which the step is penalised
...     name: str = "harsh_braking"
...
...     def __call__(self, ctx: RewardContext, agent: int) -> float:
...         return float(-ctx.acceleration[ctx.agent_slot(agent)] > self.threshold)
>>> reward = default_reward() - 0.5 * HarshBraking()
>>> from mixedtraffic.scene import make_scene
>>> before = make_scene([[0.0, 0.0], [30.0, 0.0]], [25.0, 25.0], [0, 1])
>>> after = make_scene([[24.0, 0.0], [55.0, 0.0]], [20.0, 25.0], [0, 1])
>>> ctx = RewardContext(scene=after, actions=np.array([4]), previous_scene=before)
>>> reward.decompose(ctx, 0)["harsh_braking"]
-0.5
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mixedtraffic.actions import LANE_CHANGES as LANE_CHANGE_ACTIONS  # exported under this name
from mixedtraffic.rewards.terms import (
    Crash,
    LaneChange,
    MissionAccomplished,
    RewardContext,
    RewardTerm,
    Scaled,
    Speed,
    Sum,
    VehicleMetric,
    _check_window,
    _number,
    recent_mission_credit,
)
from mixedtraffic.scene import AV, HV, KIND_NAMES, MISSION

__all__ = [
    "check_degrees",
    "DEFAULT_MISSION_WEIGHT",
    "DEFAULT_PHI",
    "LANE_CHANGE_ACTIONS",
    "Cooperation",
    "Crash",
    "LaneChange",
    "MissionAccomplished",
    "MissionBonus",
    "RewardContext",
    "RewardTerm",
    "SVOReward",
    "Scaled",
    "Speed",
    "Sum",
    "Sympathy",
    "VehicleMetric",
    "default_ego_utility",
    "default_reward",
    "default_social",
    "default_vehicle_utility",
    "social_sum",
]

DEFAULT_PHI = math.pi / 4  # [rad] 45°, between egoistic (0) and altruistic (π/2)


def default_vehicle_utility() -> RewardTerm:
    """u_k, the utility of another vehicle in the social terms: ``speed - 5 · crash``."""
    return Speed() - 5.0 * Crash()


def default_ego_utility() -> RewardTerm:
    """r_i: ``speed - 5 · crash - 0.05 · lane_change + 10 · mission``."""
    return Speed() - 5.0 * Crash() - 0.05 * LaneChange() + 10.0 * MissionAccomplished()


@dataclass(frozen=True, repr=False, kw_only=True)
class _DistanceWeighted(RewardTerm):
    """Shared geometry of the social terms: observed vehicles and floored distances.

    :param perception_range: only vehicles within this distance of the ego count [m]
    :param distance_floor: d_0; distances are floored at it and measured in its units [m]
    :param kinds: vehicle kinds summed over (AV, HV, MISSION from :mod:`mixedtraffic.scene`)
    """

    perception_range: float = 100.0  # [m]
    distance_floor: float = 5.0  # [m]
    kinds: tuple[int, ...] = (AV, HV, MISSION)

    def __post_init__(self) -> None:
        for key in ("perception_range", "distance_floor"):
            if not _number(key, getattr(self, key)) > 0:
                raise ValueError(f"{key}={getattr(self, key)!r} must be positive [m]")
        if not self.kinds or any(k not in (AV, HV, MISSION) for k in self.kinds):
            raise ValueError(f"kinds={self.kinds!r} must list some of AV=0, HV=1, MISSION=2")

    def observed(self, ctx: RewardContext, agent: int) -> tuple[np.ndarray, np.ndarray]:
        """Slots of the observed vehicles of the wanted kinds (the ego excluded) and their
        floored distances d̂ (in units of ``distance_floor``)."""
        distance = ctx.distances(agent)
        wanted = np.zeros(3, dtype=bool)
        wanted[list(self.kinds)] = True
        mask = (distance <= self.perception_range) & wanted[ctx.scene.kind]
        mask[ctx.agent_slot(agent)] = False
        slots = np.flatnonzero(mask)
        return slots, np.maximum(distance[slots], self.distance_floor) / self.distance_floor

    def _where(self) -> str:
        kinds = (
            "any"
            if set(self.kinds) == {AV, HV, MISSION}
            else ",".join(KIND_NAMES[k].upper() for k in self.kinds)
        )
        return f"{kinds}≤{self.perception_range:g}m"


@dataclass(frozen=True, repr=False, kw_only=True)
class _SocialUtility(_DistanceWeighted):
    """Σ_k W / d̂_k^λ · u_k over observed vehicles.

    :param utility: u_k, a per-vehicle metric (sums and multiples of Speed, Crash, ...)
    :param importance: W, the weight of a vehicle
    :param distance_exponent: λ (dimensionless)
    :param average: divide by the number of observed vehicles, that is W_k = W / |observed|: the
        term is then their mean, and an AV earns nothing for having more vehicles around it
    """

    utility: RewardTerm = default_vehicle_utility()
    importance: float = 1.0
    distance_exponent: float = 1.0
    average: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        _number("importance", self.importance)
        if _number("distance_exponent", self.distance_exponent) < 0:
            raise ValueError(f"distance_exponent={self.distance_exponent!r} must be >= 0")
        if not isinstance(self.average, bool):
            raise ValueError(f"average={self.average!r} must be True or False")
        if not isinstance(self.utility, RewardTerm) or not self.utility.per_vehicle:
            raise ValueError(
                f"utility={self.utility!r} must be built from per-vehicle metrics (Speed, Crash, "
                "MissionAccomplished, or a VehicleMetric of your own); LaneChange is ego-only"
            )

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        slots, d_hat = self.observed(ctx, agent)
        if slots.size == 0:
            return 0.0
        u = ctx.per_vehicle_values(self.utility)[slots]
        total = float(np.sum(self.importance / d_hat**self.distance_exponent * u))
        return total / slots.size if self.average else total

    def formula(self) -> str:
        return (
            f"{self.name}({'mean' if self.average else 'Σ'}_{self._where()} "
            f"{self.importance:g}/d̂^{self.distance_exponent:g}"
            f"·({self.utility.formula()}); d₀={self.distance_floor:g} m)"
        )


@dataclass(frozen=True, repr=False, kw_only=True)
class Sympathy(_SocialUtility):
    """r^HV: Σ over observed HVs k (the mission HV included) of W / d̂_ik^λ · u_k."""

    kinds: tuple[int, ...] = (HV, MISSION)
    name: str = "sympathy"


@dataclass(frozen=True, repr=False, kw_only=True)
class Cooperation(_SocialUtility):
    """r^AV: Σ over the other observed AVs j of W / d̂_ij^λ · u_j."""

    kinds: tuple[int, ...] = (AV,)
    name: str = "cooperation"


MISSION_CREDITS = ("nearby", "follower")


def mission_follower(ctx: RewardContext, slot: int) -> np.ndarray:
    """(n,) True for the AV that follows mission vehicle ``slot`` in the lanes of its manoeuvre:
    the nearest AV behind it (smaller x) in the lane it is in now or in the lane it was in one
    policy step before (``ctx.previous_scene``: the lane it left, when it changed lane in this
    step); all False when there is none.

    In merge, on the step the mission is accomplished, that is the nearest AV behind it in the
    rightmost highway lane: the one that dropped back to open the gap (HVs may sit between
    them); in exit, the nearest AV behind it in the rightmost highway lane it leaves.
    """
    scene = ctx.scene
    lanes = {int(scene.lane[slot])}
    before = ctx.previous_scene
    if before is not None:
        index = {vid: i for i, vid in enumerate(before.ids)}
        if scene.ids[slot] in index:
            lanes.add(int(before.lane[index[scene.ids[slot]]]))
    x = scene.position[:, 0]
    candidates = np.flatnonzero(
        (x < x[slot]) & np.isin(scene.lane, list(lanes)) & (scene.kind == AV)
    )
    result = np.zeros(scene.count, dtype=bool)
    if candidates.size:
        result[candidates[np.argmax(x[candidates])]] = True
    return result


def _follower(ctx: RewardContext, slot: int) -> np.ndarray:
    """:func:`mission_follower`, computed once per context (the N agents of a step share it)."""
    result: np.ndarray = ctx.cached(("mission_follower", slot), lambda: mission_follower(ctx, slot))
    return result


@dataclass(frozen=True, repr=False, kw_only=True)
class MissionBonus(_DistanceWeighted):
    """r^M: Σ over observed vehicles v whose mission was accomplished in the recent window of
    w / d̂_iv^μ, paid once per mission (see :func:`recent_mission_credit`).

    Who is credited (``credit``):

    - ``"nearby"`` (the paper's form): every observed AV, by its distance to the mission vehicle
      when the mission is accomplished. It pays the AVs *near* the mission vehicle as it merges,
      so an AV escorting it alongside earns it and the AV that dropped back to open the gap
      (tens of metres behind by then) earns little.
    - ``"follower"``: only the mission vehicle's AV follower (see :func:`mission_follower`):
      the nearest AV behind it in the lane it entered or the lane it left in that step, the one
      that held the traffic back to open the gap. An AV ahead of it, beside it in another lane
      or further back earns nothing. d̂ is still its distance, so with μ > 0 a follower that
      dropped back far earns less (the default social sum uses μ = 0 with this credit). It
      needs nothing beyond ``ctx.scene`` and ``ctx.previous_scene``, which the env passes.

    :param weight: w, the importance of a mission
    :param distance_exponent: μ (dimensionless)
    :param window: [s]; None means one policy step (the step the mission is accomplished)
    :param credit: ``"nearby"`` or ``"follower"`` (see above)
    """

    weight: float = 10.0
    distance_exponent: float = 1.0
    window: float | None = None  # [s]
    credit: str = "nearby"
    name: str = "mission_bonus"

    def __post_init__(self) -> None:
        super().__post_init__()
        _number("weight", self.weight)
        if _number("distance_exponent", self.distance_exponent) < 0:
            raise ValueError(f"distance_exponent={self.distance_exponent!r} must be >= 0")
        _check_window(self.window)
        if self.credit not in MISSION_CREDITS:
            raise ValueError(f"credit={self.credit!r} must be one of {MISSION_CREDITS}")

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        if not ctx.mission_times():
            return 0.0
        slots, d_hat = self.observed(ctx, agent)
        credit = ctx.cached(
            ("mission", self.window), lambda: recent_mission_credit(ctx, self.window)
        )
        credit = credit[slots]
        if self.credit == "follower":  # only missions whose AV follower is the ego
            ego = ctx.agent_slot(agent)
            follows = [
                bool(c) and bool(_follower(ctx, int(v))[ego])
                for v, c in zip(slots, credit, strict=True)
            ]
            credit = credit * np.asarray(follows, dtype=float)
        return float(np.sum(self.weight / d_hat**self.distance_exponent * credit))

    def formula(self) -> str:
        window = "1 step" if self.window is None else f"{self.window:g} s"
        who = "" if self.credit == "nearby" else ", AV follower"
        return (
            f"{self.name}(Σ_{self._where()} {self.weight:g}/d̂^{self.distance_exponent:g}"
            f"·accomplished[{window}{who}]; d₀={self.distance_floor:g} m)"
        )


DEFAULT_MISSION_WEIGHT = 200.0
"""w of the default social sum (with μ = 0 and ``credit="follower"``: the mission vehicle's AV
follower earns w once, on the step the mission is accomplished).

Chosen by the mean discounted (γ = 0.95) return per AV of scripted AVs before any learning
(default mask, moderate mission driver, 50 seeded episodes per cell; ``python
benchmarks/cooperation.py`` prints the same returns). At φ = 45°, aggressive HVs, merge: GapOpening
20.7 [19.4,
21.9], Yielding 15.9 [13.4, 18.4] against Escorting 10.1 [7.3, 12.9], DrivingFast 8.2 [6.1,
10.4], Blocking 6.3 [6.3, 6.3]; exit: GapOpening 22.9, Yielding 19.7 against 6.1, 3.8, 5.3. At
φ = 0 the order reverses (merge: Blocking 7.05, DrivingFast 4.85, Escorting 2.82 against
GapOpening 1.31 and Yielding 0.17), since r_i holds no mission term for an AV. With the paper's
credit (``"nearby"``, μ = 1) and sums, Blocking out-earns both cooperative policies at 45° in
merge (15.6 against 12.7 and 11.3). w = 100 makes the 45° order hold with smaller margins
(Yielding and Escorting overlap); larger w only scales the mission's share."""


def default_social() -> RewardTerm:
    """The social sum, ``social_sum()``: ``Cooperation(average=True) + Sympathy(average=True) +
    MissionBonus(weight=200, distance_exponent=0, credit="follower")``."""
    return social_sum()


def social_sum(
    *,
    importance: float = 1.0,
    distance_exponent: float = 1.0,
    average: bool = True,
    mission_weight: float = DEFAULT_MISSION_WEIGHT,
    mission_exponent: float = 0.0,
    mission_range: float = 100.0,
    mission_credit: str = "follower",
) -> RewardTerm:
    """``Cooperation + Sympathy + MissionBonus`` with the parameters a study varies.

    :param importance: W of both utility terms
    :param distance_exponent: λ of both utility terms
    :param average: both utility terms are means over the observed vehicles (see ``Sympathy``);
        the default, so that sympathy does not pay for having many HVs near (False: the paper's
        plain sums)
    :param mission_weight: w of the mission bonus
    :param mission_exponent: μ of the mission bonus (0: the follower earns w wherever it is
        within ``mission_range``; the paper's form, ``mission_credit="nearby"``, used 1)
    :param mission_range: how far from the AV an accomplished mission still pays [m]
    :param mission_credit: who earns the mission bonus, ``"nearby"`` or ``"follower"`` (see
        :class:`MissionBonus`)
    """
    return (
        Cooperation(importance=importance, distance_exponent=distance_exponent, average=average)
        + Sympathy(importance=importance, distance_exponent=distance_exponent, average=average)
        + MissionBonus(
            weight=mission_weight,
            distance_exponent=mission_exponent,
            perception_range=mission_range,
            credit=mission_credit,
        )
    )


def check_degrees(degrees: float, name: str = "degrees") -> None:
    """The one check of an SVO angle given in degrees: a number in [0, 90] (``SVOReward`` checks
    its radians on construction).

    :raises ValueError: naming ``name`` and the allowed range
    """
    if isinstance(degrees, bool) or not isinstance(degrees, int | float) or not 0 <= degrees <= 90:
        raise ValueError(f"{name}={degrees!r} must be an angle in degrees in [0, 90]")


@dataclass(frozen=True, repr=False)
class SVOReward(RewardTerm):
    """``R_i = cos φ · ego + sin φ · social``, the social value orientation combination.

    :param phi: φ, the SVO angle [rad] in [0, π/2]: 0 egoistic, π/2 altruistic
    :param ego: r_i, the ego utility
    :param social: the social sum
    """

    phi: float = DEFAULT_PHI  # [rad]
    ego: RewardTerm = default_ego_utility()
    social: RewardTerm = default_social()
    name: str = "svo"

    def __post_init__(self) -> None:
        phi = self.phi
        if isinstance(phi, bool) or not isinstance(phi, int | float) or not 0 <= phi <= math.pi / 2:
            raise ValueError(
                f"phi={phi!r} must be an angle in radians in [0, π/2] = [0, {math.pi / 2:.6f}]; "
                "use SVOReward.from_degrees for degrees in [0, 90]"
            )
        for key in ("ego", "social"):
            if not isinstance(getattr(self, key), RewardTerm):
                raise ValueError(f"{key}={getattr(self, key)!r} must be a RewardTerm")

    @classmethod
    def from_degrees(cls, degrees: float, **terms: RewardTerm) -> SVOReward:
        """An SVOReward with φ given in degrees in [0, 90].

        :param degrees: φ [°]
        :param terms: ``ego=``, ``social=`` (and ``name=``) as for the constructor
        """
        check_degrees(degrees)
        phi = math.pi / 2 if degrees == 90 else math.radians(degrees)
        return cls(phi, **terms)  # type: ignore[arg-type]

    @property
    def phi_degrees(self) -> float:
        """φ [°]."""
        return math.degrees(self.phi)

    @property
    def weights(self) -> tuple[float, float]:
        """(cos φ, sin φ), exactly (1, 0) at φ = 0 and (0, 1) at φ = π/2."""
        if self.phi == 0:
            return 1.0, 0.0
        if self.phi == math.pi / 2:
            return 0.0, 1.0
        return math.cos(self.phi), math.sin(self.phi)

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        c, s = self.weights
        return c * ctx.value(self.ego, agent) + s * ctx.value(self.social, agent)

    def decompose(self, ctx: RewardContext, agent: int) -> dict[str, float]:
        """``ego/<term>`` and ``social/<term>`` (weighted values inside r_i and inside the social
        sum), ``ego`` (r_i, their sum), ``social`` (the social sum) and ``<name>`` (R_i; equal to
        ``self(ctx, agent)`` up to rounding)."""
        ego, social = self.ego.decompose(ctx, agent), self.social.decompose(ctx, agent)
        parts = {f"ego/{key}": value for key, value in ego.items()}
        parts.update({f"social/{key}": value for key, value in social.items()})
        c, s = self.weights
        r_ego, r_social = sum(ego.values()), sum(social.values())
        parts.update({"ego": r_ego, "social": r_social, self.name: c * r_ego + s * r_social})
        return parts

    def formula(self) -> str:
        deg = f"{self.phi_degrees:.4g}°"
        return f"cos({deg})·[{self.ego.formula()}] + sin({deg})·[{self.social.formula()}]"


def default_reward() -> SVOReward:
    """The env's default reward: ``SVOReward(π/4, default_ego_utility(), default_social())``."""
    return SVOReward()
