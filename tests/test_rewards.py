"""Tests of the reward terms and the SVO combination (paper §5) against hand-computed values."""

from __future__ import annotations

import doctest
import math
from dataclasses import dataclass

import numpy as np
import pytest

from mixedtraffic.rewards import (
    DEFAULT_MISSION_WEIGHT,
    Cooperation,
    Crash,
    LaneChange,
    MissionAccomplished,
    MissionBonus,
    RewardContext,
    RewardTerm,
    Speed,
    SVOReward,
    Sympathy,
    default_ego_utility,
    default_reward,
    default_social,
    svo,
)
from mixedtraffic.scene import AV, HV, MISSION, Scene, make_scene

IDLE, LANE_LEFT, LANE_RIGHT, SLOWER = 1, 0, 2, 4


def context(scene: Scene, actions: list[int] | None = None, **kwargs: object) -> RewardContext:
    acts = np.array(actions if actions is not None else [IDLE] * scene.agents.size)
    return RewardContext(scene=scene, actions=acts, **kwargs)  # type: ignore[arg-type]


def busy_scene(**kwargs: object) -> Scene:
    """Ego AV at x = 0 (25 m/s), another AV 20 m ahead, HVs at 10 m and 40 m, mission HV."""
    return make_scene(
        [[0, 0], [20, 0], [10, 4], [-40, 4], [30, 8]],
        [25, 28, 22, 30, 20],
        [AV, AV, HV, HV, MISSION],
        **kwargs,  # type: ignore[arg-type]
    )


# ---------------------------------------------------------------- the environment's context


def test_context_keeps_the_env_constructor() -> None:
    scene = busy_scene()
    ctx = RewardContext(
        scene=scene,
        actions=np.array([1, 1]),
        mission_accomplished_at=None,
        new_crashes=np.zeros(scene.count, bool),
        dt=1.0,
    )
    assert isinstance(default_reward()(ctx, 0), float)


# ---------------------------------------------------------------- ego terms


def test_ego_terms_by_hand() -> None:
    scene = busy_scene(crashed=[False, True, False, False, False])
    ctx = context(scene, [LANE_LEFT, IDLE])
    assert Speed()(ctx, 0) == pytest.approx(0.5)  # (25 - 20) / (30 - 20)
    assert Speed()(ctx, 1) == pytest.approx(0.8)
    assert Speed(low=10, high=20)(ctx, 0) == 1.0  # clipped
    assert Crash()(ctx, 0) == 0.0 and Crash()(ctx, 1) == 1.0
    assert LaneChange()(ctx, 0) == 1.0 and LaneChange()(ctx, 1) == 0.0
    assert context(scene, [LANE_RIGHT, SLOWER]).actions.tolist() == [2, 4]
    assert LaneChange()(context(scene, [LANE_RIGHT, SLOWER]), 1) == 0.0
    ego = default_ego_utility()
    assert ego(ctx, 0) == pytest.approx(0.5 - 0.05)
    assert ego(ctx, 1) == pytest.approx(0.8 - 5.0)


def test_crash_event_only_needs_new_crashes() -> None:
    scene = busy_scene(crashed=[True, False, False, False, False])
    new = np.array([False] * 5)
    assert Crash(event_only=True)(context(scene, new_crashes=new), 0) == 0.0
    assert Crash()(context(scene, new_crashes=new), 0) == 1.0
    with pytest.raises(ValueError, match="new_crashes"):
        Crash(event_only=True)(context(scene), 0)


# ---------------------------------------------------------------- social terms


def test_closer_hv_weighs_more_by_the_distance_ratio_to_the_power_lambda() -> None:
    for lam in (1.0, 2.0):
        sympathy = Sympathy(distance_exponent=lam)
        values = {}
        for d in (20.0, 60.0):
            scene = make_scene([[0, 0], [d, 0]], [25, 25], [AV, HV])
            values[d] = sympathy(context(scene), 0)
        assert values[20.0] / values[60.0] == pytest.approx((60.0 / 20.0) ** lam)
        # by hand: u = 0.5 (25 m/s), d̂ = 20 / 5 = 4
        assert values[20.0] == pytest.approx(0.5 / 4.0**lam)


