"""Scripted policies (mixedtraffic.policies): each rule on constructed scenes, and GapOpening
against Blocking on a few seeded episodes."""

from __future__ import annotations

import pytest

from mixedtraffic.env import multi_agent_env
from mixedtraffic.policies import Blocking, DrivingFast, Escorting, GapOpening, KeepHeadway
from mixedtraffic.scene import AV, HV, MISSION, Scene, make_scene

LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = range(5)


def merge_scene(av_x: list[float], av_speed: list[float] | None = None, **kwargs: object) -> Scene:
    """Two highway lanes; the mission HV on the merge lane (slot 2) at x = 300 m, 22 m/s; the
    AVs in the rightmost lane (slot 1) at ``av_x``; an HV far ahead in that lane."""
    n = len(av_x)
    speeds = av_speed if av_speed is not None else [25.0] * n
    return make_scene(
        [[x, 4.0] for x in av_x] + [[300.0, 8.0], [900.0, 4.0]],
        [*speeds, 22.0, 25.0],
        [AV] * n + [MISSION, HV],
        lane=[1] * n + [2, 1],
        lanes_count=2,
        **kwargs,  # type: ignore[arg-type]
    )


def test_gap_opening_av_behind_slows_and_av_ahead_speeds_up() -> None:
    # AV 0 is 20 m behind the mission car, AV 1 80 m behind it, AV 2 20 m ahead
    actions = GapOpening()(merge_scene([280.0, 220.0, 320.0]))
    assert actions[0] == SLOWER  # nearest behind: opens the gap
    assert actions[2] == FASTER  # ahead: clears the way
    assert actions[1] == KeepHeadway()(merge_scene([280.0, 220.0, 320.0]))[1]  # others: headway


def test_gap_opening_holds_an_open_gap_and_does_not_close_in() -> None:
    # 45 m behind: the gap (40 m) exceeds 22 m/s · 1 s + 5 m, at the mission's speed: hold it
    assert GapOpening()(merge_scene([255.0], [22.0]))[0] == IDLE
    # open, but 6 m/s faster than the mission car: slow down to keep it open
    assert GapOpening()(merge_scene([255.0], [28.0]))[0] == SLOWER
    # open but short of twice the wanted gap, 8 m/s slower: it may not catch up above v_m
    assert GapOpening()(merge_scene([255.0], [14.0]))[0] == FASTER
    assert GapOpening()(merge_scene([255.0], [21.0]))[0] == IDLE
    # far behind (100 m): it catches up, faster than the mission car
    assert GapOpening()(merge_scene([195.0], [24.0]))[0] == FASTER
    # too short (10 m), 15 m/s: v_want = 22 + (10 - 27) / 2 = 13.5 m/s, within the band: IDLE
    assert GapOpening()(merge_scene([285.0], [15.0]))[0] == IDLE


def test_gap_opening_headway_guard_wins() -> None:
    # AV 1 ahead of the mission car would clear the way, but its leader (AV 0) is 10 m ahead
    scene = merge_scene([340.0, 330.0], [25.0, 25.0])
    assert GapOpening()(scene)[1] == SLOWER
    # 30 m behind its leader at 25 m/s (between v·0.8 s and 2 v·0.8 s): no FASTER, IDLE
    assert GapOpening()(merge_scene([365.0, 330.0]))[1] == IDLE


def test_gap_opening_without_a_pending_mission_keeps_headway() -> None:
    scene = merge_scene([280.0, 320.0])
    done = Scene(**{**scene.__dict__, "mission_status": "accomplished"})
    assert GapOpening()(done) == KeepHeadway()(done)


def exit_scene(av_x: list[float], leader_x: float) -> Scene:
    """Exit: the mission HV in lane 0 at x = 300 m, 25 m/s; the AVs in lane 1; an HV in lane 1
    at ``leader_x``."""
    n = len(av_x)
    return make_scene(
        [[x, 4.0] for x in av_x] + [[300.0, 0.0], [leader_x, 4.0]],
        [25.0] * n + [25.0, 25.0],
        [AV] * n + [MISSION, HV],
        lane=[1] * n + [0, 1],
        lanes_count=2,
    )


def test_gap_opening_exit_av_beside_lets_it_cross() -> None:
    # AV beside (5 m ahead) with a free road: clears the way
    assert GapOpening()(exit_scene([305.0], 900.0))[0] == FASTER
    # the same AV with an HV 25 m ahead of it cannot speed up: it drops back to let it cross
    assert GapOpening()(exit_scene([305.0], 330.0))[0] == SLOWER
    # 10 m ahead with a free road but 5 m/s slower than the mission car: it drops back
    slow = make_scene(
        [[310.0, 4.0], [300.0, 0.0], [900.0, 4.0]], [20.0, 25.0, 25.0], [AV, MISSION, HV],
        lane=[1, 0, 1], lanes_count=2,
    )
    assert GapOpening()(slow)[0] == SLOWER


