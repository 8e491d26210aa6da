"""Tests of the paper §7 safety prioritizer on hand-built scenes."""

from __future__ import annotations

import doctest
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import mixedtraffic.safety.mask as mask_module
from mixedtraffic.env import MixedTrafficEnv
from mixedtraffic.safety import (
    FASTER,
    IDLE,
    LANE_LEFT,
    LANE_RIGHT,
    REPLACEMENT_ORDER,
    SLOWER,
    Intervention,
    SafetyMask,
    replace_unsafe,
    select_action,
)
from mixedtraffic.safety.wrapper import SafeActions
from mixedtraffic.scene import AV, HV, Scene, make_scene

# lanes are 4 m apart: lane 0 at y = 0, lane 1 at y = 4, lane 2 at y = 8


def closing_on_slow_leader() -> Scene:
    """An AV at 25 m/s, 40 m (bumper to bumper) behind an HV at 15 m/s in the middle lane."""
    return make_scene([[0.0, 4.0], [45.0, 4.0]], [25.0, 15.0], [AV, HV])


def test_closing_fast_on_slow_leader_makes_faster_unsafe_and_slower_safe() -> None:
    verdict = SafetyMask(threshold=1.5).evaluate(closing_on_slow_leader())
    assert not verdict.mask[0, FASTER]
    assert not verdict.mask[0, IDLE]
    assert verdict.mask[0, SLOWER]
    assert verdict.scores[0, FASTER] < verdict.scores[0, IDLE] < verdict.scores[0, SLOWER]


def test_follower_closing_fast_makes_slower_unsafe() -> None:
    # 10 m/s faster, 40 m behind: even braking at 3.5 m/s² after 0.5 s it closes in too fast
    scene = make_scene([[0.0, 4.0], [-45.0, 4.0]], [20.0, 30.0], [AV, HV])
    for others in ("reactive", "constant"):
        verdict = SafetyMask(others=others).evaluate(scene)
        assert not verdict.mask[0, SLOWER], others
        assert verdict.mask[0, FASTER], others


def tailgater(gap: float) -> Scene:
    """An AV at 25 m/s with an HV at 25 m/s ``gap`` metres (bumper to bumper) behind it."""
    return make_scene(
        [[0.0, 4.0], [-(gap + 5.0), 4.0]], [25.0, 25.0], [AV, HV], target_speed=[25, 25]
    )


def test_tailgater_that_can_brake_comfortably_leaves_slower_safe_by_default() -> None:
    # 10 m behind at the same speed: braking at 3.5 m/s² after 0.5 s keeps the gap open
    scene = tailgater(10.0)
    verdict = SafetyMask().evaluate(scene)
    assert SafetyMask().others == "reactive"
    assert verdict.mask[0].all()
    assert not SafetyMask(others="constant").evaluate(scene).mask[0, SLOWER]  # the old veto


def test_follower_that_cannot_brake_in_time_still_makes_slower_unsafe() -> None:
    # 3 m behind: the AV's SLOWER (about 8 m/s² at first) outbrakes any 3.5 m/s² follower
    assert not SafetyMask().evaluate(tailgater(3.0)).mask[0, SLOWER]
    # a follower allowed only 1 m/s² after a 1.5 s delay cannot keep 10 m open either
    weak = SafetyMask(follower_braking=1.0, follower_delay=1.5)
    assert not weak.evaluate(tailgater(10.0)).mask[0, SLOWER]


def test_followers_that_do_not_react_keep_the_constant_prediction() -> None:
    # another AV, or a crashed car, behind: no reaction is predicted for them
    for kind, crashed in ((AV, [False, False]), (HV, [False, True])):
        scene = make_scene(
            [[0.0, 4.0], [-15.0, 4.0]], [25.0, 25.0], [AV, kind], crashed=crashed,
            target_speed=[25, 25],
        )  # fmt: skip
        reactive = SafetyMask().evaluate(scene)
        constant = SafetyMask(others="constant").evaluate(scene)
        np.testing.assert_allclose(reactive.scores[0], constant.scores[0])


