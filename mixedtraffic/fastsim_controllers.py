"""The vehicles' controllers as kernels over all vehicles, for :mod:`mixedtraffic.fastsim`.

- :func:`steering_control`: ControlledVehicle.steering_control, the lateral position then heading
  controller: ``heading_ref = lane heading at (s + speed TAU_PURSUIT) + clip(arcsin(clip(
  -KP_LATERAL r / speed, -1, 1)), -pi/4, pi/4)`` [rad], ``slip = arcsin(clip(LENGTH / 2 / speed
  KP_HEADING wrap(heading_ref - heading), -1, 1))``, ``steering = clip(arctan(2 tan(slip)),
  -MAX_STEERING_ANGLE, MAX_STEERING_ANGLE)`` [rad];
- :func:`idm_acceleration`: IDMVehicle.act's longitudinal command [m/s²],
  ``a = COMFORT_ACC_MAX (1 - (v / v0)^DELTA - (d* / d)^2)`` (gap ``d`` to the front vehicle) with
  ``d* = DISTANCE_WANTED + v TIME_WANTED + v dv / (2 sqrt(COMFORT_ACC_MAX * -COMFORT_ACC_MIN))``,
  the smaller of the current and target lane's while changing lane, clipped to +-ACC_MAX;
- :func:`vehicle_params`: the per-vehicle constants they read, as arrays and lists.

Each applies highway-env's float operations in highway-env's order, so the results are identical.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mixedtraffic.fastsim_frame import _Frame
from mixedtraffic.fastsim_lanes import LaneTable

__all__ = ["idm_acceleration", "steering_control", "vehicle_params"]


def vehicle_params(vehicles: list[Any], is_idm: np.ndarray) -> dict[str, Any]:
    """The controllers' constants of ``vehicles`` (``is_idm``: which drive with IDM/MOBIL), by name."""

    def attr(name: str, default: float = 0.0) -> np.ndarray:
        return np.array([float(getattr(v, name, default)) for v in vehicles])

    params = {
        "is_idm": is_idm,
        "idm": np.flatnonzero(is_idm),
        "length": attr("LENGTH"),
        "kp_a": attr("KP_A"),
        "kp_lateral": attr("KP_LATERAL"),
        "kp_heading": attr("KP_HEADING"),
        "tau_pursuit": attr("TAU_PURSUIT"),
        "max_steering": attr("MAX_STEERING_ANGLE"),
        "max_speed": attr("MAX_SPEED"),
        "min_speed": attr("MIN_SPEED"),
        "acc_comfort": attr("COMFORT_ACC_MAX"),
        "dec_comfort": attr("COMFORT_ACC_MIN"),
        "acc_max": attr("ACC_MAX"),
        "distance_wanted": attr("DISTANCE_WANTED"),
        "time_wanted": attr("TIME_WANTED"),
        "delta": attr("DELTA", 4.0),
        "diagonal": attr("diagonal"),
        "columns": np.arange(len(vehicles)),
        "size": np.array([[float(v.diagonal), v.LENGTH / 2, v.WIDTH / 2] for v in vehicles]).reshape(-1, 3),
    }
    params["half_length"] = params["length"] / 2
    params["is_idm_list"] = is_idm.tolist()
    params["idm_list"] = params["idm"].tolist()
    params["acc_max_list"] = params["acc_max"].tolist()
    params["minus_kp_lateral"] = -params["kp_lateral"]
    params["minus_max_steering"] = -params["max_steering"]
    for name in ("tau_pursuit", "minus_kp_lateral", "kp_heading", "half_length", "max_speed", "min_speed"):
        params[name + "_list"] = params[name].tolist()
    ab = -params["acc_comfort"] * params["dec_comfort"]
    params["idm_table"] = np.stack(
        [params["acc_comfort"], params["delta"], params["distance_wanted"], params["time_wanted"], 2 * np.sqrt(ab)]
    )
    params["idm_lists"] = params["idm_table"].tolist()
    return params


