"""Safety prioritizer: paper §7, a time-to-collision (TTC) action mask (Algorithms 2 and 3).

Algorithm 2 (is an action unsafe?). For every AV i and each meta-action a, the planner predicts
``N = horizon / step`` planning steps t_k = k * step (k = 1..N):

* the AV follows the action's target speed and target lane with highway-env's controller
  dynamics, both first order: ``v(t) = v_T + (v_0 - v_T) exp(-t / τ_a)`` with τ_a = 0.6 s and
  the lateral offset to the target lane decaying as ``exp(-t / τ_lat)`` with τ_lat = 0.6 s;
* every other vehicle j moves laterally towards its own target lane and, along its lane, as
  ``others`` says (crashed vehicles always brake as highway-env makes them, ``dv/dt = -v``):

  - ``"reactive"`` (the default): as ``"constant"``, except that a human driver j behind the AV
    in the AV's lane (a *follower*: ``x_j < x_i``, j's lane or target lane is the AV's target
    lane, and the action keeps that lane) reacts to the AV like a cautious driver: it keeps its
    speed for a reaction delay τ_r (``follower_delay``), then brakes at no more than a
    comfortable rate b (``follower_braking``) until it is no faster than the AV's planned speed
    v_i (it never accelerates), per planning step Δ = ``step``::

        v_j(t) = v_j(0)                                                   for t <= τ_r
        v_j(t + Δ) = v_j(t) - min(b · Δ_b, max(0, v_j(t) - v_i(t + Δ)))   after
        x_j(t + Δ) = x_j(t) + Δ · (v_j(t) + v_j(t + Δ)) / 2

    with Δ_b the part of the step after τ_r [s] (b in m/s², speeds in m/s, positions in m):
    the follower is responsible for the rear gap the AV opens by slowing down, as far as
    comfortable braking after a reaction delay can keep it open. Vehicles ahead, vehicles in
    another lane (a lane change's new follower included: cutting in is the AV's
    responsibility), other AVs and crashed vehicles keep the ``"constant"`` prediction, so
    front and side conflicts keep the plain TTC test;
  - ``"constant"``: constant speed (the paper's prediction; a follower never brakes);
  - ``"idm"``: everyone but the AVs follows the IDM (parameters ``idm``) behind its leader, the
    AV's predicted plan included.

Vehicle j is in the AV's path at step k when one of them enters the lane-wide band around the
other: ``|y_i(t_k) - y_j(t_k)| < (lane_width + (w_i + w_j) / 2) / 2``. For such a pair::

    gap_k  = |x_j(t_k) - x_i(t_k)| - (l_i + l_j) / 2          bumper-to-bumper gap [m]
    Δv_k   = closing speed (follower speed - leader speed)    [m/s]
    m_k    = h · (follower speed) in the lane a lane change enters, 0 elsewhere   [m]
    TTC_k  = t_k - T if gap_k <= m_k;  gap_k / Δv_k if Δv_k > 0;  inf otherwise

and the safety score of (i, a) is ``min over k and j of TTC_k`` [s], inf when nothing conflicts.
A predicted overlap scores below 0, the lower the sooner it comes: ``t_k - T`` with T the
longest plan predicted (``look_ahead + horizon``, :attr:`SafetyMask.overlap_reference`). The
mask is the same as with the paper's 0 for an overlap (every negative score is below any
threshold); what changes is the all-unsafe fallback of Algorithm 3, which picks the highest
score: where every action leads into an overlap (all scored 0 before), it now takes the one
that puts the overlap off longest instead of an arbitrary one. A lane change into a car
alongside (longitudinal overlap now, in the target lane) scores -T.

No dead ends (``look_ahead`` > 0): the AV holds a for ``look_ahead`` (the time to its next
decision), then each action b from the state predicted there, for ``horizon``; with s(a, b) the
smallest TTC over that second part, the score of a becomes ``min(score(a), max_b s(a, b))``. An
action after which no action is safe is unsafe itself.
The action is unsafe when its score is below ``threshold``; ``threshold = 0`` means no
prioritizer.

Algorithm 3 (which action to execute, given this verdict) is in
:mod:`mixedtraffic.safety.selection`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from highway_env.vehicle.controller import ControlledVehicle

from mixedtraffic.actions import (
    ACTIONS_COUNT,
    DEFAULT_TARGET_SPEEDS,
    FASTER,
    IDLE,
    LANE_LEFT,
    LANE_RIGHT,
    SLOWER,
)
from mixedtraffic.safety.kernel import ttc_scores
from mixedtraffic.scene import AV, Scene
from mixedtraffic.traffic.behaviours import EMERGENCY_BRAKING, MODERATE, DriverBehaviour
from mixedtraffic.validation import increasing_speeds, is_finite_number

__all__ = [
    "FASTER",
    "IDLE",
    "LANE_LEFT",
    "LANE_RIGHT",
    "OTHERS",
    "SLOWER",
    "SafetyAssessment",
    "SafetyMask",
]

Others = Literal["reactive", "constant", "idm"]
OTHERS: tuple[Others, ...] = ("reactive", "constant", "idm")  # the values of SafetyMask.others


@dataclass(frozen=True, eq=False)
class SafetyAssessment:
    """The mask's verdict on one scene.

    :param scores: (N, 5) minimum predicted TTC per agent and meta-action [s]; inf = no conflict
    :param mask: (N, 5) True where the action is safe (sb3-contrib's ``action_masks`` convention)
    :param threshold: the TTC threshold that made the mask [s]
    """

    scores: np.ndarray
    mask: np.ndarray
    threshold: float

    @property
    def all_unsafe(self) -> np.ndarray:
        """(N,) True for agents with no safe action (Algorithm 3 falls back on the score)."""
        return np.asarray(~self.mask.any(axis=1))


MAX_HORIZON = 60.0  # [s] the longest prediction horizon
MAX_PLANNING_STEPS = 1_000  # horizon / step at most: the (N, 5, n, K) plan grows with K


@dataclass(frozen=True)
class SafetyMask:
    """TTC safety prioritizer (paper §7, Algorithm 2) for all AVs and meta-actions at once.

    :param threshold: safe_th: an action is unsafe when its score is below it [s]; 0 disables
    :param horizon: prediction horizon [s]
    :param step: planning step [s]; the planner predicts ``steps = horizon / step`` steps
    :param target_speeds: the AVs' discrete MDPVehicle target speeds [m/s]
    :param others: prediction of the other vehicles: "reactive" (followers in the AV's lane
        brake for it after ``follower_delay`` at up to ``follower_braking``; everyone else at
        constant speed), "constant" (speed) or "idm" (see the module docstring)
    :param idm: IDM parameters used when ``others="idm"`` (desired speed from the scene)
    :param follower_delay: τ_r, reaction delay of a follower when ``others="reactive"`` [s]
    :param follower_braking: b, the most a follower brakes for the AV when ``others="reactive"``,
        a positive number [m/s²]
    :param speed_time_constant: τ_a of the AVs' speed controller [s]
    :param lateral_time_constant: τ_lat of the lane-change lateral response [s]
    :param look_ahead: the dead-end rule's first step, the time to the AV's next decision [s]
        (the env's ``1 / policy_frequency``): an action is also unsafe when, after it has been
        held that long, no action scores ``threshold`` over the next ``horizon``; 0 turns the
        rule off (the paper's one-step test)
    :param lane_change_headway: h, the room a lane change needs [s]: in the lane it enters, a
        gap below h times the follower's speed (the AV's to a car ahead, the car's to one
        behind) counts as an overlap along the whole plan; 0 = the TTC test alone
    :param compiled: score the "reactive" and "constant" predictions with the compiled kernel of
        :mod:`~mixedtraffic.safety.kernel`: the same scores as the numpy path, about 4 times
        faster, compiled on first use (about 2 s, once: it is cached on disk). False: numpy only

    >>> from mixedtraffic.actions import ACTIONS
    >>> from mixedtraffic.scene import AV, HV, make_scene
    >>> scene = make_scene([[0, 4], [45, 4]], [30, 20], [AV, HV])  # 40 m gap, closing at 10 m/s
    >>> verdict = SafetyMask(threshold=1.5).evaluate(scene)
    >>> [ACTIONS[a] for a in np.flatnonzero(verdict.mask[0])]
    ['LANE_LEFT', 'LANE_RIGHT', 'SLOWER']
    """

    threshold: float = 1.5
    horizon: float = 3.0
    step: float = 0.25
    target_speeds: tuple[float, ...] = DEFAULT_TARGET_SPEEDS
    others: Others = "reactive"
    idm: DriverBehaviour = field(default=MODERATE)
    follower_delay: float = 0.5
    follower_braking: float = 3.5
    speed_time_constant: float = ControlledVehicle.TAU_ACC
    lateral_time_constant: float = ControlledVehicle.TAU_LATERAL
    look_ahead: float = 1.0
    lane_change_headway: float = 0.5
    compiled: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.compiled, bool | np.bool_):
            raise ValueError(f"compiled={self.compiled!r} must be True or False")
        for key in ("threshold", "horizon", "step", "speed_time_constant", "lateral_time_constant"):
            value = getattr(self, key)
            allowed = ">= 0" if key == "threshold" else "> 0"
            if not is_finite_number(value) or not (
                value >= 0 and (key == "threshold" or value > 0)
            ):
                raise ValueError(f"{key}={value!r} must be a finite number {allowed} [s]")
        if self.step > self.horizon:
            raise ValueError(f"step={self.step!r} must not exceed horizon={self.horizon!r} [s]")
        if self.horizon > MAX_HORIZON or self.horizon / self.step > MAX_PLANNING_STEPS:
            raise ValueError(
                f"horizon={self.horizon!r} and step={self.step!r} must give at most "
                f"{MAX_PLANNING_STEPS} "
                f"planning steps over at most {MAX_HORIZON:g} s (memory and time grow with both)"
            )
        increasing_speeds("target_speeds", self.target_speeds)
        if not isinstance(self.others, str) or self.others not in OTHERS:
            raise ValueError(
                f"others={self.others!r} must be one of {', '.join(repr(o) for o in OTHERS)}"
            )
        if not is_finite_number(self.look_ahead) or not self.look_ahead >= 0:
            raise ValueError(f"look_ahead={self.look_ahead!r} must be a finite number >= 0 [s]")
        if (
            self.look_ahead > MAX_HORIZON
            or (self.look_ahead + self.horizon) / self.step > MAX_PLANNING_STEPS
        ):
            raise ValueError(
                f"look_ahead={self.look_ahead!r} and horizon={self.horizon!r} must give at most "
                f"{MAX_PLANNING_STEPS} planning steps of step={self.step!r} over at most "
                f"{MAX_HORIZON:g} s"
            )
        if not is_finite_number(self.follower_delay) or not self.follower_delay >= 0:
            raise ValueError(
                f"follower_delay={self.follower_delay!r} must be a finite number >= 0 [s]"
            )
        if not is_finite_number(self.follower_braking) or not self.follower_braking > 0:
            raise ValueError(
                f"follower_braking={self.follower_braking!r} must be a finite number > 0 [m/s²]"
            )
        if not is_finite_number(self.lane_change_headway) or not self.lane_change_headway >= 0:
            raise ValueError(
                f"lane_change_headway={self.lane_change_headway!r} must be a finite number >= 0 [s]"
            )

    @property
    def steps(self) -> int:
        """N_steps of Algorithm 2: how many planning steps are predicted."""
        return max(1, int(round(self.horizon / self.step)))

    @property
    def look_ahead_steps(self) -> int:
        """The dead-end rule's first step in planning steps (at least 1; 0 when it is off)."""
        return max(1, int(round(self.look_ahead / self.step))) if self.look_ahead > 0 else 0

    @property
    def overlap_reference(self) -> float:
        """T [s], the longest plan predicted (the dead-end rule's first step, rounded to planning
        steps, plus ``horizon``): an overlap predicted at t_k scores ``t_k - T`` < 0."""
        return float(self.step * (self.look_ahead_steps + self.steps))

    @property
    def enabled(self) -> bool:
        """False when ``threshold = 0`` (no prioritizer: every action is safe)."""
        return self.threshold > 0

    # -- Algorithm 2 ---------------------------------------------------------------------------

    def evaluate(self, scene: Scene) -> SafetyAssessment:
        """Score every (agent, meta-action) of ``scene`` and mask the unsafe ones.

        :param scene: the traffic snapshot
        :return: scores (N, 5) [s] and mask (N, 5), True = safe
        """
        ego = np.asarray(scene.agents, dtype=int)
        if ego.size == 0:
            empty = np.zeros((0, ACTIONS_COUNT))
            return SafetyAssessment(empty, empty.astype(bool), self.threshold)
        lane_width = scene.road.lane_width if scene.road is not None else 4.0
        t = self.step * np.arange(1, self.steps + 1)  # (K,) [s]
        lateral = _lateral_coordinate(scene, lane_width)  # (n,) [m]
        new_lane = self._action_lanes(scene, ego)  # (N, 5) target lane slot per action
        ego_x, ego_v, ego_y = self._plan_agents(scene, ego, lateral, new_lane * lane_width, t)
        scores = self._plan_scores(
            scene, ego, lateral, new_lane, ego_x, ego_v, ego_y, t, lane_width
        )
        scores[self._alongside(scene, ego, new_lane)] = -self.overlap_reference  # overlap now
        if self.look_ahead > 0:  # no dead ends: some action must stay safe at the next decision
            scores = np.minimum(
                scores, self._next_decision_scores(scene, ego, lateral, new_lane, lane_width)
            )
        # threshold 0: no prioritizer, every action safe (an overlap scores below 0)
        mask = scores >= self.threshold if self.enabled else np.ones_like(scores, dtype=bool)
        mask[scene.crashed[ego]] = True  # a crashed AV's action changes nothing
        return SafetyAssessment(scores=scores, mask=mask, threshold=self.threshold)

    def _plan_scores(
        self,
        scene: Scene,
        ego: np.ndarray,
        lateral: np.ndarray,
        new_lane: np.ndarray,
        ego_x: np.ndarray,
        ego_v: np.ndarray,
        ego_y: np.ndarray,
        t: np.ndarray,
        lane_width: float,
    ) -> np.ndarray:
        """(N, A) smallest TTC [s] of A planned paths per AV (target lanes ``new_lane`` (N, A),
        paths (N, A, K) at the times ``t`` (K,)) against the others' prediction (``lateral``:
        every vehicle's :func:`_lateral_coordinate`)."""
        oth_y = _first_order(lateral, scene.target_lane * lane_width, t, self.lateral_time_constant)
        if self.compiled and self.others != "idm":
            return self._compiled_scores(
                scene, ego, new_lane, ego_x, ego_v, ego_y, oth_y, t, lane_width
            )
        return self._scores(scene, ego, new_lane, ego_x, ego_v, ego_y, oth_y, t, lane_width)

    def _next_decision_scores(
        self,
        scene: Scene,
        ego: np.ndarray,
        lateral: np.ndarray,
        new_lane: np.ndarray,
        lane_width: float,
    ) -> np.ndarray:
        """(N, 5) the dead-end rule: for each action a, the best score of the next decision.

        Each AV holds a for ``look_ahead`` (rounded to planning steps), then takes each action b
        from the state it predicts there (b's target speed from that speed, as MDPVehicle.act;
        its lane from a's target lane: a lane change back is always allowed, another one only
        where a kept the lane and the scene allows it) and holds b for ``horizon``. The result
        for a is the largest, over b, of the smallest TTC over that second part of the path.
        """
        first = self.look_ahead_steps  # called only when look_ahead > 0
        t1 = self.step * np.arange(1, first + 1)
        x1, v1, y1 = self._plan_agents(scene, ego, lateral, new_lane * lane_width, t1)  # (N, 5, k1)
        n_agents = ego.size
        # b's target speed from the predicted speed at the decision (IDLE and lane changes keep
        # a's set-point) ...
        v_next = v1[:, :, -1]  # (N, 5)
        v_target = self._speed_targets(v_next, self._action_speeds(scene, ego))  # (N, a, b)
        # ... and b's target lane from a's
        lane_a = new_lane  # (N, 5)
        current = scene.target_lane[ego].astype(int)[:, None]
        keeps = lane_a == current
        last_slot = scene.road.lanes_count if scene.road is not None else int(scene.lane.max()) + 1
        lanes_b = np.repeat(lane_a[:, :, None], ACTIONS_COUNT, axis=2)  # (N, a, b)
        left_ok = ((keeps & scene.can_change_left[ego][:, None]) | (lane_a > current)) & (
            lane_a - 1 >= 0
        )
        right_ok = ((keeps & scene.can_change_right[ego][:, None]) | (lane_a < current)) & (
            lane_a + 1 <= last_slot
        )
        lanes_b[:, :, LANE_LEFT] = np.where(left_ok, lane_a - 1, lane_a)
        lanes_b[:, :, LANE_RIGHT] = np.where(right_ok, lane_a + 1, lane_a)
        # the second part of each path, from the predicted state at the decision
        t2 = self.step * np.arange(1, self.steps + 1)
        x2, v2 = self._speed_response(  # (N, a, b, K)
            x1[:, :, -1][:, :, None, None], v_next[:, :, None, None], v_target[..., None], t2
        )
        y2 = _first_order(
            y1[:, :, -1][:, :, None], lanes_b * lane_width, t2, self.lateral_time_constant
        )
        plans = ACTIONS_COUNT * ACTIONS_COUNT
        steps = first + t2.size

        def joined(part1: np.ndarray, part2: np.ndarray) -> np.ndarray:
            head = np.broadcast_to(
                part1[:, :, None, :], (n_agents, ACTIONS_COUNT, ACTIONS_COUNT, first)
            )
            return np.concatenate([head, part2], axis=3).reshape(n_agents, plans, steps)

        t = np.concatenate([t1, t1[-1] + t2])
        path_scores = self._plan_scores(
            scene,
            ego,
            lateral,
            lanes_b.reshape(n_agents, plans),
            joined(x1, x2),
            joined(v1, v2),
            joined(y1, y2),
            t,
            lane_width,
        )
        best: np.ndarray = path_scores.reshape(n_agents, ACTIONS_COUNT, ACTIONS_COUNT).max(axis=2)
        return best

    def _scores(
        self,
        scene: Scene,
        ego: np.ndarray,
        new_lane: np.ndarray,
        ego_x: np.ndarray,
        ego_v: np.ndarray,
        ego_y: np.ndarray,
        oth_y: np.ndarray,
        t: np.ndarray,
        lane_width: float,
    ) -> np.ndarray:
        """(N, 5) smallest TTC [s] over the other vehicles and planning steps, in numpy."""
        if self.others == "idm":
            oth_x, oth_v = self._predict_idm(scene, ego, ego_x, ego_v, ego_y, oth_y, lane_width, t)
        elif self.others == "reactive":
            oth_x, oth_v = self._predict_reactive(scene, ego, new_lane, ego_v, t)
        else:
            oth_x, oth_v = _predict_constant(scene, t)
        # pairwise arrays, shape (N, 5, n, K): AV i under action a against vehicle j at step t_k
        dx = oth_x - ego_x[:, :, None, :]
        half_lengths = 0.5 * (
            scene.length[ego][:, None, None, None] + scene.length[None, None, :, None]
        )
        gap = np.abs(dx) - half_lengths
        # room a lane change needs in the lane it enters: h times the follower's speed
        follower_speed = np.where(dx > 0, ego_v[:, :, None, :], oth_v)
        margin = np.where(
            self._entered(scene, ego, new_lane)[..., None],
            self.lane_change_headway * follower_speed,
            0.0,
        )
        closing = np.sign(dx) * (ego_v[:, :, None, :] - oth_v)
        band = 0.5 * (lane_width + 0.5 * (scene.width[ego][:, None] + scene.width[None, :]))
        in_path = np.abs(oth_y[None, None] - ego_y[:, :, None, :]) < band[:, None, :, None]
        in_path &= (np.arange(scene.count)[None, :] != ego[:, None])[:, None, :, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            ttc = np.where(closing > 0, gap / closing, np.inf)
        ttc = np.where(gap <= margin, t - self.overlap_reference, ttc)  # overlap: the sooner, lower
        scores: np.ndarray = np.where(in_path, ttc, np.inf).min(axis=(2, 3))
        return scores

    def _compiled_scores(
        self,
        scene: Scene,
        ego: np.ndarray,
        new_lane: np.ndarray,
        ego_x: np.ndarray,
        ego_v: np.ndarray,
        ego_y: np.ndarray,
        oth_y: np.ndarray,
        t: np.ndarray,
        lane_width: float,
    ) -> np.ndarray:
        """:meth:`_scores` for "reactive" and "constant", by
        :func:`~mixedtraffic.safety.kernel.ttc_scores`."""
        x_c, v_c = _predict_constant(scene, t)
        if self.others == "reactive":
            follower = self._followers(scene, ego, new_lane)
        else:
            follower = np.zeros((ego.size, new_lane.shape[1], scene.count), dtype=bool)

        def floats(array: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(array, dtype=float)

        scores: np.ndarray = ttc_scores(
            np.ascontiguousarray(ego, dtype=np.int64),
            floats(ego_x),
            floats(ego_v),
            floats(ego_y),
            floats(scene.position[:, 0]),
            floats(scene.velocity[:, 0]),
            floats(x_c),
            floats(v_c),
            floats(oth_y),
            floats(scene.length),
            floats(scene.width),
            np.ascontiguousarray(follower),
            np.ascontiguousarray(self._entered(scene, ego, new_lane)),
            floats(t),
            float(self.follower_delay),
            float(self.follower_braking),
            float(lane_width),
            float(self.overlap_reference),
            float(self.lane_change_headway),
        )
        return scores

    def _action_lanes(self, scene: Scene, ego: np.ndarray) -> np.ndarray:
        """(N, 5) target lane slot of each action; an unreachable lane change keeps the lane."""
        target = scene.target_lane[ego].astype(int)
        last_slot = scene.road.lanes_count if scene.road is not None else int(scene.lane.max()) + 1
        lanes = np.repeat(target[:, None], ACTIONS_COUNT, axis=1)
        left_ok = scene.can_change_left[ego] & (target - 1 >= 0)
        right_ok = scene.can_change_right[ego] & (target + 1 <= last_slot)
        lanes[:, LANE_LEFT] = np.where(left_ok, target - 1, target)
        lanes[:, LANE_RIGHT] = np.where(right_ok, target + 1, target)
        return lanes

    def _action_speeds(self, scene: Scene, ego: np.ndarray) -> np.ndarray:
        """(N, 5) target speed of each action [m/s], as MDPVehicle.act sets it."""
        return self._speed_targets(scene.speed[ego], scene.target_speed[ego].astype(float))

    def _speed_targets(self, speed: np.ndarray, kept: np.ndarray) -> np.ndarray:
        """(..., 5) target speed of each action [m/s] for an AV at ``speed`` with set-point
        ``kept`` (both of shape (...)): FASTER and SLOWER step from ``speed_to_index(speed)``, as
        MDPVehicle.act does; the other actions keep ``kept``."""
        speeds = np.asarray(self.target_speeds, dtype=float)
        top = speeds.size - 1
        index = np.clip(np.rint((speed - speeds[0]) / (speeds[-1] - speeds[0]) * top), 0, top)
        index = index.astype(int)
        targets = np.repeat(np.asarray(kept, dtype=float)[..., None], ACTIONS_COUNT, axis=-1)
        targets[..., FASTER] = speeds[np.minimum(index + 1, top)]
        targets[..., SLOWER] = speeds[np.maximum(index - 1, 0)]
        return targets

    def _speed_response(
        self, x0: np.ndarray, v0: np.ndarray, v_target: np.ndarray, t: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """x [m] and speed [m/s] at the times ``t`` (last axis) of the AVs' first-order speed
        controller from x0, v0 toward v_target (broadcast against each other)."""
        tau = self.speed_time_constant
        decay = np.exp(-t / tau)
        speed = v_target + (v0 - v_target) * decay
        x = x0 + v_target * t + (v0 - v_target) * tau * (1 - decay)
        return x, speed

    def _plan_agents(
        self,
        scene: Scene,
        ego: np.ndarray,
        lateral: np.ndarray,
        target_y: np.ndarray,
        t: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Predicted x [m], speed [m/s] and lateral y [m] of each AV under each action: (N, 5,
        K)."""
        v0 = scene.speed[ego][:, None, None]
        v_target = self._action_speeds(scene, ego)[:, :, None]
        x, speed = self._speed_response(scene.position[ego, 0][:, None, None], v0, v_target, t)
        y = _first_order(lateral[ego][:, None], target_y, t, self.lateral_time_constant)
        return x, speed, y

    def _alongside(self, scene: Scene, ego: np.ndarray, new_lane: np.ndarray) -> np.ndarray:
        """(N, 5) True for a lane change into a lane where a car overlaps the AV lengthwise now."""
        changes = new_lane != scene.target_lane[ego][:, None]
        overlap = np.abs(scene.position[None, :, 0] - scene.position[ego, 0][:, None]) <= 0.5 * (
            scene.length[None, :] + scene.length[ego][:, None]
        )  # (N, n)
        overlap &= np.arange(scene.count)[None, :] != ego[:, None]
        occupied = (scene.lane[None, None, :] == new_lane[:, :, None]) | (
            scene.target_lane[None, None, :] == new_lane[:, :, None]
        )  # (N, 5, n)
        return changes & (occupied & overlap[:, None, :]).any(axis=2)

    def _predict_reactive(
        self,
        scene: Scene,
        ego: np.ndarray,
        new_lane: np.ndarray,
        ego_v: np.ndarray,
        t: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Constant speed, except followers that brake for the AV: x [m], v [m/s], (N, 5, n, K).

        A follower of AV i under action a is a human-driven, uncrashed vehicle behind it
        (``x_j < x_i``) whose lane or target lane is the AV's target lane, when the action keeps
        that lane. After ``follower_delay`` it sheds speed at up to ``follower_braking`` until it
        is no faster than the AV's planned speed ``ego_v``; positions integrate the speed with
        the trapezoid rule (exact for the constant-speed part).
        """
        x_c, v_c = _predict_constant(scene, t)  # (n, K)
        n_agents, plans, n, steps = ego.size, new_lane.shape[1], scene.count, t.size
        follower = self._followers(scene, ego, new_lane)
        if not follower.any():
            shape = (n_agents, plans, n, steps)
            return np.broadcast_to(x_c, shape), np.broadcast_to(v_c, shape)
        x = np.broadcast_to(scene.position[:, 0], (n_agents, plans, n)).astype(float)
        v = np.broadcast_to(scene.velocity[:, 0], (n_agents, plans, n)).astype(float)
        xs, vs = np.empty((2, n_agents, plans, n, steps))
        previous_t = 0.0
        for k in range(steps):
            dt = t[k] - previous_t
            braking_time = np.clip(t[k] - max(previous_t, self.follower_delay), 0.0, dt)
            excess = np.maximum(0.0, v - ego_v[:, :, None, k])  # faster than the AV's plan
            new_v = v - np.minimum(self.follower_braking * braking_time, excess)
            x = x + 0.5 * (v + new_v) * dt
            v = new_v
            xs[..., k], vs[..., k] = x, v
            previous_t = t[k]
        return np.where(follower[..., None], xs, x_c), np.where(follower[..., None], vs, v_c)

    def _entered(self, scene: Scene, ego: np.ndarray, new_lane: np.ndarray) -> np.ndarray:
        """(N, A, n) whether plan a of AV i changes its lane into vehicle j's (j's lane or target
        lane is the plan's lane and neither is the AV's own target lane now)."""
        lane = scene.target_lane[ego].astype(int)[:, None, None]  # (N, 1, 1)
        plan = new_lane[:, :, None]  # (N, A, 1)
        j_lane, j_target = scene.lane[None, None, :], scene.target_lane[None, None, :]
        entered: np.ndarray = (
            (plan != lane)
            & ((j_lane == plan) | (j_target == plan))
            & (j_lane != lane)
            & (j_target != lane)
        )
        return entered

    def _followers(self, scene: Scene, ego: np.ndarray, new_lane: np.ndarray) -> np.ndarray:
        """(N, 5, n) whether vehicle j brakes for AV i under action a (see
        :meth:`_predict_reactive`)."""
        lane = scene.target_lane[ego].astype(int)  # (N,)
        keeps = new_lane == lane[:, None]  # (N, 5)
        behind = scene.position[None, :, 0] < scene.position[ego, 0][:, None]  # (N, n)
        same_lane = (scene.lane[None, :] == lane[:, None]) | (
            scene.target_lane[None, :] == lane[:, None]
        )
        human = (scene.kind != AV) & ~scene.crashed  # (n,)
        follower: np.ndarray = keeps[:, :, None] & (behind & same_lane & human[None, :])[:, None, :]
        return follower

    def _predict_idm(
        self,
        scene: Scene,
        ego: np.ndarray,
        ego_x: np.ndarray,
        ego_v: np.ndarray,
        ego_y: np.ndarray,
        oth_y: np.ndarray,
        lane_width: float,
        t: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """IDM prediction of the HVs in each (agent, plan) world: x [m], v [m/s], (N, A, n, K).

        Other AVs keep their speed; crashed vehicles brake as in highway-env (dv/dt = -v). The
        planning times ``t`` are ``step`` apart.
        """
        n_agents, plans, n, steps = ego.size, ego_x.shape[1], scene.count, t.size
        worlds = np.arange(n_agents)
        b = self.idm
        x = np.broadcast_to(scene.position[:, 0], (n_agents, plans, n)).copy()
        v = np.broadcast_to(scene.velocity[:, 0], (n_agents, plans, n)).copy()
        ys = np.broadcast_to(oth_y, (n_agents, plans, n, steps)).copy()
        ys[worlds, :, ego, :] = ego_y
        follows_idm = (scene.kind != AV) & ~scene.crashed
        desired = np.maximum(scene.target_speed, 1e-3)
        half = 0.5 * (scene.length[:, None] + scene.length[None, :])
        band = 0.5 * (lane_width + 0.5 * (scene.width[:, None] + scene.width[None, :]))
        xs, vs = np.empty((2, n_agents, plans, n, steps))
        for k in range(steps):
            y = ys[..., max(k - 1, 0)]
            ahead = x[..., None, :] - x[..., :, None]  # [.., j, m] = x_m - x_j
            leads = (ahead > 0) & (np.abs(y[..., None, :] - y[..., :, None]) < band)
            gap = np.where(leads, ahead - half, np.inf).min(axis=-1)
            leader = np.where(leads, ahead, np.inf).argmin(axis=-1)
            dv = v - np.take_along_axis(v, leader, axis=-1)
            wanted = b.min_gap + np.maximum(
                0.0, v * b.time_gap + v * dv / (2 * np.sqrt(b.acc_max * b.comfort_decel))
            )
            interaction = np.where(np.isfinite(gap), (wanted / np.maximum(gap, 0.1)) ** 2, 0.0)
            acc = b.acc_max * (1 - (np.maximum(v, 0) / desired) ** b.delta - interaction)
            acc = np.clip(acc, -max(b.comfort_decel, EMERGENCY_BRAKING), b.acc_max)
            acc = np.where(follows_idm, acc, np.where(scene.crashed, -v, 0.0))
            v = np.maximum(v + acc * self.step, 0.0)
            x = x + v * self.step
            x[worlds, :, ego] = ego_x[:, :, k]
            v[worlds, :, ego] = ego_v[:, :, k]
            xs[..., k], vs[..., k] = x, v
        return xs, vs


def _lateral_coordinate(scene: Scene, lane_width: float) -> np.ndarray:
    """Lateral position y [m] in the straight-lane frame: lane slot centre plus in-lane offset.

    Where the offset is larger than half a lane (a ramp that is not yet beside the highway),
    the vehicle is put on its slot's centre line.
    """
    centre = scene.lane * lane_width
    offset = scene.position[:, 1] - centre
    return centre + np.where(np.abs(offset) <= 0.5 * lane_width + 1e-6, offset, 0.0)


def _first_order(y0: np.ndarray, y_target: np.ndarray, t: np.ndarray, tau: float) -> np.ndarray:
    """First-order response ``y_T + (y_0 - y_T) exp(-t / τ)``, broadcast with t on a new last
    axis."""
    y0, y_target = np.broadcast_arrays(np.asarray(y0, float), np.asarray(y_target, float))
    return y_target[..., None] + (y0 - y_target)[..., None] * np.exp(-t / tau)


def _predict_constant(scene: Scene, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constant-speed prediction along the lanes, x [m] and v [m/s] of shape (n, K).

    Crashed vehicles brake as highway-env makes them (dv/dt = -v).
    """
    v0 = scene.velocity[:, 0][:, None]
    crashed = scene.crashed[:, None]
    x = scene.position[:, 0][:, None] + np.where(crashed, v0 * (1 - np.exp(-t)), v0 * t)
    v = np.where(crashed, v0 * np.exp(-t), v0 * np.ones_like(t))
    return x, v
