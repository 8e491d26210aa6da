"""Tests of the observations (paper §4) on hand-built scenes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mixedtraffic.observations import VelocityMap, observation_from_config
from mixedtraffic.observations.velocity_map import CHANNELS, linear_speed_map, signed_log_speed_map
from mixedtraffic.scene import AV, HV, MISSION, RoadLayout, make_scene

AV_C, HV_C, MISSION_C, EGO_C, ROAD_C = range(5)


def small_map(**overrides: object) -> VelocityMap:
    params: dict[str, object] = {"ahead": 20.0, "behind": 10.0, "lateral": 6.0, "history": 3}
    params.update(overrides)
    return VelocityMap(**params)  # type: ignore[arg-type]


def pixel_rows_cols(channel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = np.nonzero(channel)
    return np.unique(rows), np.unique(cols)


# ---------------------------------------------------------------- VelocityMap: layout


def test_velocity_map_layout_is_agents_channels_time_rows_columns_float32() -> None:
    vm = small_map(resolution=0.5)
    scene = make_scene([[100, 0], [120, 4], [90, 4]], [25, 25, 25], [AV, AV, HV])
    vm.reset(scene)
    obs = vm.observe(scene)
    assert vm.shape == (5, 3, 24, 60)  # C, T, H = 2*6/0.5, W = (20+10)/0.5
    assert obs.shape == (2, *vm.shape)
    assert obs.dtype == np.float32
    assert all(vm.space().contains(o) for o in obs)


def test_velocity_map_from_config_and_bad_values_name_the_parameter() -> None:
    vm = observation_from_config({"type": "velocity_map", "history": 2, "speed_map": "linear"})
    assert isinstance(vm, VelocityMap) and vm.shape[1] == 2
    with pytest.raises(ValueError, match="unknown keys"):
        observation_from_config({"type": "velocity_map", "zoom": 2})
    with pytest.raises(ValueError, match="speed_map='cubic'"):
        VelocityMap(speed_map="cubic")
    with pytest.raises(ValueError, match="history=0"):
        VelocityMap(history=0)
    with pytest.raises(ValueError, match="occupied=0.4"):
        VelocityMap(occupied=0.4, speed_gain=0.5)


# ---------------------------------------------------------------- speed map


def test_signed_log_speed_map_is_odd_monotonic_and_clips() -> None:
    dv = np.linspace(-40.0, 40.0, 801)
    s = signed_log_speed_map(dv, clip=20.0, scale=1.0)
    assert np.all(np.diff(s) >= 0)
    assert np.all(np.diff(s[np.abs(dv) < 20.0]) > 0)  # strictly increasing before the clip
    np.testing.assert_allclose(s, -signed_log_speed_map(-dv, clip=20.0, scale=1.0))
    assert signed_log_speed_map(0.0, 20.0) == 0.0
    assert signed_log_speed_map(20.0, 20.0) == pytest.approx(1.0)
    assert signed_log_speed_map(-35.0, 20.0) == -1.0
    assert signed_log_speed_map(5.0, 20.0, 1.0) == pytest.approx(math.log(6) / math.log(21))
    # more dynamic range than linear for small differences
    assert signed_log_speed_map(2.0, 20.0) > linear_speed_map(2.0, 20.0)


def test_linear_speed_map_is_odd_and_clips() -> None:
    assert linear_speed_map(5.0, 20.0) == pytest.approx(0.25)
    assert linear_speed_map(-5.0, 20.0) == pytest.approx(-0.25)
    assert linear_speed_map(50.0, 20.0) == 1.0 and linear_speed_map(-50.0, 20.0) == -1.0


def test_approaching_and_receding_vehicles_differ_and_equal_speed_stays_visible() -> None:
    vm = small_map()
    # ego at 25 m/s; ahead in lane 1: a slower car (approaching), ahead in lane 0: faster (receding)
    scene = make_scene([[100, 0], [110, 4], [110, 0], [90, 4]], [25, 20, 30, 25], [AV, HV, HV, HV])
    frame = vm.frame(scene)[0, HV_C]
    approaching, receding = frame[9, 19], frame[5, 19]  # rows: dy = +4 and 0; column dx = +9.5
    same_speed = frame[9, 0]  # dy = +4, dx = -9.5
    s5 = math.log(6) / math.log(21)
    assert approaching == pytest.approx(1.0 - 0.5 * s5)
    assert receding == pytest.approx(1.0 + 0.5 * s5)
    assert same_speed == pytest.approx(1.0) and same_speed > 0


def test_linear_option_changes_pixel_values() -> None:
    vm = small_map(speed_map="linear", speed_clip=10.0)
    scene = make_scene([[100, 0], [110, 0]], [25, 20], [AV, HV])
    assert vm.frame(scene)[0, HV_C].max() == pytest.approx(1.0 - 0.5 * 0.5)


# ---------------------------------------------------------------- geometry


def test_vehicles_are_drawn_with_their_footprint() -> None:
    scene = make_scene([[100, 0], [110, 4]], [25, 25], [AV, HV])  # 5 m x 2 m cars
    frame = small_map(resolution=1.0).frame(scene)[0]
    rows, cols = pixel_rows_cols(frame[HV_C])
    assert rows.tolist() == [9, 10]  # centres dy = r - 5.5 in [3, 5)
    assert cols.tolist() == [17, 18, 19, 20, 21]  # centres dx = c - 9.5 in [7.5, 12.5)
    assert np.count_nonzero(frame[HV_C]) == 10
    fine = small_map(resolution=0.5).frame(scene)[0]
    assert np.count_nonzero(fine[HV_C]) == 40  # 10 x 4 pixels of 0.5 m


def test_channels_separate_avs_hvs_mission_ego_and_road() -> None:
    scene = make_scene(
        [[100, 0], [115, 0], [110, 4], [95, -4]], [25, 25, 25, 25], [AV, AV, HV, MISSION]
    )
    frame = small_map().frame(scene)[0]  # ego = the AV at x = 100
    assert np.count_nonzero(frame[AV_C]) == 20  # the ego and the other AV
    assert np.count_nonzero(frame[HV_C]) == 10 and np.count_nonzero(frame[MISSION_C]) == 10
    ego_rows, ego_cols = pixel_rows_cols(frame[EGO_C])
    assert ego_rows.tolist() == [5, 6] and ego_cols.tolist() == [7, 8, 9, 10, 11]
    assert np.count_nonzero(frame[EGO_C]) == 10
    # 3 lanes of 4 m at y = 0, 4, 8: road from dy = -2 to dy = +10, the map reaches dy = +6
    road_rows = np.flatnonzero(frame[ROAD_C].all(axis=1))
    assert road_rows.tolist() == list(range(4, 12))
    assert not frame[ROAD_C][:4].any()


def test_each_agent_is_centred_on_itself() -> None:
    scene = make_scene([[100, 0], [110, 0]], [25, 25], [AV, AV])
    frames = small_map().frame(scene)
    _, cols_first = pixel_rows_cols(frames[0, AV_C] * (frames[0, EGO_C] == 0))
    _, cols_second = pixel_rows_cols(frames[1, AV_C] * (frames[1, EGO_C] == 0))
    assert cols_first.tolist() == [17, 18, 19, 20, 21]  # the other AV is 10 m ahead
    assert cols_second.tolist() == [0, 1]  # 10 m behind: centres c - 9.5 in [-12.5, -7.5)


def test_vehicles_outside_the_extent_are_not_drawn() -> None:
    scene = make_scene([[100, 0], [160, 0], [100, 8.5]], [25, 25, 25], [AV, HV, HV])
    assert not small_map().frame(scene)[0, HV_C].any()


def test_road_channel_follows_a_diagonal_lane() -> None:
    ramp = np.array([[100.0, 12.0], [140.0, 4.0]])  # joins lane 1 from the right
    road = RoadLayout(
        centrelines=(np.array([[0.0, 0.0], [500.0, 0.0]]), ramp),
        widths=(4.0, 4.0),
        lane_slots=(0, 1),
        lanes_count=1,
    )
    base = make_scene([[120, 0]], [25], [AV])
    scene = type(base)(**{**base.__dict__, "road": road})
    road_map = small_map(lateral=10.0).frame(scene)[0, ROAD_C]
    # at dx = 0 (x = 120) the ramp centre is at y = 8: rows dy in [6, 10) are on the ramp
    assert road_map[16:20, 10].all() and not road_map[14, 10]
    # at dx = +15 (x = 135) the ramp centre is at y = 5
    assert road_map[15, 25] == 1.0


def test_road_raster_is_computed_once_per_road_and_reused_across_maps() -> None:
    from mixedtraffic.observations import velocity_map

    def layout(shift: float) -> RoadLayout:
        return RoadLayout(
            centrelines=(np.array([[0.0, shift], [300.0, shift]]),),
            widths=(4.0,),
            lane_slots=(0,),
            lanes_count=1,
        )

    base = make_scene([[120, 0]], [25], [AV])
    scene = type(base)(**{**base.__dict__, "road": layout(0.0)})
    first = small_map().frame(scene)[0, ROAD_C]
    raster = small_map()._road_raster  # unset until a frame is drawn
    assert raster.size == 0
    again = small_map()  # a new model, as the env builds at each reset, on an equal but new road
    equal = type(base)(**{**base.__dict__, "road": layout(0.0)})
    np.testing.assert_array_equal(again.frame(equal)[0, ROAD_C], first)
    cached = [
        value
        for key, value in velocity_map._RASTERS.items()
        if key[2][0][1] == equal.road.centrelines[0].tobytes()
    ]
    assert len(cached) == 1 and again._road_raster is cached[0][0]  # the same array, not recomputed
    assert not again._road_raster.flags.writeable
    moved = type(base)(**{**base.__dict__, "road": layout(2.0)})  # another road gets its own raster
    shifted = small_map().frame(moved)[0, ROAD_C]
    assert not np.array_equal(shifted, first)


# ---------------------------------------------------------------- history


def test_history_stacks_frames_oldest_first_and_resets() -> None:
    vm = small_map(history=3)
    scenes = [make_scene([[100, 0], [110 + k, 0]], [25, 25], [AV, HV]) for k in range(4)]
    vm.reset(scenes[0])
    first = vm.observe(scenes[0])[0]
    assert not first[:, :2].any() and first[:, 2].any()  # zeros before the episode start
    vm.observe(scenes[1])
    vm.observe(scenes[1])  # the same scene again: no new frame
    stack = vm.observe(scenes[2])[0]
    for t, k in enumerate(range(3)):
        _, cols = pixel_rows_cols(stack[HV_C, t])
        assert cols.min() == 17 + k  # the HV moves one column per frame
    vm.reset(scenes[3])
    after_reset = vm.observe(scenes[3])[0]
    assert not after_reset[:, :2].any()


def test_history_repeat_fill_copies_the_first_frame() -> None:
    vm = small_map(history=3, history_fill="repeat")
    scene = make_scene([[100, 0], [110, 0]], [25, 25], [AV, HV])
    vm.reset(scene)
    stack = vm.observe(scene)[0]
    assert np.array_equal(stack[:, 0], stack[:, 2]) and stack[:, 0].any()


def test_agent_count_must_stay_fixed_within_an_episode() -> None:
    vm = small_map()
    vm.reset(make_scene([[100, 0], [110, 0]], [25, 25], [AV, AV]))
    with pytest.raises(ValueError, match="AV count must stay fixed"):
        vm.observe(make_scene([[100, 0], [110, 0]], [25, 25], [AV, HV]))


# ---------------------------------------------------------------- rendering


def test_rendering_puts_channels_side_by_side() -> None:
    vm = small_map()
    scene = make_scene([[100, 0], [110, 4], [90, 0]], [25, 20, 25], [AV, HV, MISSION])
    vm.reset(scene)
    obs = vm.observe(scene)[0]
    image = vm.to_rgb(obs, scale=2)
    assert image.dtype == np.uint8
    assert image.shape == (2 * vm.rows, 2 * (len(CHANNELS) * vm.columns + len(CHANNELS) - 1), 3)
    grid = vm.to_rgb(obs, frames=None, scale=1)
    assert grid.shape[0] == 3 * vm.rows + 2 * 2  # one strip per frame, 2-pixel separators
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    fig = vm.plot(obs)
    assert len(fig.axes) == len(CHANNELS)
    assert [ax.get_title() for ax in fig.axes] == list(CHANNELS)


def test_map_sizes_that_would_exhaust_memory_are_refused() -> None:
    with pytest.raises(ValueError, match="resolution=0.001 gives 28000 x 90000 pixels"):
        VelocityMap(resolution=0.001)
    with pytest.raises(ValueError, match="history=1000 must be at most 64"):
        VelocityMap(history=1000)
    with pytest.raises(ValueError, match="ahead=inf"):
        VelocityMap(ahead=float("inf"))
    assert VelocityMap(resolution=np.float32(2.0)).shape == (5, 4, 14, 45)
