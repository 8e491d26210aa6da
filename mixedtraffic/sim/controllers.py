"""The vehicles' controllers, for :mod:`mixedtraffic.sim.fast_road`: their constants as kernel rows.

The compiled :func:`~mixedtraffic.sim.kernels.controls` applies, over all vehicles at once:

- ControlledVehicle.steering_control, the lateral position then heading controller:
  ``heading_ref = lane heading at (s + speed TAU_PURSUIT) + clip(arcsin(clip(-KP_LATERAL r /
  speed, -1, 1)), -pi/4, pi/4)`` [rad], ``slip = arcsin(clip(LENGTH / 2 / speed KP_HEADING
  wrap(heading_ref - heading), -1, 1))``, ``steering = clip(arctan(2 tan(slip)),
  -MAX_STEERING_ANGLE, MAX_STEERING_ANGLE)`` [rad];
- IDMVehicle.act's longitudinal command [m/s²], ``a = COMFORT_ACC_MAX (1 - (v / v0)^DELTA -
  (d* / d)^2)`` (gap ``d`` to the front vehicle) with ``d* = DISTANCE_WANTED + v TIME_WANTED +
  v dv / (2 sqrt(COMFORT_ACC_MAX * -COMFORT_ACC_MIN))``, the smaller of the current and target
  lane's while changing lane, clipped to +-ACC_MAX; ``KP_A (target_speed - speed)`` for the
  vehicles that do not drive with IDM;

and :func:`~mixedtraffic.sim.kernels.mobil` IDMVehicle.mobil's lane change decision
(POLITENESS, LANE_CHANGE_MIN_ACC_GAIN, LANE_CHANGE_MAX_BRAKING_IMPOSED).

:func:`vehicle_params` gives the per-vehicle constants they read.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mixedtraffic.sim.kernels import VEHICLE_COLUMNS

__all__ = ["vehicle_params"]


def vehicle_params(vehicles: list[Any], is_idm: np.ndarray) -> dict[str, Any]:
    """The controllers' constants of ``vehicles`` (``is_idm``: which drive with IDM/MOBIL), by name.

    ``constants``: (n, len(VEHICLE_COLUMNS)) the kernels' rows; ``size``: (n, 3) diagonal, half
    length, half width [m]; ``is_idm`` and ``is_idm_list`` (per vehicle), ``idm_list`` and
    ``idm_vehicles`` (the columns and vehicles that drive with IDM).
    """

    def attr(name: str, default: float = 0.0) -> np.ndarray:
        return np.array([float(getattr(v, name, default)) for v in vehicles])

    acc_comfort = attr("COMFORT_ACC_MAX")
    columns = {
        "kp_a": attr("KP_A"),
        "minus_kp_lateral": -attr("KP_LATERAL"),
        "kp_heading": attr("KP_HEADING"),
        "tau_pursuit": attr("TAU_PURSUIT"),
        "half_length": attr("LENGTH") / 2,
        "max_steering": attr("MAX_STEERING_ANGLE"),
        "max_speed": attr("MAX_SPEED"),
        "min_speed": attr("MIN_SPEED"),
        "acc_comfort": acc_comfort,
        "delta": attr("DELTA", 4.0),
        "distance_wanted": attr("DISTANCE_WANTED"),
        "time_wanted": attr("TIME_WANTED"),
        "two_sqrt_ab": 2 * np.sqrt(-acc_comfort * attr("COMFORT_ACC_MIN")),
        "acc_max": attr("ACC_MAX"),
        "politeness": attr("POLITENESS"),
        "min_acc_gain": attr("LANE_CHANGE_MIN_ACC_GAIN"),
        "max_braking_imposed": attr("LANE_CHANGE_MAX_BRAKING_IMPOSED"),
        "object_gap": attr("OBJECT_GAP"),
        "turn_in": attr("TURN_IN"),
        "gap_check": attr("GAP_CHECK"),
    }
    constants = np.zeros((len(vehicles), len(VEHICLE_COLUMNS)))
    for k, name in enumerate(VEHICLE_COLUMNS):
        constants[:, k] = columns[name]
    return {
        "is_idm": is_idm,
        "is_idm_list": is_idm.tolist(),
        "idm_list": np.flatnonzero(is_idm).tolist(),
        "idm_vehicles": [v for v, idm in zip(vehicles, is_idm.tolist(), strict=True) if idm],
        "constants": constants,
        "size": np.array(
            [[float(v.diagonal), v.LENGTH / 2, v.WIDTH / 2] for v in vehicles]
        ).reshape(-1, 3),
    }