def test_gap_opening_exit_av_ahead_of_an_hv_beside_pulls_it_through() -> None:
    # 15 m ahead, 5 m/s slower than the mission car: alone it drops back (as above), but with an
    # HV of its lane beside the mission car, between them, dropping back would hold that HV
    # alongside; it clears the way instead, and the HV can pull ahead
    def scene(hv_x: float) -> Scene:
        return make_scene(
            [[315.0, 4.0], [300.0, 0.0], [hv_x, 4.0]], [20.0, 25.0, 25.0], [AV, MISSION, HV],
            lane=[1, 0, 1], lanes_count=2,
        )

    assert GapOpening()(scene(302.0))[0] == FASTER
    assert GapOpening(pull_through=False)(scene(302.0))[0] == SLOWER
    assert GapOpening()(scene(900.0))[0] == SLOWER  # the HV is far ahead of the AV
    assert GapOpening()(scene(280.0))[0] == SLOWER  # the HV is behind the mission car


def blocked_merge_scene(av_x: float, mission_y: float) -> Scene:
    """Merge: an AV at ``av_x`` in the rightmost lane with an HV 31 m ahead of it (the guard
    forbids FASTER); the mission car at x = 300 m, ``mission_y`` (8 m: on the merge lane)."""
    return make_scene(
        [[av_x, 4.0], [300.0, mission_y], [av_x + 31.0, 4.0]], [25.0, 22.0, 25.0],
        [AV, MISSION, HV], lane=[1, 2, 1], lanes_count=2,
    )


def test_gap_opening_merge_blocked_av_beside_drops_back() -> None:
    # deliberate change: in merge too, a blocked AV just ahead (< merge_beside) of the mission car
    # on the merge lane drops back to let it in behind (it used to only obey the guard: IDLE)
    assert GapOpening()(merge_scene([305.0]))[0] == FASTER  # free road: clears the way
    assert GapOpening()(blocked_merge_scene(305.0, 8.0))[0] == SLOWER
    # not while the mission car is still on the ramp (lateral offset > adjacent), nor further ahead
    assert GapOpening()(blocked_merge_scene(305.0, 14.5))[0] == IDLE
    assert GapOpening()(blocked_merge_scene(320.0, 8.0))[0] == IDLE


def waiting_mission_scene(av_x: float, av_speed: float) -> Scene:
    """Merge: the mission car standing on the merge lane at x = 300 m; an AV behind it."""
    return make_scene(
        [[av_x, 4.0], [300.0, 8.0], [900.0, 4.0]], [av_speed, 0.0, 25.0], [AV, MISSION, HV],
        lane=[1, 2, 1], lanes_count=2, target_speed=[av_speed, 0.0, 25.0],
    )


def test_gap_opening_stops_behind_a_mission_car_that_waits() -> None:
    # 20 m behind it (bumper gap 15 m) at 10 m/s: v_want = (15 - 5) / 2 = 5 m/s, so SLOWER
    assert GapOpening()(waiting_mission_scene(280.0, 10.0))[0] == SLOWER
    # standing open_margin behind it: stay
    assert GapOpening()(waiting_mission_scene(290.0, 0.0))[0] == IDLE
    # standing 40 m behind it (bumper gap 35 m, beyond twice the wanted 5 m): it closes in
    assert GapOpening()(waiting_mission_scene(260.0, 0.0))[0] == FASTER


def test_gap_opening_passes_a_mission_car_too_slow_to_drop_back_behind() -> None:
    # the mission car at 8 m/s, slowing for its lane's end; the AV 4 m behind it at 10 m/s, its
    # lowest set-point: dropping back cannot open the gap, so it passes and leaves it behind
    scene = make_scene(
        [[296.0, 4.0], [300.0, 8.0], [900.0, 4.0]], [10.0, 8.0, 25.0], [AV, MISSION, HV],
        lane=[1, 2, 1], lanes_count=2,
    )
    assert GapOpening()(scene)[0] == FASTER
    assert GapOpening(pass_below=None)(scene)[0] == SLOWER
    # the same AV behind a mission car at 22 m/s drops back as before
    assert GapOpening()(merge_scene([296.0], [25.0]))[0] == SLOWER


