"""Notebook 06, exercise 1: record the ``Blocking`` policy on the same seed. Where does the mission
fail?

Record the notebook's yielding AVs and the blocking AVs on seed 0 (aggressive merge, mask 1.5 s
with the notebook's target speeds) into two ``.rrd`` files. The event log of each file has one
``mission ...`` line (INFO when accomplished, WARN when failed); the rollout gives where the
mission vehicle was at that moment.

Seed 0: the yielding AVs let the merging car in at t = 13 s (it is in highway lane 1 at
x = 596 m, 19.4 m/s). Behind the blocking AVs the mission fails at t = 17 s: the merging car
has stopped (speed about 0 m/s) on the merge lane (lane 2) at x = 619 m, 11 m (centre to
centre) short of the obstacle that ends the lane at 630 m: the failure rule "halts on the
merge lane", since the blocking AVs alongside never left it a gap. (The default, waiting,
driver stops with room to steer out and waits there for a gap; the mission has failed all the
same: a car that had to stop was not let in.) Open both files (``mixedtraffic replay FILE``)
and scrub to those times to see it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.evaluation.records import Rollout
from mixedtraffic.policies import Blocking, Yielding
from mixedtraffic.safety import SafetyMask
from mixedtraffic.viz.rerun import event_log, record_rollout

AV_SPEEDS = (10.0, 15.0, 20.0, 25.0, 30.0)  # [m/s] the env's av_target_speeds, as in the notebook
POLICIES = {"yielding": Yielding, "blocking": Blocking}


@dataclass(frozen=True)
class MissionEnd:
    """Where the mission ended.

    :param status: "accomplished", "failed" (or "pending" if the episode ended first)
    :param time: when the status changed [s]
    :param x: the mission vehicle's position along the road then [m]
    :param lane: its lane, ``round(y / lane width)`` (the highway lanes are 0, 1, ...; the merge
        lane is the next one)
    :param speed: its speed then [m/s]
    :param to_obstacle: distance to the nearest obstacle ahead in its lane (the end of the merge
        lane), centre to centre [m], or None if there is none
    """

    status: str
    time: float | None
    x: float
    lane: int
    speed: float
    to_obstacle: float | None


def record_policies(
    folder: str | Path, seed: int = 0, config: dict[str, Any] | None = None
) -> dict[str, tuple[Path, Rollout]]:
    """Record yielding and blocking AVs on one seed: ``{name: (.rrd path, rollout)}``."""
    env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive", **(config or {})})
    mask = SafetyMask(threshold=1.5, target_speeds=AV_SPEEDS)
    out = {}
    try:
        for name, policy in POLICIES.items():
            path = Path(folder) / f"merge-{name}-seed{seed}.rrd"
            rollout = record_rollout(env, policy(), path, seed=seed, mask=mask, substeps=False)
            out[name] = (path, rollout)
    finally:
        env.close()
    return out


def mission_events(path: str | Path) -> list[tuple[float, str, str]]:
    """The ``mission ...`` lines of a recording's event log: (time [s], level, text)."""
    return [event for event in event_log(path) if event[2].startswith("mission")]


def mission_end(rollout: Rollout) -> MissionEnd:
    """The mission vehicle's state when the mission status changed (or at the last decision)."""
    mission = rollout.mission
    slot = rollout.classes.index("mission")
    step = mission["step"] if mission["step"] is not None else len(rollout.steps)
    frame = next(f for f in rollout.frames if f.step == step)  # decision frame of that step
    width = rollout.road.lane_width if rollout.road is not None else 4.0
    speed = float(frame.speed[slot]) if frame.speed is not None else float("nan")
    x, y = (float(v) for v in frame.position[slot])
    lane = round(y / width)
    ahead = [
        float(o[0]) - x for o in rollout.obstacles if o[0] >= x and round(o[1] / width) == lane
    ]
    return MissionEnd(mission["status"], mission["time"], x, lane, speed, min(ahead, default=None))


def main(folder: str = "rollouts", seed: int = 0) -> None:
    for name, (path, rollout) in record_policies(folder, seed).items():
        end = mission_end(rollout)
        events = "; ".join(f"{level} {text}" for _, level, text in mission_events(path))
        print(f"{name:8} {path}: {events or 'no mission line (pending at the end)'}")
        where = (
            "" if end.to_obstacle is None else f", {end.to_obstacle:.0f} m before the lane's end"
        )
        print(
            f"         mission vehicle then at x = {end.x:.0f} m, lane {end.lane}, {end.speed:.1f} "
            f"m/s{where}"
        )
    print(f"open them with: mixedtraffic replay {folder}/merge-blocking-seed{seed}.rrd")


if __name__ == "__main__":
    main()
