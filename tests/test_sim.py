"""The fast simulation (mixedtraffic.sim.fast_road) drives highway-env's trajectories.

The contract (mixedtraffic.sim.fast_road's "Exactness"): the same discrete events (lane changes,
crashes, mission
outcome) at the same policy steps, and positions, speeds and headings within ``ATOL`` at every
policy step, on any CPU (the compiled kernels' ``asin``, ``atan``, ``pow`` may differ from numpy's
in the last bit).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from mixedtraffic.env import MixedTrafficEnv
from mixedtraffic.sim.fast_road import FastRoad
from mixedtraffic.traffic.road import MixedRoad

STEPS = 15  # policy steps, i.e. 225 simulation frames per rollout
ATOL = 1e-6  # [m], [m/s], [rad]
BEHAVIOURS = ("aggressive", "moderate", "conservative", "mixed")


def rollout(
    scenario: str,
    behaviour: str,
    fast: bool,
    seed: int = 7,
    lanes: int = 3,
    search: str = "lane_line",
) -> list[dict[str, Any]]:
    """States after each step of a long episode driven by seeded random actions."""
    env = MixedTrafficEnv(
        scenario,
        config={
            "fast": fast,
            "behaviour": behaviour,
            "terminate_on": "never",
            "duration": 1000,
            "lanes_count": lanes,
            "neighbour_search": search,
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


def assert_same_trajectories(plain: list[dict[str, Any]], fast: list[dict[str, Any]]) -> None:
    """The same events at every step, and the same states within ``ATOL``."""
    for step, (expected, actual) in enumerate(zip(plain, fast, strict=True)):
        for key in ("position", "speed", "heading"):
            np.testing.assert_allclose(
                actual[key], expected[key], rtol=0, atol=ATOL, err_msg=f"{key} at step {step}"
            )
        for key in ("lane", "target_lane", "crashed", "crash_events", "mission", "can_change"):
            assert actual[key] == expected[key], f"{key} differs at step {step}"


@pytest.mark.parametrize("scenario", ["merge", "exit"])
@pytest.mark.parametrize("behaviour", BEHAVIOURS)
def test_fast_and_plain_simulations_drive_the_same_trajectories(
    scenario: str, behaviour: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    plain = rollout(scenario, behaviour, fast=False)

    def fallback(self: Any, *args: Any) -> None:
        raise AssertionError("the fast rollout fell back to highway-env's frame loop")

    # the whole fast frame loop runs: act and step never fall back to Road.act / Road.step
    monkeypatch.setattr(MixedRoad, "act", fallback)
    monkeypatch.setattr(MixedRoad, "step", fallback)
    assert_same_trajectories(plain, rollout(scenario, behaviour, fast=True))


@pytest.mark.parametrize("scenario", ["merge", "exit"])
def test_fast_and_plain_agree_at_the_default_lane_count(scenario: str) -> None:
    lanes = MixedTrafficEnv.default_config()["lanes_count"]
    plain = rollout(scenario, "mixed", fast=False, seed=11, lanes=lanes)
    assert_same_trajectories(plain, rollout(scenario, "mixed", fast=True, seed=11, lanes=lanes))


def test_the_equivalence_rollouts_include_crashes_and_lane_changes() -> None:
    states = rollout("merge", "aggressive", fast=True)
    assert states[-1]["crash_events"], "the rollout should exercise the collision path"
    lanes = {lane for state in states for lane in state["lane"]}
    assert len(lanes) > 3, "the rollout should exercise lane changes and lane switches"


def test_fast_switch_picks_the_road_class() -> None:
    assert type(MixedTrafficEnv("merge", config={"fast": False}).road) is MixedRoad
    assert isinstance(MixedTrafficEnv("merge", config={"fast": True}).road, FastRoad)
    assert isinstance(MixedTrafficEnv("exit").road, FastRoad)  # on by default


def test_fast_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="fast=1"):
        MixedTrafficEnv("merge", config={"fast": 1})


def _random_traffic(rng: np.random.Generator, m: int) -> tuple[Any, ...]:
    """Rectangles packed close together (many pairs touching or nearly), as the collision stage sees
    them."""
    points = np.stack(
        [rng.uniform(0, 4 * m, m), rng.choice([0.0, 4.0, 8.0], m) + rng.normal(0, 1.2, m)], axis=1
    )
    heading = rng.normal(0, 0.2, m)
    speed = rng.uniform(0, 35, m)
    length, width = rng.choice([5.0, 2.0], m), rng.choice([2.0, 1.8], m)
    size = np.stack([np.sqrt(length**2 + width**2), length / 2, width / 2])
    return points, heading, speed, size, length, width


def test_collision_stage_matches_highway_env_pair_by_pair() -> None:
    """The pre-filter keeps every pair highway-env's ``_is_colliding`` finds touching, in
    Road.step's order, and the polygon test gives its verdicts exactly and its translations to
    rounding (numpy's SIMD kernels may differ in the last bit between CPUs)."""
    from highway_env.vehicle.objects import Obstacle

    from mixedtraffic.sim.collisions import collision_pairs, polygons_intersecting

    rng = np.random.default_rng(3)
    dt = 1 / 15
    touching_pairs = 0
    for trial in range(40):
        m = int(rng.integers(2, 30))
        n = m - int(rng.integers(0, 2))  # sometimes one object at the end
        points, heading, speed, size, length, width = _random_traffic(rng, m)
        objects = []
        for k in range(m):
            o = Obstacle(None, points[k], heading[k], speed[k])
            o.LENGTH, o.WIDTH = float(length[k]), float(width[k])
            o.diagonal = float(size[0, k])
            objects.append(o)
        expected = {}
        for a in range(n):
            for b in range(a + 1, m):
                now, soon, translation = objects[a]._is_colliding(objects[b], dt)
                if now or soon:
                    expected[(a, b)] = (now, soon, translation if soon else None)
        touching_pairs += len(expected)
        first, second = collision_pairs(points, heading, speed, size, n, dt)
        pairs = list(zip(first.tolist(), second.tolist(), strict=True))
        assert pairs == sorted(pairs), "Road.step's order"
        assert set(expected) <= set(pairs), f"trial {trial}: a touching pair was skipped"
        motion = (points, np.cos(heading), np.sin(heading), speed, size)
        for results in (  # each object's polygon(), and the compiled rectangles
            polygons_intersecting(objects, first, second, dt),
            polygons_intersecting(objects, first, second, dt, motion),
        ):
            got = {p: r for p, r in zip(pairs, results, strict=True) if r[0] or r[1]}
            assert got.keys() == expected.keys()
            for pair, (now, soon, translation) in expected.items():
                assert got[pair][:2] == (now, soon)
                if soon:
                    np.testing.assert_allclose(
                        got[pair][2],
                        translation,
                        rtol=0,
                        atol=1e-12,
                        err_msg=f"translation of {pair}",
                    )
    assert touching_pairs > 50, "the random traffic should exercise intersecting pairs"


def test_compiled_mobil_decides_as_highway_env_mobil(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every MOBIL decision of a rollout: the compiled one equals the vehicle's own ``mobil``."""
    from mixedtraffic.sim import vehicles as sim_vehicles

    compiled_mobil = sim_vehicles._FastIDM._mobil
    decisions: list[tuple[bool, bool]] = []

    def both(self: Any, state: Any, column: int, side: Any, lane_id: int | None) -> bool:
        compiled = compiled_mobil(self, state, column, side, lane_id)
        decisions.append((compiled, bool(self.mobil(side))))
        return compiled

    monkeypatch.setattr(sim_vehicles._FastIDM, "_mobil", both)
    for scenario, behaviour in (("merge", "aggressive"), ("exit", "mixed")):
        rollout(scenario, behaviour, fast=True)
    assert all(compiled == own for compiled, own in decisions)
    assert {own for _, own in decisions} == {True, False}, (
        "the rollouts should change lanes and refuse to"
    )


def test_fast_and_plain_agree_with_an_obstacle_and_a_landmark_on_the_road() -> None:
    """Objects join the frame: an obstacle is a neighbour and a collider, a landmark neither."""
    from highway_env.vehicle.objects import Landmark, Obstacle

    runs = []
    for fast in (False, True):
        env = MixedTrafficEnv(
            "merge",
            config={
                "fast": fast,
                "behaviour": "aggressive",
                "terminate_on": "never",
                "duration": 1000,
                "lanes_count": 3,
            },
        )
        env.reset(seed=3)
        road = env.road
        lane = road.network.get_lane(road.vehicles[5].lane_index)
        s = lane.local_coordinates(road.vehicles[5].position)[0]
        road.objects += [
            Landmark(road, lane.position(s + 60, 0), lane.heading_at(s + 60)),
            Obstacle(road, lane.position(s + 120, 0), lane.heading_at(s + 120)),
        ]
        rng = np.random.default_rng(3)
        states = []
        for _ in range(8):
            env.step(tuple(int(a) for a in rng.integers(5, size=4)))
            states.append(
                (
                    np.array([[*v.position, v.speed, v.heading] for v in road.vehicles]),
                    [(v.lane_index, v.target_lane_index, bool(v.crashed)) for v in road.vehicles],
                )
            )
        runs.append(states)
        env.close()
    for step, ((plain, plain_events), (fast, fast_events)) in enumerate(zip(*runs, strict=True)):
        np.testing.assert_allclose(fast, plain, rtol=0, atol=ATOL, err_msg=f"states at step {step}")
        assert fast_events == plain_events, f"events differ at step {step}"
    assert sum(crashed for *_, crashed in runs[1][-1][1]) > 0, "the rollout should crash vehicles"


def test_a_changed_behaviour_is_read_again_by_the_fast_road() -> None:
    """``set_behaviour`` invalidates the road's cached constants (no module-global counter)."""
    from mixedtraffic.sim.controllers import VEHICLE_COLUMNS
    from mixedtraffic.traffic.behaviours import AGGRESSIVE, CONSERVATIVE, HumanDriver

    env = MixedTrafficEnv(
        "merge", config={"humans_count": 6, "duration": 3, "behaviour": "aggressive"}
    )
    env.reset(seed=0)
    road: Any = env.road
    assert isinstance(road, FastRoad)
    env.step((1,) * 4)
    human = next(
        v for v in road.vehicles if isinstance(v, HumanDriver) and v.behaviour is AGGRESSIVE
    )
    slot = road.vehicles.index(human)
    column = list(VEHICLE_COLUMNS).index("time_wanted")
    assert road._params["constants"][slot, column] == AGGRESSIVE.time_gap
    human.set_behaviour(CONSERVATIVE)
    assert road._params_key is None  # forgotten at once
    env.step((1,) * 4)
    assert road._params["constants"][slot, column] == CONSERVATIVE.time_gap  # read again
    env.close()