def test_social_terms_by_hand() -> None:
    ctx = context(busy_scene())
    # other AV at 20 m, 28 m/s: u = 0.8, d̂ = 4
    assert Cooperation()(ctx, 0) == pytest.approx(0.8 / 4)
    # HV at (10, 4): u = 0.2; HV at (-40, 4): u = 1; mission HV at (30, 8): u = 0
    d1, d2 = math.hypot(10, 4) / 5, math.hypot(40, 4) / 5
    assert Sympathy()(ctx, 0) == pytest.approx(0.2 / d1 + 1.0 / d2)
    assert Sympathy(importance=3.0)(ctx, 0) == pytest.approx(3 * (0.2 / d1 + 1.0 / d2))
    assert Sympathy(kinds=(HV,))(ctx, 0) == pytest.approx(0.2 / d1 + 1.0 / d2)
    assert Cooperation(utility=Crash())(ctx, 0) == 0.0


def test_cooperation_excludes_the_ego_and_distances_are_floored() -> None:
    scene = make_scene([[0, 0], [1, 0]], [25, 25], [AV, AV])  # 1 m apart (overlapping)
    ctx = context(scene)
    # d = 1 m is floored at d_0 = 5 m: d̂ = 1, so the weight is W = 1
    assert Cooperation()(ctx, 0) == pytest.approx(0.5)
    assert Cooperation(distance_floor=0.5)(ctx, 0) == pytest.approx(0.5 / 2)
    alone = make_scene([[0, 0], [0, 8]], [25, 25], [AV, HV])
    assert Cooperation()(context(alone), 0) == 0.0


def test_average_is_the_mean_over_observed_vehicles_and_ignores_their_number() -> None:
    one = make_scene([[0, 0], [20, 0]], [25, 30], [AV, HV])
    three = make_scene([[0, 0], [20, 0], [20, 4], [-20, 0]], [25, 30, 30, 30], [AV, HV, HV, HV])
    for scene in (one, three):
        assert Sympathy(distance_exponent=0.0, average=True)(context(scene), 0) == pytest.approx(
            1.0
        )
    assert Sympathy(distance_exponent=0.0)(context(three), 0) == pytest.approx(3.0)
    mixed = make_scene([[0, 0], [20, 0], [40, 0]], [25, 30, 20], [AV, HV, HV])
    d_hat = np.array([4.0, 8.0])
    expected = np.mean(2.0 / d_hat * np.array([1.0, 0.0]))
    assert Sympathy(importance=2.0, average=True)(context(mixed), 0) == pytest.approx(expected)
    alone = make_scene([[0, 0]], [25], [AV])
    assert Sympathy(average=True)(context(alone), 0) == 0.0
    assert "mean_" in repr(Sympathy(average=True))
    with pytest.raises(ValueError, match="average"):
        Sympathy(average=1)  # type: ignore[arg-type]


def test_unobserved_vehicles_do_not_count() -> None:
    scene = make_scene([[0, 0], [150, 0]], [25, 25], [AV, HV])
    assert Sympathy()(context(scene), 0) == 0.0
    assert Sympathy(perception_range=200.0)(context(scene), 0) == pytest.approx(0.5 / 30)


def test_social_utility_must_be_per_vehicle() -> None:
    with pytest.raises(ValueError, match="utility="):
        Sympathy(utility=Speed() + LaneChange())
    with pytest.raises(ValueError, match="perception_range=-1"):
        Cooperation(perception_range=-1.0)
    assert (2 * Speed() - Crash()).per_vehicle


# ---------------------------------------------------------------- mission bonus


def mission_episode(
    bonus: RewardTerm, accomplished_at: float | None, mission_x: float
) -> list[float]:
    """Bonus of AV 0 over steps t = 0..6 (dt = 1 s) with the mission HV ``mission_x`` ahead."""
    base = make_scene([[0, 0], [mission_x, 4]], [25, 25], [AV, MISSION])
    paid = []
    for t in range(7):
        scene = Scene(**{**base.__dict__, "time": float(t)})
        paid.append(bonus(context(scene, mission_accomplished_at=accomplished_at, dt=1.0), 0))
    return paid


