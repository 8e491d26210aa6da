"""The fast simulation (mixedtraffic.fastsim) gives highway-env's trajectories, not approximations."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from highway_env.road.road import Road

from mixedtraffic.env import MixedTrafficEnv
from mixedtraffic.fastsim import FastRoad

STEPS = 15  # policy steps, i.e. 225 simulation frames per rollout
BEHAVIOURS = ("aggressive", "moderate", "conservative", "mixed")


def rollout(scenario: str, behaviour: str, fast: bool, seed: int = 7) -> list[dict[str, Any]]:
    """States after each step of a long episode driven by seeded random actions."""
    env = MixedTrafficEnv(
        scenario,
        config={
            "fast": fast,
            "behaviour": behaviour,
            "terminate_on": "never",
            "duration": 1000,
            "lanes_count": 3,
        },
    )
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(STEPS):
        _, _, _, _, info = env.step(tuple(int(a) for a in rng.integers(5, size=4)))
        vehicles, scene = env.road.vehicles, env.scene()
        states.append(
            {
                "position": np.array([v.position for v in vehicles]),
                "speed": np.array([v.speed for v in vehicles]),
                "heading": np.array([v.heading for v in vehicles]),
                "lane": [v.lane_index for v in vehicles],
                "target_lane": [v.target_lane_index for v in vehicles],
                "crashed": [bool(v.crashed) for v in vehicles],
                "crash_events": info["crashed"],
                "mission": info["mission"]["status"],
                "can_change": (scene.can_change_left.tolist(), scene.can_change_right.tolist()),
            }
        )
    env.close()
    return states


@pytest.mark.parametrize("scenario", ["merge", "exit"])
@pytest.mark.parametrize("behaviour", BEHAVIOURS)
def test_fast_and_plain_simulations_drive_the_same_trajectories(scenario: str, behaviour: str) -> None:
    plain, fast = rollout(scenario, behaviour, fast=False), rollout(scenario, behaviour, fast=True)
    for step, (expected, actual) in enumerate(zip(plain, fast, strict=True)):
        for key in ("position", "speed", "heading"):
            np.testing.assert_allclose(
                actual[key], expected[key], rtol=0, atol=1e-9, err_msg=f"{key} at step {step}"
            )
        for key in ("lane", "target_lane", "crashed", "crash_events", "mission", "can_change"):
            assert actual[key] == expected[key], f"{key} differs at step {step}"


def test_the_equivalence_rollouts_include_crashes_and_lane_changes() -> None:
    states = rollout("merge", "aggressive", fast=True)
    assert states[-1]["crash_events"], "the rollout should exercise the collision path"
    lanes = {lane for state in states for lane in state["lane"]}
    assert len(lanes) > 3, "the rollout should exercise lane changes and lane switches"


def test_fast_switch_picks_the_road_class() -> None:
    assert type(MixedTrafficEnv("merge", config={"fast": False}).road) is Road
    assert isinstance(MixedTrafficEnv("merge", config={"fast": True}).road, FastRoad)
    assert isinstance(MixedTrafficEnv("exit").road, FastRoad)  # on by default


def test_fast_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="fast=1"):
        MixedTrafficEnv("merge", config={"fast": 1})
