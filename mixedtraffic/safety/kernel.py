"""The compiled TTC scoring of :class:`~mixedtraffic.safety.SafetyMask` (Algorithm 2).

:func:`ttc_scores` computes, for every AV i and meta-action a, the smallest time-to-collision
over the other vehicles j and the planning steps t_k, with the "reactive" (or "constant")
prediction of the others: followers integrate their braking step by step, everyone else takes
the constant-speed path given. It does in one pass, without the (N, 5, n, K) temporaries, what
the numpy path of :meth:`SafetyMask.evaluate` does with them. Only arithmetic, ``abs``,
``min`` and ``max`` happen here (the ``exp`` of the paths stays in numpy), in the numpy path's
order, so both give the same scores.

The kernel is compiled by numba on first use and cached on disk.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["ttc_scores"]


@numba.njit(cache=True)
def ttc_scores(
    ego: np.ndarray,
    ego_x: np.ndarray,
    ego_v: np.ndarray,
    ego_y: np.ndarray,
    position_x: np.ndarray,
    speed_x: np.ndarray,
    constant_x: np.ndarray,
    constant_v: np.ndarray,
    other_y: np.ndarray,
    length: np.ndarray,
    width: np.ndarray,
    follower: np.ndarray,
    entered: np.ndarray,
    t: np.ndarray,
    follower_delay: float,
    follower_braking: float,
    lane_width: float,
    overlap_reference: float,
    lane_change_headway: float,
) -> np.ndarray:  # pragma: no cover  (compiled; tests compare it with the numpy path)
    """(N, 5) smallest TTC [s] of each AV and action over all vehicles and planning steps
    (``t_k - overlap_reference`` at a step where they overlap).

    :param ego: (N,) vehicle slots of the AVs
    :param ego_x: (N, 5, K) planned x of each AV under each action [m]
    :param ego_v: (N, 5, K) planned speed [m/s]
    :param ego_y: (N, 5, K) planned lateral coordinate [m]
    :param position_x: (n,) current x of every vehicle [m]
    :param speed_x: (n,) current longitudinal speed [m/s]
    :param constant_x: (n, K) constant-speed x path of every vehicle [m]
    :param constant_v: (n, K) its speeds [m/s]
    :param other_y: (n, K) predicted lateral coordinate of every vehicle [m]
    :param length: (n,) vehicle lengths [m]
    :param width: (n,) vehicle widths [m]
    :param follower: (N, 5, n) whether vehicle j brakes for AV i under action a
    :param entered: (N, 5, n) whether action a changes AV i's lane into vehicle j's
    :param t: (K,) planning times [s]
    :param follower_delay: reaction delay of a follower [s]
    :param follower_braking: the most a follower brakes [m/s²]
    :param lane_width: lane width [m]
    :param overlap_reference: T [s]: a step t_k at which the two overlap scores t_k - T
    :param lane_change_headway: h [s]: with ``entered``, a gap below h times the follower's
        speed counts as an overlap
    """
    agents, actions, steps = ego_x.shape
    count = position_x.size
    scores = np.full((agents, actions), np.inf)
    for i in range(agents):
        e = ego[i]
        for a in range(actions):
            best = np.inf
            for j in range(count):
                if j == e:
                    continue
                band = 0.5 * (lane_width + 0.5 * (width[e] + width[j]))
                half_lengths = 0.5 * (length[e] + length[j])
                brakes = follower[i, a, j]
                room = lane_change_headway if entered[i, a, j] else 0.0
                x, v, previous_t = position_x[j], speed_x[j], 0.0
                for k in range(steps):
                    if brakes:  # trapezoid integration of the braking follower
                        dt = t[k] - previous_t
                        braking_time = min(max(t[k] - max(previous_t, follower_delay), 0.0), dt)
                        excess = max(0.0, v - ego_v[i, a, k])
                        new_v = v - min(follower_braking * braking_time, excess)
                        x = x + 0.5 * (v + new_v) * dt
                        v = new_v
                        previous_t = t[k]
                        x_k, v_k = x, v
                    else:
                        x_k, v_k = constant_x[j, k], constant_v[j, k]
                    if not abs(other_y[j, k] - ego_y[i, a, k]) < band:
                        continue
                    dx = x_k - ego_x[i, a, k]
                    gap = abs(dx) - half_lengths
                    margin = room * (ego_v[i, a, k] if dx > 0 else v_k)
                    if gap <= margin:  # an overlap: negative, lower the sooner
                        ttc = t[k] - overlap_reference
                    else:
                        closing = np.sign(dx) * (ego_v[i, a, k] - v_k)
                        ttc = gap / closing if closing > 0 else np.inf
                    best = min(best, ttc)
            scores[i, a] = best
    return scores