def test_new_follower_of_a_lane_change_does_not_react() -> None:
    # cutting in 5 m ahead of a faster car in the left lane is the AV's responsibility
    scene = make_scene([[0.0, 4.0], [-10.0, 0.0]], [20.0, 28.0], [AV, HV])
    verdict = SafetyMask().evaluate(scene)
    assert not verdict.mask[0, LANE_LEFT]
    constant = SafetyMask(others="constant").evaluate(scene)
    np.testing.assert_allclose(verdict.scores[0, LANE_LEFT], constant.scores[0, LANE_LEFT])


def test_front_and_side_conflicts_keep_the_ttc_test_by_default() -> None:
    # a leader ahead closing fast: FASTER and IDLE stay unsafe under the default prediction
    verdict = SafetyMask().evaluate(closing_on_slow_leader())
    constant = SafetyMask(others="constant").evaluate(closing_on_slow_leader())
    assert not verdict.mask[0, FASTER] and not verdict.mask[0, IDLE]
    np.testing.assert_allclose(verdict.scores, constant.scores)
    # a lane change into a car alongside still scores an overlap now, even with a tailgater
    scene = make_scene([[0.0, 4.0], [1.0, 0.0], [-15.0, 4.0]], [25.0, 25.0, 25.0], [AV, HV, HV])
    alongside = SafetyMask().evaluate(scene)
    assert alongside.scores[0, LANE_LEFT] == -SafetyMask().overlap_reference
    assert alongside.mask[0, SLOWER]


def test_car_alongside_makes_lane_change_unsafe_immediately() -> None:
    # HV in the left lane, 1 m ahead: overlapping lengthwise
    scene = make_scene([[0.0, 4.0], [1.0, 0.0]], [25.0, 25.0], [AV, HV])
    verdict = SafetyMask().evaluate(scene)
    assert verdict.scores[0, LANE_LEFT] == -SafetyMask().overlap_reference  # overlap now: lowest
    assert not verdict.mask[0, LANE_LEFT]
    assert verdict.mask[0, [IDLE, LANE_RIGHT, FASTER, SLOWER]].all()


def test_car_entering_the_lane_counts() -> None:
    # an HV in the right lane, just ahead, steering into the AV's lane
    scene = make_scene(
        [[0.0, 4.0], [8.0, 8.0]], [25.0, 20.0], [AV, HV], target_lane=[1, 1], lanes_count=3
    )
    assert not SafetyMask().evaluate(scene).mask[0, IDLE]
    straight = make_scene([[0.0, 4.0], [8.0, 8.0]], [25.0, 20.0], [AV, HV])
    assert SafetyMask().evaluate(straight).mask[0, IDLE]


def test_empty_road_makes_everything_safe() -> None:
    scene = make_scene([[0.0, 4.0]], [25.0], [AV])
    verdict = SafetyMask().evaluate(scene)
    assert verdict.mask.all()
    assert np.isinf(verdict.scores).all()


def test_unreachable_lane_change_scores_like_idle() -> None:
    scene = make_scene([[0.0, 0.0], [45.0, 0.0]], [30.0, 20.0], [AV, HV])  # leftmost lane
    verdict = SafetyMask().evaluate(scene)
    assert verdict.scores[0, LANE_LEFT] == verdict.scores[0, IDLE]


def test_threshold_zero_disables_the_mask() -> None:
    scene = make_scene([[0.0, 4.0], [1.0, 0.0], [12.0, 4.0]], [30.0, 25.0, 10.0], [AV, HV, HV])
    assert not SafetyMask(threshold=1.5).evaluate(scene).mask.all()
    verdict = SafetyMask(threshold=0.0).evaluate(scene)
    assert verdict.mask.all()
    assert not SafetyMask(threshold=0.0).enabled