def test_gap_opening_opens_the_gap_behind_an_hv_beside_the_mission_car() -> None:
    # the AV 38 m behind the mission car (bumper gap 33 m, above the wanted 27 m) would hold
    # its pace; with an HV of its lane beside the car (3 m behind it), the car must fall in
    # behind that HV: the AV's gap to the HV (30 m) is short of 27 + 5 + 5 m, so it drops back
    scene = make_scene(
        [[262.0, 4.0], [300.0, 8.0], [297.0, 4.0]], [22.0, 22.0, 22.0], [AV, MISSION, HV],
        lane=[1, 2, 1], lanes_count=2,
    )
    assert GapOpening()(scene)[0] == SLOWER
    assert GapOpening(behind_hv_beside=False)(scene)[0] == IDLE


def test_accepted_gap_is_where_mobil_predicts_the_follower_to_brake_at_the_margin() -> None:
    from highway_env.road.lane import StraightLane
    from highway_env.road.road import Road, RoadNetwork

    from mixedtraffic.policies import accepted_gap
    from mixedtraffic.traffic.behaviours import PRESETS, HumanDriver

    network = RoadNetwork()
    network.add_lane("a", "b", StraightLane([0.0, 0.0], [1000.0, 0.0], speed_limit=40.0))
    road = Road(network=network)
    for behaviour in PRESETS.values():
        for v_f in (25.0, 28.0, 22.0):  # the follower as fast as the driver, faster, slower
            gap = accepted_gap(behaviour, 25.0, margin=0.8, follower_speed=v_f)
            driver = HumanDriver(road, [500.0, 0.0], speed=25.0, behaviour=behaviour)
            follower = HumanDriver(road, [500.0 - gap - 5.0, 0.0], speed=v_f)
            follower.target_speed = v_f  # at its set-point, as an AV holding its speed
            braking = driver.acceleration(ego_vehicle=follower, front_vehicle=driver)
            assert braking == pytest.approx(-0.8 * behaviour.max_braking_imposed, rel=1e-6)
    moderate = PRESETS["moderate"]
    assert accepted_gap(moderate, 15.0, follower_speed=19.0) > accepted_gap(moderate, 15.0)
    assert accepted_gap(PRESETS["conservative"], 25.0) > 3 * accepted_gap(PRESETS["moderate"], 25.0)


def test_gap_opening_opens_the_gap_the_mission_driver_accepts() -> None:
    from mixedtraffic.traffic.behaviours import PRESETS

    # 40 m behind a mission car at 22 m/s (bumper gap 35 m): enough for the default wanted gap
    # (22 m/s · 1 s + 5 m = 27 m) and a moderate driver (about 18 m), not for a conservative one
    # (about 56 m at 22 m/s): that AV drops back
    def scene(behaviour: str | None) -> Scene:
        driver = None if behaviour is None else PRESETS[behaviour]
        return merge_scene([260.0], [22.0], mission_behaviour=driver)

    assert GapOpening()(scene(None))[0] == IDLE
    assert GapOpening()(scene("moderate"))[0] == IDLE
    assert GapOpening()(scene("conservative"))[0] == SLOWER
    assert GapOpening(accept_margin=None)(scene("conservative"))[0] == IDLE


def test_escorting_matches_the_mission_cars_position() -> None:
    assert Escorting()(merge_scene([280.0]))[0] == FASTER  # behind it: catch up
    assert Escorting()(merge_scene([320.0]))[0] == SLOWER  # ahead of it: fall back
    assert Escorting()(merge_scene([301.0], [22.0]))[0] == IDLE  # alongside, same speed
    assert Escorting()(merge_scene([301.0], [28.0]))[0] == SLOWER  # alongside, faster


def test_driving_fast_is_faster_unless_the_guard_says_otherwise() -> None:
    assert DrivingFast()(merge_scene([500.0]))[0] == FASTER
    assert DrivingFast()(merge_scene([880.0]))[0] == SLOWER  # 15 m behind the HV at 25 m/s
    assert DrivingFast()(merge_scene([865.0]))[0] == IDLE  # 30 m: between v h and 2 v h


# ---------------------------------------------------------------- seeded episodes


def mission_status(policy: object, seed: int, scenario: str) -> str:
    import gymnasium as gym

    import mixedtraffic  # noqa: F401  (registers the envs)
    from mixedtraffic.evaluation.metrics import run_episode

    env = gym.make(f"mixedtraffic/{scenario}-v0", config={"behaviour": "aggressive"})
    record = run_episode(multi_agent_env(env), policy, seed, safe=True)
    env.close()
    return record.mission


@pytest.mark.parametrize(
    ("scenario", "seed"), [("merge", 2), ("merge", 3), ("exit", 0), ("exit", 2)]
)
def test_gap_opening_accomplishes_the_mission_where_blocking_fails(
    scenario: str, seed: int
) -> None:
    assert mission_status(GapOpening(), seed, scenario) == "accomplished"
    assert mission_status(Blocking(), seed, scenario) == "failed"
