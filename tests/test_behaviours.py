"""Human-driver behaviours (paper §3): presets, mapping onto highway-env, graded levels, and
what a student should see: aggressive drivers follow closer and accept riskier lane changes."""

from __future__ import annotations

import numpy as np
import pytest
from highway_env.road.road import Road, RoadNetwork
from highway_env.vehicle.kinematics import Vehicle

from mixedtraffic.traffic.behaviours import (
    AGGRESSIVE,
    CONSERVATIVE,
    MODERATE,
    DriverBehaviour,
    HumanDriver,
    graded,
    idm_attributes,
    preset,
    resolve_behaviour,
    sample_behaviours,
)


def test_presets_have_the_papers_numbers() -> None:
    table = {  # p, Δa_th, b_safe, T, d0, a_max, a_des
        AGGRESSIVE: (0, 0, 12, 0.5, 1, 7, 12),
        MODERATE: (0.3, 0.1, 6, 1, 2, 3, 7),
        CONSERVATIVE: (1, 0.4, 2, 3, 6, 1, 2),
    }
    for behaviour, expected in table.items():
        got = (
            behaviour.politeness,
            behaviour.min_acc_gain,
            behaviour.max_braking_imposed,
            behaviour.time_gap,
            behaviour.min_gap,
            behaviour.acc_max,
            behaviour.comfort_decel,
        )
        assert got == expected
        assert (behaviour.desired_speed, behaviour.delta) == (30.0, 4.0)


def test_mapping_onto_highway_env_attributes() -> None:
    attrs = idm_attributes(MODERATE)
    assert attrs["DISTANCE_WANTED"] == MODERATE.min_gap + Vehicle.LENGTH  # centre to centre
    assert attrs["TIME_WANTED"] == 1.0
    assert attrs["COMFORT_ACC_MAX"] == 3.0
    assert attrs["COMFORT_ACC_MIN"] == -7.0
    assert attrs["POLITENESS"] == 0.3
    assert attrs["LANE_CHANGE_MIN_ACC_GAIN"] == 0.1
    assert attrs["LANE_CHANGE_MAX_BRAKING_IMPOSED"] == 6.0
    # ACC_MAX never clips IDM's a_max nor a braking of a_des, and is at least 6 m/s²
    assert idm_attributes(AGGRESSIVE)["ACC_MAX"] == 12.0
    assert idm_attributes(MODERATE)["ACC_MAX"] == 7.0
    assert idm_attributes(CONSERVATIVE)["ACC_MAX"] == 6.0


def test_human_driver_applies_its_behaviour_per_instance() -> None:
    road = _road()
    a = HumanDriver(road, [0.0, 0.0], speed=20, behaviour=AGGRESSIVE)
    c = HumanDriver(road, [50.0, 0.0], speed=20, behaviour=CONSERVATIVE)
    assert a.DISTANCE_WANTED == 6.0 and c.DISTANCE_WANTED == 11.0
    assert a.TIME_WANTED == 0.5 and c.TIME_WANTED == 3.0
    assert HumanDriver.DISTANCE_WANTED != a.DISTANCE_WANTED or HumanDriver.TIME_WANTED == 1.5
    assert a.target_speed == 30.0


def test_graded_interpolates_each_axis_separately() -> None:
    assert graded(lateral=0, longitudinal=0).as_dict() | {"name": ""} == CONSERVATIVE.as_dict() | {
        "name": ""
    }
    assert graded(lateral=1, longitudinal=1).as_dict() | {"name": ""} == AGGRESSIVE.as_dict() | {
        "name": ""
    }
    half_lateral = graded(lateral=0.5, longitudinal=0.0)
    assert half_lateral.politeness == pytest.approx(0.5)
    assert half_lateral.max_braking_imposed == pytest.approx(7.0)
    assert half_lateral.time_gap == CONSERVATIVE.time_gap  # IDM untouched
    half_longitudinal = graded(lateral=0.0, longitudinal=0.5)
    assert half_longitudinal.time_gap == pytest.approx(1.75)
    assert half_longitudinal.min_gap == pytest.approx(3.5)
    assert half_longitudinal.politeness == CONSERVATIVE.politeness  # MOBIL untouched


