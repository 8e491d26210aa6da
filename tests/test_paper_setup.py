"""The paper authors' set-up as config switches and one preset (``mixedtraffic.paper_setup``)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import mixedtraffic
from mixedtraffic.env import MixedTrafficEnv
from mixedtraffic.scene import AV, HV
from mixedtraffic.traffic.behaviours import (
    AGGRESSIVE,
    PAPER_AGGRESSIVE,
    DriverBehaviour,
    idm_attributes,
)

SCENARIOS = ("merge", "exit")
LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = range(5)


def make(name: str, **config: Any) -> MixedTrafficEnv:
    env = gym.make(f"mixedtraffic/{name}-v0", config=config).unwrapped
    assert isinstance(env, MixedTrafficEnv)
    return env


def run_episode(env: MixedTrafficEnv, seed: int, action: Any) -> list[dict[str, Any]]:
    """Lane of every vehicle (by id) after reset and each step, until the episode ends."""
    env.reset(seed=seed)
    lanes = [{v.vid: v.lane_index[2] for v in env.road.vehicles}]
    while True:
        _, _, terminated, truncated, info = env.step(action(env))
        lanes.append({v.vid: v.lane_index[2] for v in env.road.vehicles})
        if terminated or truncated:
            return lanes + [info]


# ---------------------------------------------------------------- the preset


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_paper_setup_resets_and_steps(scenario: str) -> None:
    config = mixedtraffic.paper_setup(scenario)
    assert config["scenario"] == scenario and config["duration"] == 18
    assert config["terminate_on"] == "any_crash" and len(config["av_target_speeds"]) == 3
    assert config["lanes_count"] == (1 if scenario == "merge" else 2)
    env = gym.make(f"mixedtraffic/{scenario}-v0", config=config)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert env.action_space == gym.spaces.Tuple([gym.spaces.Discrete(5)] * 4)
    unwrapped = env.unwrapped
    assert isinstance(unwrapped, MixedTrafficEnv) and unwrapped.mission_vehicle is not None
    assert len(unwrapped.humans) == 11  # 10 in traffic plus the mission HV
    others = [h for h in unwrapped.humans if h is not unwrapped.mission_vehicle]
    assert {h.behaviour.name for h in others} == {"paper_aggressive"}
    assert unwrapped.mission_vehicle.behaviour.name == "moderate"
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step((IDLE,) * 4)
        steps += 1
        if terminated or truncated:
            break
    assert steps <= 18
    assert info["mission"]["status"] in ("accomplished", "failed")


def test_paper_setup_is_in_the_public_api() -> None:
    assert "paper_setup" in mixedtraffic.__all__ and "PAPER_AGGRESSIVE" in mixedtraffic.__all__
    config = mixedtraffic.paper_setup("merge", behaviour="moderate")
    assert config["behaviour"] == "moderate"
    with pytest.raises(ValueError, match="scenario='roundabout'"):
        mixedtraffic.paper_setup("roundabout")
    with pytest.raises(ValueError, match="behaviour='reckless'"):
        mixedtraffic.paper_setup("merge", behaviour="reckless")


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_in_the_paper_setup_cooperation_decides_the_mission(scenario: str) -> None:
    """AVs that keep their speed leave the mission failed; the AVs behind it dropping back let it
    merge or exit (the conflict the paper studies still happens with the AVs ahead)."""
    yielding = (
        (FASTER, FASTER, FASTER, SLOWER)
        if scenario == "merge"
        else (FASTER, SLOWER, SLOWER, SLOWER)
    )
    for seed in range(3):
        env = make(scenario, **mixedtraffic.paper_setup(scenario))
        assert run_episode(env, seed, lambda e: (IDLE,) * 4)[-1]["mission"]["status"] == "failed"
        info = run_episode(env, seed, lambda e: yielding)[-1]
        assert info["mission"]["status"] == "accomplished" and not info["crashed"]


def _states(scenario: str, fast: bool, seed: int, steps: int = 12) -> list[dict[str, Any]]:
    env = MixedTrafficEnv(
        config={**mixedtraffic.paper_setup(scenario), "fast": fast, "terminate_on": "never"}
    )
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(steps):
        _, _, _, _, info = env.step(tuple(int(a) for a in rng.integers(5, size=4)))
        scene = env.scene()
        states.append(
            {
                "position": np.array([v.position for v in env.road.vehicles]),
                "speed": np.array([v.speed for v in env.road.vehicles]),
                "lane": [v.lane_index for v in env.road.vehicles],
                "crashed": info["crashed"],
                "mission": info["mission"]["status"],
                "can_change": (scene.can_change_left.tolist(), scene.can_change_right.tolist()),
                "mask": info["safety"]["mask"].tolist(),
            }
        )
    return states


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_fast_and_plain_paths_agree_on_the_paper_setup(scenario: str) -> None:
    for seed in (3, 8):
        plain, fast = _states(scenario, False, seed), _states(scenario, True, seed)
        for step, (expected, actual) in enumerate(zip(plain, fast, strict=True)):
            for key in ("position", "speed"):
                np.testing.assert_allclose(
                    actual[key], expected[key], rtol=0, atol=1e-9, err_msg=f"{key} {step}"
                )
            for key in ("lane", "crashed", "mission", "can_change", "mask"):
                assert actual[key] == expected[key], f"{key} differs at step {step}"


# ---------------------------------------------------------------- the switches


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_without_human_lane_changes_only_the_mission_hv_changes_lane(scenario: str) -> None:
    env = make(scenario, human_lane_changes=False, behaviour="aggressive", terminate_on="never")
    statuses = []
    for seed in range(3):
        history = run_episode(env, seed, lambda e: (SLOWER,) * 4)
        for vid in history[0]:
            if vid.startswith("hv_"):
                assert {lanes[vid] for lanes in history[:-1] if vid in lanes} == {
                    history[0][vid]
                }, vid
        statuses.append(history[-1]["mission"]["status"])
        assert all(h.enable_lane_change for h in env.humans if h is env.mission_vehicle)
    assert "accomplished" in statuses  # the mission HV still changes lane


def test_with_human_lane_changes_on_hvs_do_change_lane() -> None:
    env = make("merge", behaviour="aggressive", terminate_on="never")
    history = run_episode(env, 0, lambda e: (IDLE,) * 4)[:-1]
    hvs = [vid for vid in history[0] if vid.startswith("hv_")]
    assert any(len({lanes[vid] for lanes in history if vid in lanes}) > 1 for vid in hvs)


def test_longitudinal_avs_stay_in_their_lane_and_the_mask_knows_it() -> None:
    env = make("merge", av_actions="longitudinal", lanes_count=3, terminate_on="never")
    env.reset(seed=4)
    start = [av.lane_index[2] for av in env.agents_vehicles]
    scene = env.scene()
    assert (
        not scene.can_change_left[scene.agents].any()
        and not scene.can_change_right[scene.agents].any()
    )
    assert scene.can_change_left[scene.kind == HV].any()  # HVs keep their side lanes
    mask = env.action_masks()
    np.testing.assert_array_equal(mask[:, LANE_LEFT], mask[:, IDLE])  # predicted as IDLE
    np.testing.assert_array_equal(mask[:, LANE_RIGHT], mask[:, IDLE])
    for action in (LANE_LEFT, LANE_RIGHT, LANE_LEFT):
        _, _, _, _, info = env.step((action,) * 4)
        assert info["action"] == (IDLE,) * 4  # executed (and rewarded) as IDLE
    assert [av.lane_index[2] for av in env.agents_vehicles] == start
    assert all(
        av.target_lane_index[2] == lane for av, lane in zip(env.agents_vehicles, start, strict=True)
    )
    # with every action (the default) the same LANE_LEFT does change lane
    env = make("merge", lanes_count=3, terminate_on="never")
    env.reset(seed=4)
    env.step((LANE_LEFT,) * 4)
    assert any(
        av.target_lane_index[2] != av.lane_index[2] or av.lane_index[2] < 2
        for av in env.agents_vehicles
    )


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_avs_ahead_start_in_front_30_m_apart_at_30_m_s(scenario: str) -> None:
    env = make(scenario, spawn="avs_ahead", initial_speed=30.0, humans_count=11)
    for seed in range(3):
        env.reset(seed=seed)
        scene = env.scene()
        avs, hvs = scene.kind == AV, scene.kind == HV
        x = scene.position[:, 0]
        assert x[avs].min() > x[hvs].max()
        np.testing.assert_allclose(np.diff(np.sort(x[avs])), 30.0, atol=1e-9)
        np.testing.assert_allclose(scene.speed[avs | hvs], 30.0, atol=1e-9)
        assert len(set(scene.lane[avs].tolist())) == 1  # one block, in the rightmost lane
        assert set(scene.lane[avs].tolist()) == {env.config["lanes_count"] - 1}


def test_av_spacing_sets_the_av_gaps() -> None:
    env = make("merge", spawn="avs_ahead", av_spacing=40.0)
    env.reset(seed=0)
    scene = env.scene()
    np.testing.assert_allclose(
        np.diff(np.sort(scene.position[scene.kind == AV, 0])), 40.0, atol=1e-9
    )


def test_merge_with_one_lane_runs_and_the_mission_hv_merges() -> None:
    env = make("merge", lanes_count=1, humans_count=10, terminate_on="never")
    accomplished = 0
    for seed in range(3):
        history = run_episode(env, seed, lambda e: (SLOWER,) * 4)
        assert set().union(
            *({lane for vid, lane in s.items() if vid != "mission"} for s in history[:-1])
        ) == {0}
        accomplished += history[-1]["mission"]["status"] == "accomplished"
    assert accomplished >= 1


@pytest.mark.parametrize("fast", [True, False])
def test_ramp_lengths_move_the_ramp_and_the_merge_lane_end(fast: bool) -> None:
    env = make("merge", ramp_lengths=[100.0, 120.0, 110.0], fast=fast)
    env.reset(seed=0)
    (obstacle,) = env.road.objects
    assert obstacle.position[0] == pytest.approx(480.0 + 110.0)
    network = env.road.network
    assert network.get_lane(("j", "k", 0)).start[0] == pytest.approx(260.0)
    assert network.get_lane(("j", "k", 0)).length == pytest.approx(100.0)
    assert network.get_lane(("b", "c", env.config["lanes_count"])).length == pytest.approx(110.0)
    assert network.get_lane(("c", "d", 0)).start[0] == pytest.approx(590.0)
    # the mission HV starts half-way along the straight ramp
    assert env.mission_vehicle is not None
    assert env.mission_vehicle.position[0] == pytest.approx(310.0, abs=10.0)
    # the default geometry is today's
    default = make("merge")
    default.reset(seed=0)
    assert default.road.objects[0].position[0] == pytest.approx(630.0)
    assert default.road.network.get_lane(("j", "k", 0)).start[0] == pytest.approx(200.0)


def test_exit_length_moves_the_off_ramp() -> None:
    env = make("exit", exit_length=35.0)
    env.reset(seed=0)
    network = env.road.network
    assert network.get_lane(("1", "2", env.config["lanes_count"])).length == pytest.approx(35.0)
    assert network.get_lane(("2", "exit", 0)).position(0.0, 0.0)[0] == pytest.approx(535.0)
    assert env.mission_vehicle is not None
    assert env.scenario.mission_status(env.mission_vehicle) == "pending"


def test_paper_aggressive_preset() -> None:
    assert PAPER_AGGRESSIVE.acc_max == 9.0 and PAPER_AGGRESSIVE.acc_clip == 6.0
    attrs = idm_attributes(PAPER_AGGRESSIVE)
    assert attrs["COMFORT_ACC_MAX"] == 9.0 and attrs["ACC_MAX"] == 6.0
    assert idm_attributes(AGGRESSIVE)["ACC_MAX"] == 12.0  # today's presets keep their clip
    env = make("merge", behaviour="paper_aggressive")
    env.reset(seed=0)
    assert {h.ACC_MAX for h in env.humans if h is not env.mission_vehicle} == {6.0}
    with pytest.raises(ValueError, match="acc_clip=-1"):
        DriverBehaviour(0, 0, 1, 1, 1, 1, 1, acc_clip=-1)


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("scenario", "config", "match"),
    [
        ("merge", {"human_lane_changes": "no"}, "human_lane_changes='no' must be True or False"),
        (
            "merge",
            {"av_actions": "lateral"},
            "av_actions='lateral' is unknown; choose one of \\['all', 'longitudinal'\\]",
        ),
        (
            "merge",
            {"spawn": "random"},
            "spawn='random' is unknown; choose one of \\['interleaved', 'avs_ahead'\\]",
        ),
        ("merge", {"av_spacing": 5}, "av_spacing=5 must be a number >= 12"),
        (
            "merge",
            {"ramp_lengths": [100, 120]},
            "ramp_lengths=\\[100, 120\\] must list three lengths",
        ),
        ("merge", {"ramp_lengths": [10, 120, 110]}, "ramp_lengths=\\[10, 120, 110\\]"),
        ("merge", {"ramp_lengths": "long"}, "ramp_lengths='long'"),
        ("exit", {"exit_length": 0}, "exit_length=0 must be a number in \\[10, 500\\]"),
        ("exit", {"lanes_count": 1}, "lanes_count=1 must be in \\[2, 6\\] in exit"),
        ("merge", {"lanes_count": 0}, "lanes_count=0 must be in \\[1, 6\\]"),
        (
            "merge",
            {"spawn": "avs_ahead", "humans_count": 40, "lanes_count": 1},
            "too many vehicles",
        ),
    ],
)
def test_bad_values_name_the_key(scenario: str, config: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        make(scenario, **config)
