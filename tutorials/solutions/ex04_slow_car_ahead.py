"""Notebook 04, exercise 1: move the slow car to 35 m ahead. Which actions become safe again?

The notebook's hand-built scene (paper §7, Algorithm 2): an AV at 25 m/s in lane 0 (no lane to
its left, so LANE_LEFT acts as IDLE), a slow car at 20 m/s ``ahead`` metres in front (centre to
centre), a car alongside in lane 1. Behind the slow car the score of an action with target
speed v_T is the smallest TTC over the planning steps t_k = k · step up to the horizon H::

    v(t)   = v_T + (v_0 − v_T) e^(−t/τ)                          AV speed, τ = 0.6 s
    gap(t) = ahead − l − [v_T t + (v_0 − v_T) τ (1 − e^(−t/τ)) − v_lead t]     [m]
    TTC(t) = gap(t) / (v(t) − v_lead)    while the AV closes in
    TTC(t) = t − T                        once they overlap (T = look_ahead + horizon = 4 s)

At 35 m, keeping the speed (IDLE, and LANE_LEFT) ends the 3 s horizon with a 15 m gap closing
at 5 m/s: TTC = 3 s, safe again at the 1.5 s threshold (from 27.5 m on). FASTER stays unsafe:
its set-point is 30 m/s, so the closing speed grows to 10 m/s and the gap shrinks to 3 m,
TTC = 0.3 s; it needs the slow car about 47 m ahead. LANE_RIGHT still meets the car alongside
(score −4 s, an overlap now), and SLOWER stays safe.
"""

from __future__ import annotations

import numpy as np

from mixedtraffic.actions import ACTIONS
from mixedtraffic.safety import FASTER, IDLE, SLOWER, SafetyMask
from mixedtraffic.scene import AV, HV, Scene, make_scene

AV_SPEED = 25.0  # [m/s]
SLOW_CAR_SPEED = 20.0  # [m/s]
CAR_LENGTH = 5.0  # [m] make_scene's vehicles


def slow_car_scene(ahead: float) -> Scene:
    """The notebook's scene with the slow car ``ahead`` metres in front of the AV (centre to
    centre)."""
    return make_scene(
        [[0, 0], [ahead, 0], [1, 4]], speed=[AV_SPEED, SLOW_CAR_SPEED, AV_SPEED],
        kind=[AV, HV, HV], lanes_count=2,
    )  # fmt: skip


def scores(ahead: float, mask: SafetyMask | None = None) -> dict[str, float]:
    """The mask's TTC score of each meta-action of the AV [s], by action name."""
    verdict = (mask or SafetyMask()).evaluate(slow_car_scene(ahead))
    return {name: float(s) for name, s in zip(ACTIONS, verdict.scores[0], strict=True)}


def safe_actions(ahead: float, mask: SafetyMask | None = None) -> list[str]:
    """The meta-actions the mask keeps, in action order."""
    verdict = (mask or SafetyMask()).evaluate(slow_car_scene(ahead))
    return [ACTIONS[a] for a in np.flatnonzero(verdict.mask[0])]


def target_speed(action: int, mask: SafetyMask | None = None) -> float:
    """The AV's speed set-point under ``action`` [m/s]: FASTER and SLOWER move to the next and
    the previous entry of ``target_speeds``; the other actions keep 25 m/s."""
    speeds = list((mask or SafetyMask()).target_speeds)
    step = {FASTER: 1, SLOWER: -1}.get(action, 0)
    return speeds[speeds.index(AV_SPEED) + step]


def ttc_behind_slow_car(ahead: float, v_target: float, mask: SafetyMask | None = None) -> float:
    """Algorithm 2 for the one pair AV → slow car, by hand: min over the planning steps [s]."""
    mask = mask or SafetyMask()
    t = mask.step * np.arange(1, mask.steps + 1)
    tau = mask.speed_time_constant
    decay = np.exp(-t / tau)
    speed = v_target + (AV_SPEED - v_target) * decay
    travelled = v_target * t + (AV_SPEED - v_target) * tau * (1 - decay)
    gap = ahead - CAR_LENGTH - (travelled - SLOW_CAR_SPEED * t)
    closing = speed - SLOW_CAR_SPEED
    with np.errstate(divide="ignore"):
        ttc = np.where(closing > 0, gap / closing, np.inf)
    ttc = np.where(gap <= 0, t - mask.overlap_reference, ttc)  # an overlap: below 0
    return float(ttc.min())


def distance_to_be_safe(action: int, mask: SafetyMask | None = None) -> float:
    """Smallest ``ahead`` [m] at which IDLE or FASTER is safe (TTC ≥ threshold).

    The AV closes in ever faster (v_T ≥ v_0), so the TTC is smallest at the horizon H:
    ahead = l + relative distance covered in H + threshold · closing speed at H.
    """
    if action not in (IDLE, FASTER):
        raise ValueError(f"action={action!r} must be IDLE ({IDLE}) or FASTER ({FASTER})")
    mask = mask or SafetyMask()
    v_target, tau, horizon = target_speed(action, mask), mask.speed_time_constant, mask.horizon
    decay = np.exp(-horizon / tau)
    travelled = v_target * horizon + (AV_SPEED - v_target) * tau * (1 - decay)
    closing = v_target + (AV_SPEED - v_target) * decay - SLOW_CAR_SPEED
    return float(CAR_LENGTH + travelled - SLOW_CAR_SPEED * horizon + mask.threshold * closing)


def main() -> None:
    for ahead in (25.0, 35.0):
        print(f"slow car {ahead:g} m ahead:")
        safe = safe_actions(ahead)
        for name, score in scores(ahead).items():
            print(f"  {name:10} TTC {score:6.2f} s  {'safe' if name in safe else 'REMOVED'}")
    for action in (IDLE, FASTER):
        print(f"{ACTIONS[action]} is safe from {distance_to_be_safe(action):.1f} m on")


if __name__ == "__main__":
    main()