def test_all_agents_and_idm_option_agree_on_a_free_leader() -> None:
    scene = make_scene(
        [[0.0, 4.0], [45.0, 4.0], [200.0, 0.0], [230.0, 0.0]], [30.0, 20.0, 25.0, 25.0],
        [AV, HV, AV, HV],
    )  # fmt: skip
    constant = SafetyMask().evaluate(scene)
    idm = SafetyMask(others="idm").evaluate(scene)
    assert constant.scores.shape == constant.mask.shape == (2, 5)
    np.testing.assert_allclose(constant.scores, idm.scores)
    assert constant.mask[1].all()  # the second AV has a free lane at its own speed


def test_idm_follower_brakes_for_a_slowing_av() -> None:
    scene = make_scene([[0.0, 4.0], [-30.0, 4.0]], [25.0, 25.0], [AV, HV], target_speed=[25, 25])
    constant = SafetyMask(threshold=2.0).evaluate(scene)
    idm = SafetyMask(threshold=2.0, others="idm").evaluate(scene)
    assert idm.scores[0, SLOWER] > constant.scores[0, SLOWER]


def test_default_target_speeds_are_the_envs() -> None:
    # a SafetyMask() passed to the default env is accepted, and predicts with the AVs' real
    # set-points
    speeds = MixedTrafficEnv.default_config()["av_target_speeds"]
    assert SafetyMask().target_speeds == tuple(speeds)
    env = gym.make("mixedtraffic/merge-v0", config={"safety": SafetyMask()})  # raised before
    env.reset(seed=0)
    assert env.unwrapped.safety_assessment() is not None
    env.close()


