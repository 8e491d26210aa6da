"""The workshop kit's exercise solutions (``tutorials/solutions``) do what the exercises ask."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import pytest

from mixedtraffic.behaviours import AGGRESSIVE, CONSERVATIVE, DriverBehaviour
from mixedtraffic.learning.config import SMOKE, TrainingConfig
from mixedtraffic.policies import Blocking
from mixedtraffic.safety import ACTION_NAMES, FASTER, IDLE, SLOWER

SOLUTIONS = Path(__file__).parent.parent / "tutorials" / "solutions"


def solution(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"tutorial_{name}", SOLUTIONS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_every_lesson_plan_names_an_existing_notebook() -> None:
    plans = (SOLUTIONS.parent / "lesson-plans.md").read_text()
    notebooks = sorted((SOLUTIONS.parent.parent / "notebooks").glob("[0-9][0-9]-*.ipynb"))
    for notebook in notebooks:
        assert f"notebooks/{notebook.name}" in plans, f"no lesson plan for {notebook.name}"
    for module in SOLUTIONS.glob("ex*.py"):
        assert f"solutions/{module.name}" in plans, f"lesson plans do not point at {module.name}"


def test_merge_failures_are_one_bool_per_seed_and_reproducible() -> None:
    ex00 = solution("ex00_blocking_seeds")
    small = {"humans_count": 6, "duration": 3}
    first = ex00.merge_failures(Blocking(), [0, 1], "aggressive", small)
    assert len(first) == 2 and all(isinstance(f, bool) for f in first)
    assert ex00.merge_failures(Blocking(), [0, 1], "aggressive", small) == first


def test_comfort_term_penalises_acceleration_in_the_decomposition() -> None:
    ex02 = solution("ex02_comfort_term")
    reward = ex02.comfortable_reward(0.1)
    assert "comfort" in repr(reward)
    env = gym.make("mixedtraffic/merge-v0", config={"reward": reward, "humans_count": 6, "duration": 3})
    env.reset(seed=0)
    _, _, _, _, info = env.step((4, 4, 4, 4))  # all AVs brake: |a| > 0
    comfort = [terms["comfort"] for terms in info["reward_terms"]]
    assert all(c <= 0 for c in comfort) and min(comfort) < 0
    env.close()


def test_mission_failure_gain_is_egoistic_minus_social() -> None:
    ex03 = solution("ex03_mission_gain")
    table = {
        "conservative": {"social": (10.0, 2.0, 30.0), "egoistic": (10.0, 2.0, 30.0)},
        "aggressive": {"social": (20.0, 8.0, 40.0), "egoistic": (60.0, 40.0, 80.0)},
    }
    gain = ex03.mission_failure_gain(table, "social", "egoistic")
    assert gain == {"conservative": 0.0, "aggressive": 40.0}
    assert ex03.grows_with_aggressiveness(gain)
    with pytest.raises(ValueError, match="altruistic"):
        ex03.mission_failure_gain(table, "altruistic", "egoistic")


def test_a_resumed_run_continues_its_count_and_its_log(tmp_path: Path) -> None:
    ex05 = solution("ex05_resume")
    config = TrainingConfig(
        episodes=SMOKE["episodes"], duration=SMOKE["duration"], humans=SMOKE["humans"],
        checkpoint_every=SMOKE["checkpoint_every"], rotation_steps=5, dqn=SMOKE["dqn"],
    )  # fmt: skip
    assert ex05.train_then_resume(config, tmp_path, more_episodes=2) == (4, 6)
    assert ex05.logged_episodes(tmp_path) == 6


def test_ten_from_twenty_percent_needs_about_two_hundred_episodes() -> None:
    ex07 = solution("ex07_separation")
    needed = ex07.episodes_to_separate(0.10, 0.20)
    assert 150 <= needed <= 300
    assert not ex07.intervals_separate(0.10, 0.20, 50)
    assert ex07.intervals_separate(0.10, 0.20, needed)


def test_the_safety_test_keeps_conservative_drivers_in_their_lane() -> None:
    ex01 = solution("ex01_lane_change_threshold")
    parameters = [f.name for f in dataclasses.fields(DriverBehaviour) if f.name != "name"]
    for changed, behaviour in ex01.one_parameter_variants().items():
        differ = [p for p in parameters if getattr(behaviour, p) != getattr(CONSERVATIVE, p)]
        assert differ == ([] if changed == "none" else [changed])
        assert changed == "none" or getattr(behaviour, changed) == getattr(AGGRESSIVE, changed)
    changes = ex01.lane_changes_by_parameter([4, 5])  # default traffic: 18 HVs, 20 s
    assert changes["none"] == changes["politeness"] == changes["min_acc_gain"] == 0
    assert changes["max_braking_imposed"] > 0
    assert ex01.lane_change_brake(changes) == "max_braking_imposed"
    # highway-env's segment search: drivers near a boundary see no leader, and Δa_th = 0 lets them go
    blind = ex01.lane_changes_by_parameter([0], {"neighbour_search": "segment"})
    assert blind["min_acc_gain"] > blind["max_braking_imposed"]


def test_at_35_m_keeping_the_speed_is_safe_again_but_speeding_up_is_not() -> None:
    ex04 = solution("ex04_slow_car_ahead")
    assert ex04.safe_actions(25.0) == ["SLOWER"]  # the notebook's scene
    assert ex04.safe_actions(35.0) == ["LANE_LEFT", "IDLE", "SLOWER"]
    scores = ex04.scores(35.0)
    assert scores["IDLE"] == pytest.approx(3.0) and scores["FASTER"] == pytest.approx(0.3, abs=0.01)
    for ahead in (25.0, 35.0, 50.0):  # Algorithm 2 by hand agrees with the mask
        scores = ex04.scores(ahead)
        for action in (IDLE, FASTER, SLOWER):
            by_hand = ex04.ttc_behind_slow_car(ahead, ex04.target_speed(action))
            assert by_hand == pytest.approx(scores[ACTION_NAMES[action]])
    assert ex04.distance_to_be_safe(IDLE) == pytest.approx(27.5)
    assert 45.0 < ex04.distance_to_be_safe(FASTER) < 50.0
    for action in (IDLE, FASTER):
        ahead = ex04.distance_to_be_safe(action)
        assert ACTION_NAMES[action] not in ex04.safe_actions(ahead - 0.05)
        assert ACTION_NAMES[action] in ex04.safe_actions(ahead + 0.05)


def test_the_first_intervention_replaced_an_action_recorded_below_the_threshold(tmp_path: Path) -> None:
    ex06 = solution("ex06_first_intervention")
    small = {"duration": 4, "humans_count": 12, "controlled_vehicles": 3}
    path = tmp_path / "merge.rrd"
    rollout = ex06.record_yielding(path, seed=0, config=small)
    step = next(record for record in rollout.steps if record.interventions)
    truth = step.interventions[0]
    first = ex06.first_intervention(path)
    assert first is not None
    assert (first.time, first.av, first.original, first.replacement) == (
        step.time, rollout.agent_ids[truth.agent],
        ACTION_NAMES[truth.original], ACTION_NAMES[truth.replacement],
    )  # fmt: skip
    recorded = ex06.safety_scores_at(path, first.av, first.time)
    assert recorded["threshold"] == 1.5
    assert recorded[first.original] == pytest.approx(truth.original_score)
    assert recorded[first.original] < 1.5
    below = ex06.actions_below_threshold(path, first.av, first.time)
    assert first.original in below and first.replacement not in below
    ex06.record_yielding(tmp_path / "no-mask.rrd", seed=0, config=small, threshold=0.0)
    assert ex06.first_intervention(tmp_path / "no-mask.rrd") is None