def test_mission_bonus_is_paid_once_per_window() -> None:
    d_hat = math.hypot(30, 4) / 5
    paid = mission_episode(MissionBonus(), accomplished_at=2.0, mission_x=30.0)
    assert paid[2] == pytest.approx(10.0 / d_hat)
    assert sum(p > 0 for p in paid) == 1
    spread = mission_episode(MissionBonus(window=3.0), accomplished_at=2.0, mission_x=30.0)
    assert [p > 0 for p in spread] == [False, False, True, True, True, False, False]
    assert sum(spread) == pytest.approx(10.0 / d_hat)  # one bonus in total over the window
    squared = mission_episode(MissionBonus(distance_exponent=2.0), 2.0, 30.0)
    assert max(squared) == pytest.approx(10.0 / d_hat**2)


def test_mission_bonus_is_never_paid_to_unobserved_vehicles_or_while_pending() -> None:
    assert sum(mission_episode(MissionBonus(), accomplished_at=2.0, mission_x=150.0)) == 0.0
    assert sum(mission_episode(MissionBonus(), accomplished_at=None, mission_x=30.0)) == 0.0


def test_own_mission_counts_only_for_the_vehicle_with_the_mission() -> None:
    scene = make_scene([[0, 0], [30, 0]], [25, 25], [AV, AV])
    ctx = context(scene, missions_accomplished_at={1: 0.0})
    assert MissionAccomplished()(ctx, 0) == 0.0 and MissionAccomplished()(ctx, 1) == 1.0
    assert MissionBonus()(ctx, 0) == pytest.approx(10.0 / 6)  # AV 1's mission, 30 m away


# ---------------------------------------------------------------- SVO combination


def test_phi_zero_is_exactly_the_ego_utility() -> None:
    ctx = context(busy_scene(), mission_accomplished_at=0.0)
    reward = SVOReward(0.0)
    for agent in (0, 1):
        assert reward(ctx, agent) == default_ego_utility()(ctx, agent)
    assert default_social()(ctx, 0) != 0.0  # the social part is there, but weighs nothing


def test_phi_half_pi_is_exactly_the_social_sum() -> None:
    ctx = context(busy_scene(), mission_accomplished_at=0.0)
    reward = SVOReward(math.pi / 2)
    social = (
        Cooperation(average=True)
        + Sympathy(average=True)
        + MissionBonus(weight=DEFAULT_MISSION_WEIGHT, distance_exponent=0.0, credit="follower")
    )
    for agent in (0, 1):
        assert reward(ctx, agent) == social(ctx, agent)
    assert SVOReward.from_degrees(90)(ctx, 0) == social(ctx, 0)


def test_svo_mixes_ego_and_social_by_cos_and_sin() -> None:
    ctx = context(busy_scene())
    ego, social = default_ego_utility()(ctx, 0), default_social()(ctx, 0)
    reward = SVOReward.from_degrees(30)
    assert reward.phi == pytest.approx(math.pi / 6)
    assert reward(ctx, 0) == pytest.approx(math.sqrt(3) / 2 * ego + 0.5 * social)


def test_phi_outside_the_range_is_an_error_naming_it() -> None:
    for bad in (-0.1, 1.6, math.nan, True):
        with pytest.raises(ValueError, match=r"phi=.*\[0, π/2\]"):
            SVOReward(bad)
    with pytest.raises(ValueError, match=r"degrees=100 .*\[0, 90\]"):
        SVOReward.from_degrees(100)


def test_decompose_lists_every_term_and_adds_up() -> None:
    ctx = context(busy_scene(), [LANE_LEFT, IDLE], mission_accomplished_at=0.0)
    reward = SVOReward.from_degrees(30)
    parts = reward.decompose(ctx, 0)
    assert set(parts) == {
        "ego/speed",
        "ego/crash",
        "ego/lane_change",
        "ego/mission",
        "social/cooperation",
        "social/sympathy",
        "social/mission_bonus",
        "ego",
        "social",
        "svo",
    }
    assert parts["ego/lane_change"] == pytest.approx(-0.05)
    assert parts["ego"] == pytest.approx(sum(v for k, v in parts.items() if k.startswith("ego/")))
    assert parts["social"] == pytest.approx(
        sum(v for k, v in parts.items() if k.startswith("social/"))
    )
    assert parts["svo"] == pytest.approx(reward(ctx, 0))