@pytest.mark.parametrize("level", [-0.1, 1.5, "high", None])
def test_graded_rejects_levels_out_of_range(level: object) -> None:
    with pytest.raises(ValueError, match="lateral"):
        graded(lateral=level, longitudinal=0.5)  # type: ignore[arg-type]


def test_unknown_preset_lists_the_valid_ones() -> None:
    with pytest.raises(ValueError, match="aggressive"):
        preset("reckless")
    with pytest.raises(ValueError, match="behaviour='reckless'"):
        resolve_behaviour("reckless")


def test_invalid_parameters_are_named() -> None:
    with pytest.raises(ValueError, match="politeness"):
        DriverBehaviour(1.5, 0.1, 4, 1, 2, 1, 1)
    with pytest.raises(ValueError, match="time_gap"):
        DriverBehaviour(0.5, 0.1, 4, -1, 2, 1, 1)


def test_mixed_draws_each_preset_from_the_seeded_generator() -> None:
    first = sample_behaviours("mixed", 300, np.random.default_rng(3))
    again = sample_behaviours("mixed", 300, np.random.default_rng(3))
    assert first == again
    counts = {b.name: sum(x is b for x in first) for b in (AGGRESSIVE, MODERATE, CONSERVATIVE)}
    assert all(70 < count < 130 for count in counts.values()), counts


def _road(lanes: int = 2) -> Road:
    network = RoadNetwork.straight_road_network(lanes, length=10_000, speed_limit=30)
    return Road(network=network, np_random=np.random.default_rng(0))


def _settled_gap(behaviour: DriverBehaviour) -> float:
    """Bumper gap [m] a driver keeps behind a leader cruising at 20 m/s, after 60 s."""
    road = _road(lanes=1)
    leader = Vehicle(road, [150.0, 0.0], speed=20.0)
    follower = HumanDriver(road, [60.0, 0.0], speed=20.0, behaviour=behaviour)
    road.vehicles += [leader, follower]
    for _ in range(60 * 15):
        road.act()
        road.step(1 / 15)
    return float(leader.position[0] - follower.position[0] - Vehicle.LENGTH)


def test_aggressive_driver_settles_at_a_smaller_gap_than_a_conservative_one() -> None:
    aggressive, moderate, conservative = (
        _settled_gap(b) for b in (AGGRESSIVE, MODERATE, CONSERVATIVE)
    )
    assert aggressive < moderate < conservative
    # IDM equilibrium behind a leader at v = 20 m/s: s = (d0 + v T) / sqrt(1 - (v / v0)^δ)
    free = np.sqrt(1 - (20 / 30) ** 4)
    assert aggressive == pytest.approx((1 + 20 * 0.5) / free, rel=0.06)
    assert moderate == pytest.approx((2 + 20 * 1) / free, rel=0.06)
    assert conservative == pytest.approx((6 + 20 * 3) / free, rel=0.06)


def test_aggressive_driver_accepts_a_lane_change_a_conservative_one_refuses() -> None:
    def accepts(behaviour: DriverBehaviour) -> bool:
        road = _road()
        ego = HumanDriver(road, [100.0, 0.0], speed=25.0, behaviour=behaviour)
        slow_leader = HumanDriver(road, [120.0, 0.0], speed=15.0, behaviour=MODERATE)
        # in lane 1, 15 m (bumper to bumper) behind the ego and a little faster
        new_follower = HumanDriver(road, [80.0, 4.0], speed=27.0, behaviour=MODERATE)
        road.vehicles += [ego, slow_leader, new_follower]
        return bool(ego.mobil(("0", "1", 1)))

    assert accepts(AGGRESSIVE)
    assert not accepts(CONSERVATIVE)
