"""The workshop kit's exercise solutions (``tutorials/solutions``) do what the exercises ask."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import pytest

from mixedtraffic.learning.config import SMOKE, TrainingConfig
from mixedtraffic.policies import Blocking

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