def test_default_reward_is_the_documented_svo_reward() -> None:
    reward = default_reward()
    assert reward == SVOReward(math.pi / 4, default_ego_utility(), default_social())
    assert reward.phi_degrees == pytest.approx(45.0)


# ---------------------------------------------------------------- composition


def test_terms_compose_with_plus_minus_and_scalars() -> None:
    ctx = context(busy_scene(crashed=[True, False, False, False, False]))
    term = 2 * Speed() - 5 * Crash() + LaneChange() * 0.5
    assert term(ctx, 0) == pytest.approx(2 * 0.5 - 5.0)
    assert 2 * (3 * Speed()) == 6 * Speed()
    assert sum([Speed(), Crash()]) == Speed() + Crash()
    assert hash(term) == hash(2 * Speed() - 5 * Crash() + 0.5 * LaneChange())
    assert term.decompose(ctx, 0) == pytest.approx(
        {"speed": 1.0, "crash": -5.0, "lane_change": 0.0}
    )
    assert (Speed() + Speed(low=0, high=50)).decompose(ctx, 0).keys() == {"speed", "speed#2"}


def test_repr_reads_like_the_formula() -> None:
    assert repr(Speed() - 5 * Crash()) == "speed[20–30 m/s] − 5·crash"
    text = repr(SVOReward.from_degrees(30))
    assert text.startswith("cos(30°)·[speed[20–30 m/s] − 5·crash − 0.05·lane_change")
    assert "sin(30°)·[cooperation(mean_AV≤100m 1/d̂^1·(speed[20–30 m/s] − 5·crash)" in text
    assert "mission_bonus(Σ_any≤100m 200/d̂^0·accomplished[1 step, AV follower]; d₀=5 m)" in text
    assert repr(MissionBonus()) == "mission_bonus(Σ_any≤100m 10/d̂^1·accomplished[1 step]; d₀=5 m)"


# ---------------------------------------------------------------- a term of your own


def test_a_custom_harsh_braking_term_composes_with_the_default() -> None:
    @dataclass(frozen=True, repr=False)
    class HarshBraking(RewardTerm):
        threshold: float = 3.0  # [m/s²]
        name: str = "harsh_braking"

        def __call__(self, ctx: RewardContext, agent: int) -> float:
            return float(-ctx.acceleration[ctx.agent_slot(agent)] > self.threshold)

    reward = default_reward() - 0.5 * HarshBraking()
    before = make_scene([[0, 0], [0, 4], [40, 0]], [25, 25, 25], [AV, AV, HV])
    after = make_scene([[24, 0], [23, 4], [65, 0]], [23, 20, 25], [AV, AV, HV])
    ctx = context(after, [SLOWER, SLOWER], previous_scene=before)
    assert reward.decompose(ctx, 0)["harsh_braking"] == 0.0  # -2 m/s²: mild
    assert reward.decompose(ctx, 1)["harsh_braking"] == -0.5  # -5 m/s²: harsh
    assert reward(ctx, 1) == pytest.approx(default_reward()(ctx, 1) - 0.5)
    assert repr(reward).endswith(" − 0.5·harsh_braking")


def test_module_examples_run() -> None:
    result = doctest.testmod(svo)  # the examples of the rewards package are in svo's docstring
    assert result.attempted > 0 and result.failed == 0


# ---------------------------------------------------------------- mission credit


def merged_scene() -> tuple[Scene, Scene]:
    """Before / after the mission HV (ramp, slot 2) merges into lane 1 of a two-lane road.

    AV 0 is 40 m behind it in lane 1 (it opened the gap), AV 1 escorts it 2 m ahead, AV 2 is
    70 m behind AV 0, AV 3 drives beside it in lane 0; an HV sits between AV 0 and the mission.
    """
    x = [[-40.0, 4.0], [2.0, 4.0], [-110.0, 4.0], [0.0, 0.0], [-20.0, 4.0], [0.0, 8.0]]
    kinds = [AV, AV, AV, AV, HV, MISSION]
    before = make_scene(x, [20.0] * 6, kinds, lane=[1, 1, 1, 0, 1, 2], lanes_count=2)
    after = make_scene(x, [20.0] * 6, kinds, lane=[1, 1, 1, 0, 1, 1], lanes_count=2)
    return before, after


