"""Metrics (paper §8): intervals, PG and A_error formulas, episode records, policy adapters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mixedtraffic.evaluation.metrics import (
    EvaluationReport,
    across_seeds,
    adaptation_error,
    efficiency_gain,
    evaluate,
    max_distance,
    mean_interval,
    safety_gain,
    wilson_interval,
)
from mixedtraffic.evaluation.records import EpisodeRecord
from mixedtraffic.policies import (
    Blocking,
    KeepHeadway,
    PolicyInput,
    PredictPolicy,
    as_policy,
    is_learned,
)

SMALL = {"controlled_vehicles": 2, "humans_count": 6, "duration": 6}


def record(crashed: bool, mission: str, distance: float) -> EpisodeRecord:
    return EpisodeRecord(
        episode=0, seed=0, steps=10, duration=10.0, crashed=crashed, av_crashed=crashed,
        crash_time=3.0 if crashed else None, mission=mission, mission_time=5.0,
        distance={"all": distance, "av": distance, "hv": distance, "mission": distance},
        mean_speed={"all": 20.0, "av": 20.0, "hv": 20.0, "mission": 20.0}, interventions=1,
    )


def report(crashes: int, failures: int, distance: float, n: int = 10) -> EvaluationReport:
    return EvaluationReport(
        [
            record(i < crashes, "failed" if i < failures else "accomplished", distance)
            for i in range(n)
        ]
    )


def test_wilson_interval_matches_the_textbook_value() -> None:
    estimate = wilson_interval(2, 10)  # p = 0.2: Wilson 95% [0.0567, 0.5098]
    assert estimate.value == pytest.approx(20.0)
    assert (estimate.low, estimate.high) == pytest.approx((5.67, 50.98), abs=0.01)
    none = wilson_interval(0, 50)
    assert none.low == 0.0 and none.high == pytest.approx(7.13, abs=0.01)
    assert math.isnan(wilson_interval(0, 0).value)


def test_mean_interval_uses_student_t_for_few_values() -> None:
    estimate = mean_interval([1.0, 2.0, 3.0], "m")  # t(2) = 4.303, s = 1
    assert estimate.value == 2.0
    assert estimate.high - estimate.value == pytest.approx(4.303 / math.sqrt(3), rel=1e-4)
    assert mean_interval([5.0]).low == 5.0


def test_rates_gains_and_adaptation_error_follow_section_8() -> None:
    social, egoistic = report(1, 2, 400.0), report(4, 7, 380.0)
    assert social.crash.value == 10.0 and social.mission_failure.value == 20.0
    assert social.distance.value == 400.0
    assert safety_gain(social, egoistic) == pytest.approx(30.0)  # C(AV_E) - C(AV_S), pp
    assert efficiency_gain(social, egoistic) == pytest.approx(100 * 20 / 380)  # %
    # A_error = 2/3 C + 1/3 · 100 (1 - DT / DT_max)
    assert adaptation_error(social, 600.0) == pytest.approx(
        2 / 3 * 10 + 1 / 3 * 100 * (1 - 400 / 600)
    )
    assert max_distance({"duration": 20, "speed_limit": 30.0}) == 600.0
    with pytest.raises(ValueError, match="dt_max"):
        adaptation_error(social, 0.0)
    over = across_seeds([report(1, 2, 400.0), report(3, 2, 420.0)])
    assert over["C"].value == 20.0 and over["DT"].value == 410.0


def test_evaluate_records_consistent_episodes_with_a_scripted_policy() -> None:
    result = evaluate(Blocking(), "mixedtraffic/merge-v0", SMALL, episodes=3, seed=5)
    assert result.episodes == 3 and [r.seed for r in result.records] == [5, 6, 7]
    for r in result.records:
        assert r.duration == r.steps * 1.0 and r.steps <= 6
        assert r.distance["all"] > 0 and r.distance["av"] > 0
        assert r.crashed == (r.crash_time is not None)
        assert r.mission in ("accomplished", "failed") and len(r.returns) == 2
    assert result.crash.value == 100 * np.mean([r.crashed for r in result.records])
    rows = result.to_frame()
    assert len(rows) == 3 and {"distance_av", "mean_speed_all", "mission", "mean_return"} <= set(
        rows[0]
    )
    again = evaluate(Blocking(), "mixedtraffic/merge-v0", SMALL, episodes=3, seed=5)
    assert again.to_frame() == rows  # one seed, one rollout


def test_distance_per_vehicle_matches_its_speed() -> None:
    result = evaluate(KeepHeadway(), "mixedtraffic/merge-v0", SMALL, episodes=1, seed=0)
    r = result.records[0]
    if not r.crashed:  # distance ≈ mean speed · duration (speeds sampled once per step)
        assert r.distance["all"] == pytest.approx(r.mean_speed["all"] * r.duration, rel=0.1)


def test_a_rollout_and_evaluate_measure_the_same_distance_travelled() -> None:
    import gymnasium as gym

    from mixedtraffic.evaluation.rollout import run_rollout
    from mixedtraffic.policies import GapOpening

    config = {**SMALL, "behaviour": "aggressive", "safety": None}
    report = evaluate(GapOpening(), "mixedtraffic/merge-v0", config, episodes=2, seed=5, safe=False)
    env = gym.make("mixedtraffic/merge-v0", config=config)
    for record in report.records:
        # DT is the path through the decision-time positions either way
        for substeps in (False, True):
            rollout = run_rollout(env, GapOpening(), record.seed, substeps=substeps)
            assert rollout.metrics()["distance_m"] == pytest.approx(
                record.distance["all"], rel=1e-9
            )
    env.close()


def test_policy_adapters() -> None:
    import gymnasium as gym

    from mixedtraffic.evaluation.rollout import run_rollout

    class Constant:
        def q_values(self, observations: np.ndarray) -> np.ndarray:
            q = np.zeros((len(observations), 5))
            q[:, 3] = 1.0  # always FASTER
            return q

    adapted = as_policy(Constant())
    assert isinstance(adapted, PredictPolicy) and adapted.honours_mask and is_learned(Constant())
    assert not is_learned(Blocking()) and not getattr(as_policy(Blocking()), "honours_mask", False)
    unmasked = evaluate(Constant(), "mixedtraffic/merge-v0", SMALL, episodes=2, seed=0, safe=False)
    assert unmasked.interventions == 0
    # learned: masked
    masked = evaluate(Constant(), "mixedtraffic/merge-v0", SMALL, episodes=2, seed=0)
    env = gym.make("mixedtraffic/merge-v0", config=SMALL)
    rollouts = [run_rollout(env, Constant(), seed, mask=True, substeps=False) for seed in (0, 1)]
    assert masked.interventions == np.mean(
        [sum(len(s.interventions) for s in r.steps) for r in rollouts]
    )
    for step in rollouts[0].steps:  # the mask replaces exactly the unsafe FASTER choices
        assert step.safety_scores is not None
        safe = step.safety_scores >= rollouts[0].safety_threshold
        for agent, action in enumerate(step.executed):
            assert safe[agent, action] or not safe[agent].any()
        assert len(step.interventions) == sum(a != 3 for a in step.executed)
        assert step.chosen == step.executed  # a Q-network picks among the safe actions itself

    class Own:
        def act(self, state: PolicyInput) -> tuple[int, ...]:
            return (1,) * len(state.observations)

    own = Own()
    assert as_policy(own) is own
    assert run_rollout(env, own, 0, substeps=False).steps[0].executed == (1, 1)
    env.close()
    with pytest.raises(TypeError, match="is a path"):
        as_policy("runs/final")
    with pytest.raises(TypeError, match="policy="):
        as_policy(42)


def test_one_av_crash_predicate_from_the_env_flags() -> None:
    import gymnasium as gym

    from mixedtraffic.env.core import av_crashed
    from mixedtraffic.evaluation.records import episode_record
    from mixedtraffic.evaluation.rollout import run_rollout
    from mixedtraffic.viz.human_driving import RandomPolicy

    assert av_crashed({"agents_crashed": (False, True)}) and not av_crashed(
        {"agents_crashed": (False, False)}
    )
    env = gym.make("mixedtraffic/merge-v0", config={**SMALL, "behaviour": "aggressive"})
    rollout = run_rollout(env, RandomPolicy(0), seed=0)  # no mask: random AVs crash at once
    last = rollout.steps[-1]
    assert last.av_crashed and any(last.agents_crashed)
    assert any(
        rollout.ids[rollout.agents[i]] in last.crashed for i in np.flatnonzero(last.agents_crashed)
    )
    assert rollout.metrics()["av_crash"] is True and episode_record(rollout).av_crashed is True