def steering_control(
    table: LaneTable,
    frame: _Frame,
    params: dict[str, Any],
    targets: list[int],
    speed: list[float],
    heading: np.ndarray,
) -> np.ndarray:
    """ControlledVehicle.steering_control for all vehicles [rad] (np.clip as maximum then minimum).

    The arithmetic on Python floats, in highway-env's order; the trigonometry with numpy's own
    functions, on arrays.
    """
    s_lists, r_lists = frame.s_lists(), frame.r_lists()
    lane_heading, straight = table.heading_list, table.straight_list
    tau, minus_kp_lateral = params["tau_pursuit_list"], params["minus_kp_lateral_list"]
    heading_list = heading.tolist()
    future_heading, not_zero_speed, commands, curved = [], [], [], []
    for k, (t, v) in enumerate(zip(targets, speed, strict=True)):
        if straight[t]:
            future_heading.append(lane_heading[t])
        else:
            future_heading.append(0.0)
            curved.append(k)
        if not abs(v) > 1e-2:  # not_zero
            v = 1e-2 if v >= 0 else -1e-2
        not_zero_speed.append(v)
        command = minus_kp_lateral[k] * r_lists[t][k] / v
        if command < -1:
            command = -1
        if command > 1:
            command = 1
        commands.append(command)
    if curved:  # lane.heading_at(s + speed * TAU_PURSUIT)
        ids = np.array([targets[k] for k in curved])
        ahead = np.array([s_lists[targets[k]][k] + speed[k] * tau[k] for k in curved])
        for k, h in zip(curved, table.heading_at(ids, ahead).tolist(), strict=True):
            future_heading[k] = h
    heading_command = np.arcsin(np.array(commands, dtype=float)).tolist()
    kp_heading, half_length = params["kp_heading_list"], params["half_length_list"]
    quarter, pi, two_pi = np.pi / 4, np.pi, 2 * np.pi
    slips = []
    for k, command in enumerate(heading_command):
        if -quarter > command:
            command = -quarter
        if quarter < command:
            command = quarter
        heading_ref = future_heading[k] + command
        heading_rate_command = kp_heading[k] * (((heading_ref - heading_list[k] + pi) % two_pi) - pi)
        slip = half_length[k] / not_zero_speed[k] * heading_rate_command
        if slip < -1:
            slip = -1
        if slip > 1:
            slip = 1
        slips.append(slip)
    slip_angle = np.arcsin(np.array(slips, dtype=float))
    steering = np.maximum(np.arctan(2 * np.tan(slip_angle)), params["minus_max_steering"])
    return np.minimum(steering, params["max_steering"])


def idm_acceleration(
    table: LaneTable,
    frame: _Frame,
    params: dict[str, Any],
    drivers: list[int],
    current: list[int],
    targets: list[int],
    own_lane: list[int],
    speed: list[float],
    target_speed: list[float],
    cos_sin: tuple[list[float], list[float]],
    objects: list[Any],
) -> list[float]:
    """IDMVehicle.act's longitudinal command for ``drivers`` [m/s²], in drivers' order.

    One IDM evaluation for every (driver, current lane) and (changing driver, target lane), on
    Python floats with highway-env's operations in its order (a few dozen evaluations: numpy's
    per-call cost would dominate); only the powers go through numpy's own ``np.power``.
    """
    changing = [k for k in drivers if current[k] != targets[k]]
    egos = drivers + changing
    fronts = frame.fronts([current[k] for k in drivers] + [targets[k] for k in changing], egos)
    cos, sin = cos_sin
    everyone_speed = speed + [float(o.speed) for o in objects] if objects else speed
    acc_comfort, delta, distance_wanted, time_wanted, two_sqrt_ab = params["idm_lists"]
    low, high = table.limit_low_list, table.limit_high_list
    s = frame.s_lists()
    bases, exponents, ratios = [], [], []
    for e, f in zip(egos, fronts, strict=True):
        lane = own_lane[e]
        wanted, bound = target_speed[e], low[lane]  # np.clip on limited lanes, as np.maximum/minimum
        if bound > wanted:
            wanted = bound
        bound = high[lane]
        if bound < wanted:
            wanted = bound
        wanted = abs(wanted)
        if not wanted > 1e-2:  # abs(not_zero(wanted))
            wanted = 1e-2
        v = speed[e]
        bases.append((0.0 if v < 0 else v) / wanted)
        exponents.append(delta[e])
        if f >= 0:
            row = s[lane]
            gap = row[f] - row[e]
            ce, se, vf = cos[e], sin[e], everyone_speed[f]
            dv = (v * ce - vf * cos[f]) * ce + (v * se - vf * sin[f]) * se
            d_star = distance_wanted[e] + v * time_wanted[e] + v * dv / two_sqrt_ab[e]
            if not abs(gap) > 1e-2:  # not_zero
                gap = 1e-2 if gap >= 0 else -1e-2
            ratios.append(d_star / gap)
    free = np.power(np.array(bases), np.array(exponents)).tolist()
    interaction = np.power(np.array(ratios), 2).tolist() if ratios else []
    acceleration, q = [], 0
    for e, f, power in zip(egos, fronts, free, strict=True):
        comfort = acc_comfort[e]
        a = comfort * (1 - power)
        if f >= 0:
            a = a - comfort * interaction[q]
            q += 1
        acceleration.append(a)
    n_drivers = len(drivers)
    if changing:
        at_of = {k: at for at, k in enumerate(drivers)}
        for extra, k in enumerate(changing, start=n_drivers):
            at = at_of[k]
            on_target, on_current = acceleration[extra], acceleration[at]
            acceleration[at] = on_target if on_target < on_current else on_current
    acc_max = params["acc_max_list"]
    out = []
    for k, a in zip(drivers, acceleration[:n_drivers], strict=True):
        limit = acc_max[k]
        bound = -limit  # np.maximum then np.minimum: a NaN stays
        if bound > a:
            a = bound
        if limit < a:
            a = limit
        out.append(a)
    return out