def test_follower_credit_pays_the_av_that_opened_the_gap() -> None:
    before, after = merged_scene()
    ctx = RewardContext(
        scene=after, actions=np.full(4, IDLE), mission_accomplished_at=0.0, previous_scene=before
    )
    assert svo.mission_follower(ctx, 5).tolist() == [True] + [False] * 5
    follower = MissionBonus(weight=200.0, distance_exponent=0.0, credit="follower")
    assert [follower(ctx, i) for i in range(4)] == [200.0, 0.0, 0.0, 0.0]
    nearby = MissionBonus(weight=200.0)  # the paper's form pays the escort most
    paid = [nearby(ctx, i) for i in range(4)]
    assert paid[1] == pytest.approx(200.0) and paid[0] == pytest.approx(200.0 / 8, rel=0.01)
    assert paid[1] > paid[3] > paid[0]
    assert default_social().decompose(ctx, 0)["mission_bonus"] == 200.0
    assert default_reward().decompose(ctx, 1)["social/mission_bonus"] == 0.0


def test_follower_credit_uses_the_lane_left_in_the_step() -> None:
    """Exit: the mission HV moved from lane 1 into the exit lane (slot 2) in this step."""
    x = [[-30.0, 4.0], [10.0, 4.0], [0.0, 8.0]]
    before = make_scene(x, [20.0] * 3, [AV, AV, MISSION], lane=[1, 1, 1], lanes_count=2)
    after = make_scene(x, [20.0] * 3, [AV, AV, MISSION], lane=[1, 1, 2], lanes_count=2)
    ctx = RewardContext(
        scene=after, actions=np.full(2, IDLE), mission_accomplished_at=0.0, previous_scene=before
    )
    assert svo.mission_follower(ctx, 2).tolist() == [True, False, False]
    without = RewardContext(scene=after, actions=np.full(2, IDLE), mission_accomplished_at=0.0)
    assert not svo.mission_follower(without, 2).any()  # no AV behind in the exit lane


def test_mission_credit_is_checked() -> None:
    with pytest.raises(ValueError, match="credit"):
        MissionBonus(credit="everyone")


# ---------------------------------------------------------------- ordering on scripted AVs

GAMMA = 0.95


def discounted_returns(
    policy: object, seed: int, scenario: str = "merge"
) -> tuple[float, float, str]:
    """(ego, social) discounted returns per AV of one masked episode (aggressive HVs) and the
    mission's status."""
    import gymnasium as gym

    import mixedtraffic  # noqa: F401  (registers the envs)
    from mixedtraffic.evaluation.rollout import run_rollout

    env = gym.make(f"mixedtraffic/{scenario}-v0", config={"behaviour": "aggressive"})
    rollout = run_rollout(env, policy, seed, mask=True, substeps=False)
    ego = social = 0.0
    for t, step in enumerate(rollout.steps):
        ego += GAMMA**t * float(np.mean([parts["ego"] for parts in step.reward_terms]))
        social += GAMMA**t * float(np.mean([parts["social"] for parts in step.reward_terms]))
    info = {"mission": rollout.mission}
    env.close()
    return ego, social, str(info["mission"]["status"])


@pytest.mark.parametrize("seed", [2, 3])  # seeds where the mission fails behind the blocking AVs
def test_gap_opening_out_earns_blocking_at_45_degrees_only(seed: int) -> None:
    from mixedtraffic.policies import Blocking, GapOpening

    gap, block = discounted_returns(GapOpening(), seed), discounted_returns(Blocking(), seed)
    assert discounted_returns(GapOpening(), seed) == gap  # same seed, same rollout
    assert (gap[2], block[2]) == ("accomplished", "failed")

    def svo(parts: tuple[float, float, str], degrees: float) -> float:
        c, s = SVOReward.from_degrees(degrees).weights
        return c * parts[0] + s * parts[1]

    assert svo(gap, 45) > svo(block, 45)
    assert svo(gap, 0) < svo(block, 0)