def test_bad_parameters_name_the_parameter() -> None:
    with pytest.raises(ValueError, match="threshold"):
        SafetyMask(threshold=-1.0)
    with pytest.raises(ValueError, match="others=.*'reactive', 'constant', 'idm'"):
        SafetyMask(others="psychic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="follower_braking"):
        SafetyMask(follower_braking=0.0)
    with pytest.raises(ValueError, match="follower_delay"):
        SafetyMask(follower_delay=-0.1)
    with pytest.raises(ValueError, match="q_values \\(1, 5\\), mask \\(1, 4\\)"):
        select_action(np.zeros(5), np.ones(4, bool), np.zeros(5))


@pytest.mark.parametrize(
    ("parameters", "match"),
    [
        ({"threshold": "1.5"}, "threshold='1.5' must be a finite number"),
        ({"threshold": float("nan")}, "threshold=nan"),
        ({"follower_delay": "x"}, "follower_delay='x'"),
        ({"follower_braking": None}, "follower_braking=None"),
        ({"step": 1e-9}, "at most 1000 planning steps"),
        ({"horizon": 1e9, "step": 1e6}, "over at most 60 s"),
        ({"target_speeds": ("a", "b")}, "target_speeds=\\('a', 'b'\\)"),
        ({"target_speeds": (10.0, float("nan"))}, "target_speeds="),
        ({"others": ["idm"]}, "others=\\['idm'\\]"),
    ],
)
def test_wrong_types_and_unbounded_plans_are_refused_before_any_work(
    parameters: dict[str, Any], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        SafetyMask(**parameters)
    # numpy numbers are fine
    assert SafetyMask(threshold=np.float32(1.5), horizon=np.int64(3)).steps == 12


# -- Algorithm 3 --------------------------------------------------------------------------------

Q = np.array([0.0, 1.0, 5.0, 3.0, 2.0])  # greedy: LANE_RIGHT, then FASTER, SLOWER


def test_test_mode_is_greedy_among_safe_actions() -> None:
    mask = np.array([True, True, False, True, True])
    scores = np.array([9.0, 9.0, 0.5, 2.0, np.inf])
    assert select_action(Q, mask, scores) == FASTER


def test_does_not_pick_the_safest_action_when_a_safe_greedy_one_exists() -> None:
    mask = np.ones(5, bool)
    scores = np.array([np.inf, np.inf, 1.6, 2.0, np.inf])  # LANE_RIGHT barely safe
    assert select_action(Q, mask, scores) == LANE_RIGHT


def test_all_unsafe_falls_back_to_highest_score() -> None:
    mask = np.zeros(5, bool)
    scores = np.array([0.0, 0.4, 0.0, 0.2, 1.1])
    assert select_action(Q, mask, scores) == SLOWER


def test_all_unsafe_scene_falls_back_to_highest_score() -> None:
    # boxed in: slow leader close ahead, fast follower close behind, cars alongside on both sides
    scene = make_scene(
        [[0.0, 4.0], [12.0, 4.0], [-12.0, 4.0], [0.0, 0.0], [0.0, 8.0]],
        [25.0, 15.0, 32.0, 25.0, 25.0],
        [AV, HV, HV, HV, HV],
    )
    verdict = SafetyMask().evaluate(scene)
    assert verdict.all_unsafe[0]
    chosen = select_action(np.zeros((1, 5)), verdict.mask, verdict.scores)
    assert verdict.scores[0, chosen[0]] == verdict.scores[0].max()


@pytest.mark.parametrize("compiled", [True, False])
def test_where_every_action_overlaps_the_fallback_puts_the_overlap_off_longest(
    compiled: bool,
) -> None:
    # one lane, a car stopped 55 m ahead of an AV at 25 m/s: every action runs into it within
    # the horizon (SLOWER sheds 5 m/s per decision). The paper's score, 0 for every overlap,
    # left the choice to the policy's preference; the overlap's time ranks them: braking puts
    # it off longest, FASTER brings it soonest
    scene = make_scene(
        [[0.0, 0.0], [60.0, 0.0]], [25.0, 0.0], [AV, HV], lanes_count=1, target_speed=[25.0, 0.0]
    )
    mask = SafetyMask(compiled=compiled)
    verdict = mask.evaluate(scene)
    assert verdict.all_unsafe[0]
    scores = verdict.scores[0]
    assert (scores < 0).all() and (scores >= -mask.overlap_reference).all()
    assert scores[SLOWER] > scores[IDLE] > scores[FASTER]
    # whatever the preference, the fallback brakes (IDLE preferred here, FASTER most)
    preference = np.array([[0.0, 1.0, 0.0, 2.0, -1.0]])
    assert select_action(preference, verdict.mask, verdict.scores)[0] == SLOWER
    # and the scripted rule's replacement too
    executed, _ = replace_unsafe((FASTER,), verdict)
    assert executed[0] == SLOWER


@pytest.mark.parametrize("compiled", [True, False])
def test_a_lane_change_needs_room_in_the_lane_it_enters(compiled: bool) -> None:
    # as seen before random AVs crashed: a car 0.1 m ahead of the AV's bumper in the lane to
    # its left, at the AV's speed. Nothing closes, so the TTC test alone passes LANE_LEFT
    # (score inf), but the AV would enter that lane with no room at all
    ahead = make_scene([[0.0, 4.0], [5.1, 0.0]], [25.0, 25.0], [AV, HV])
    paper = SafetyMask(lane_change_headway=0.0, compiled=compiled).evaluate(ahead)
    roomy = SafetyMask(compiled=compiled).evaluate(ahead)
    assert paper.mask[0, LANE_LEFT] and not roomy.mask[0, LANE_LEFT]
    assert roomy.scores[0, LANE_LEFT] < 0  # scored as an overlap
    # the lanes it keeps are scored as before
    keep = [IDLE, LANE_RIGHT, FASTER, SLOWER]
    np.testing.assert_allclose(roomy.scores[0, keep], paper.scores[0, keep])
    # behind: a car 9 m back in the left lane at 25 m/s (0.36 s of headway after the change)
    behind = make_scene([[0.0, 4.0], [-14.0, 0.0]], [25.0, 25.0], [AV, HV])
    paper = SafetyMask(lane_change_headway=0.0, compiled=compiled).evaluate(behind)
    assert paper.mask[0, LANE_LEFT]
    assert not SafetyMask(compiled=compiled).evaluate(behind).mask[0, LANE_LEFT]
    # with 1.2 s of room both ways the change is safe again (the default asks for 0.5 s)
    room = make_scene([[0.0, 4.0], [35.0, 0.0], [-35.0, 0.0]], [25.0, 25.0, 25.0], [AV, HV, HV])
    assert SafetyMask(compiled=compiled).evaluate(room).mask[0, LANE_LEFT]


def test_lane_change_headway_must_be_a_number_at_least_zero() -> None:
    for bad in (-0.5, float("nan"), "1"):
        with pytest.raises(ValueError, match="lane_change_headway"):
            SafetyMask(lane_change_headway=bad)  # type: ignore[arg-type]


def test_select_action_is_vectorised_over_agents() -> None:
    q = np.stack([Q, Q[::-1]])
    mask = np.array([[True, True, False, True, True], [True] * 5])
    np.testing.assert_array_equal(select_action(q, mask, np.ones((2, 5))), [FASTER, LANE_RIGHT])


def test_an_unsafe_scripted_action_becomes_the_first_safe_one_in_the_order() -> None:
    scene = make_scene([[0.0, 4.0], [45.0, 4.0]], [30.0, 20.0], [AV, HV])
    verdict = SafetyMask().evaluate(scene)
    safe = [a for a in range(5) if verdict.mask[0, a]]
    assert 0 < len(safe) < 5
    for chosen in range(5):
        executed, interventions = replace_unsafe((chosen,), verdict, REPLACEMENT_ORDER)
        expected = chosen if chosen in safe else next(a for a in REPLACEMENT_ORDER if a in safe)
        assert executed[0] == expected
        assert len(interventions) == (chosen not in safe)


# -- interventions and the wrapper ---------------------------------------------------------------


def test_intervention_records_original_score_and_replacement() -> None:
    scene = make_scene([[0.0, 4.0], [45.0, 4.0], [500.0, 4.0]], [30.0, 20.0, 25.0], [AV, HV, AV])
    verdict = SafetyMask().evaluate(scene)
    executed, records = replace_unsafe((FASTER, FASTER), verdict)
    assert executed[1] == FASTER  # the second AV is alone: no intervention
    assert records == (
        Intervention(
            agent=0,
            original=FASTER,
            original_score=float(verdict.scores[0, FASTER]),
            replacement=int(executed[0]),
            replacement_score=float(verdict.scores[0, executed[0]]),
        ),
    )
    assert executed[0] == SLOWER  # IDLE is unsafe too; SLOWER is next in the preference
    assert "FASTER" in str(records[0]) and "SLOWER" in str(records[0])


class FakeTrafficEnv(gym.Env[np.ndarray, tuple[int, ...]]):
    """Two AVs and one slow HV, driven by nothing: just enough env for the wrapper."""

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(1,))
        per_agent: list[gym.Space[Any]] = [gym.spaces.Discrete(5), gym.spaces.Discrete(5)]
        self.action_space = gym.spaces.Tuple(per_agent)
        self.received: list[tuple[int, ...]] = []

    def scene(self) -> Scene:
        return make_scene([[0.0, 4.0], [45.0, 4.0], [300.0, 4.0]], [30.0, 20.0, 25.0], [AV, HV, AV])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        return np.zeros(1), {}

    def step(self, action: tuple[int, ...]) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.received.append(tuple(action))
        return np.zeros(1), 0.0, False, False, {"crashed": False}


def test_wrapper_replaces_unsafe_actions_and_reports_them() -> None:
    fake = FakeTrafficEnv()
    env = SafeActions(fake, SafetyMask())
    assert isinstance(env, SafeActions)
    env.reset(seed=0)
    _, _, _, _, info = env.step((FASTER, LANE_LEFT))
    assert fake.received == [(SLOWER, LANE_LEFT)]
    assert info["executed_action"] == (SLOWER, LANE_LEFT)
    assert [(r.agent, r.original) for r in info["safety_interventions"]] == [(0, FASTER)]
    assert info["safety_scores"].shape == info["safety_mask"].shape == (2, 5)
    assert info["crashed"] is False
    assert env.action_masks().shape == (2, 5)
    disabled = SafeActions(FakeTrafficEnv(), SafetyMask(threshold=0.0))
    _, _, _, _, info = disabled.step((FASTER, LANE_LEFT))
    assert info["safety_interventions"] == ()


def traffic_scenes() -> list[Scene]:
    """Scenes of seeded random-action episodes: both scenarios, every behaviour, crashes
    included."""
    scenes = []
    for scenario in ("merge", "exit"):
        for k, behaviour in enumerate(("aggressive", "moderate", "conservative", "mixed")):
            env = MixedTrafficEnv(scenario, config={"behaviour": behaviour, "safety": None})
            env.reset(seed=k)
            rng = np.random.default_rng(k)
            for _ in range(8):
                scenes.append(env.scene())
                _, _, terminated, truncated, _ = env.step(
                    tuple(int(a) for a in rng.integers(5, size=4))
                )
                if terminated or truncated:
                    env.reset(seed=k + 10)
    return scenes


@pytest.mark.parametrize("others", ["reactive", "constant"])
def test_compiled_scores_equal_the_numpy_path(others: str) -> None:
    scenes = [*traffic_scenes(), closing_on_slow_leader(), tailgater(6.0), tailgater(30.0)]
    crashed = traffic_scenes()[3]
    scenes.append(
        type(crashed)(**{**crashed.__dict__, "crashed": np.arange(crashed.count) % 3 == 0})
    )
    assert any(scene.crashed.any() for scene in scenes)
    compiled, plain = SafetyMask(others=others), SafetyMask(others=others, compiled=False)
    for scene in scenes:
        a, b = compiled.evaluate(scene), plain.evaluate(scene)
        np.testing.assert_allclose(a.scores, b.scores, rtol=1e-12, atol=0)  # inf where inf
        np.testing.assert_array_equal(a.mask, b.mask)
    masked = [plain.evaluate(scene).mask for scene in scenes]
    assert any(not m.all() for m in masked) and any(m.any() for m in masked)  # both verdicts occur


FLOOR_10 = (10.0, 15.0, 20.0, 25.0, 30.0)  # set-points that cannot stop the AV
TO_STANDSTILL = (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)


def stopped_traffic(gap: float, speed: float) -> Scene:
    """An AV at ``speed`` [m/s] ``gap`` metres (bumper to bumper) behind a standing HV, on a
    one-lane road (no way round it)."""
    return make_scene(
        [[0.0, 0.0], [gap + 5.0, 0.0]],
        [speed, 0.0],
        [AV, HV],
        target_speed=[speed, 0.0],
        lanes_count=1,
    )


def test_an_action_into_a_dead_end_is_unsafe() -> None:
    # 10 m/s, 50 m behind standing traffic, lowest set-point 10 m/s: IDLE's own TTC stays 2 s over
    # the 3 s horizon, but a second later the AV is 40 m behind it at 10 m/s with no action left
    scene = stopped_traffic(50.0, 10.0)
    one_step = SafetyMask(target_speeds=FLOOR_10, look_ahead=0.0).evaluate(scene)
    assert one_step.mask[0, IDLE] and one_step.scores[0, IDLE] == pytest.approx(2.0, abs=0.01)
    ruled = SafetyMask(target_speeds=FLOOR_10).evaluate(scene)
    assert not ruled.mask[0, IDLE] and not ruled.mask[0, SLOWER] and ruled.all_unsafe[0]
    assert ruled.scores[0, IDLE] == pytest.approx(1.0, abs=0.05)  # the best of the next decision
    # with set-points down to standstill, braking in time is possible, so IDLE is no dead end
    braking = SafetyMask(target_speeds=TO_STANDSTILL).evaluate(scene)
    assert braking.mask[0, IDLE] and braking.mask[0, SLOWER] and not braking.mask[0, FASTER]


def test_braking_early_stays_safe_and_keeping_speed_into_stopped_traffic_does_not() -> None:
    # 20 m/s, 90.2 m behind standing traffic: IDLE's own TTC is just above 1.5 s, but after one
    # more second at 20 m/s even SLOWER (to 15 m/s) closes to a TTC below 1.5 s
    scene = stopped_traffic(90.2, 20.0)
    one_step = SafetyMask(target_speeds=TO_STANDSTILL, look_ahead=0.0).evaluate(scene)
    assert one_step.mask[0, IDLE]
    ruled = SafetyMask(target_speeds=TO_STANDSTILL).evaluate(scene)
    assert not ruled.mask[0, IDLE] and not ruled.mask[0, FASTER]
    assert ruled.mask[0, SLOWER]  # braking now stays safe
    # the rule only ever lowers a score
    assert np.all(ruled.scores <= one_step.scores + 1e-12)


def test_the_env_looks_ahead_to_its_next_decision() -> None:
    env = MixedTrafficEnv("merge", config={"policy_frequency": 2, "simulation_frequency": 16})
    assert env._safety is not None and env._safety.look_ahead == 0.5
    env = MixedTrafficEnv("merge", config={"safety": {"look_ahead": 0.0}})
    assert env._safety is not None and env._safety.look_ahead == 0.0


def test_look_ahead_is_validated() -> None:
    for bad in (-1.0, float("nan"), "1"):
        with pytest.raises(ValueError, match="look_ahead"):
            SafetyMask(look_ahead=bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("look_ahead", [0.0, 1.0])
def test_dead_end_rule_agrees_between_the_compiled_and_numpy_paths(look_ahead: float) -> None:
    scenes = [stopped_traffic(50.0, 10.0), stopped_traffic(90.2, 20.0), *traffic_scenes()[::4]]
    for others in ("reactive", "constant"):
        compiled = SafetyMask(others=others, look_ahead=look_ahead, target_speeds=TO_STANDSTILL)
        plain = SafetyMask(
            others=others, look_ahead=look_ahead, target_speeds=TO_STANDSTILL, compiled=False
        )
        for scene in scenes:
            np.testing.assert_allclose(
                compiled.evaluate(scene).scores, plain.evaluate(scene).scores, rtol=1e-9
            )


def test_module_doctests() -> None:
    result = doctest.testmod(mask_module)
    assert result.attempted > 0 and result.failed == 0


def test_one_mask_factory_for_every_caller() -> None:
    from mixedtraffic.env import safety_mask
    from mixedtraffic.viz.widgets import PanelSettings

    speeds = (12.0, 18.0, 24.0, 30.0)
    mask = safety_mask(
        {"av_target_speeds": speeds, "safety": {"threshold": 2.0, "others": "constant"}}
    )
    assert (
        mask is not None
        and mask.threshold == 2.0
        and mask.target_speeds == speeds
        and mask.others == "constant"
    )
    assert mask.look_ahead == 1.0  # the decision period of the default 1 Hz
    changed = safety_mask(
        {"av_target_speeds": speeds, "safety": {"threshold": 2.0, "others": "constant"}}, 0.5
    )
    # the rest stays
    assert changed is not None and changed.threshold == 0.5 and changed.others == "constant"
    assert safety_mask({"av_target_speeds": speeds, "safety": mask}, 3.0).threshold == 3.0  # type: ignore[union-attr]
    assert safety_mask(None, 0.0) is None and safety_mask({"safety": None}) is None
    assert safety_mask({"safety": None}, 1.5).threshold == 1.5  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="threshold"):
        safety_mask(None, -1.0)
    # the panels build theirs here, with the env's target speeds
    panel = PanelSettings(threshold=2.5, config={"av_target_speeds": speeds}).mask()
    assert panel is not None and panel.target_speeds == speeds and panel.threshold == 2.5
