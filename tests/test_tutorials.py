"""The workshop kit's exercise solutions (``tutorials/solutions``) do what the exercises ask."""

from __future__ import annotations

import ast
import csv
import dataclasses
import importlib.util
import inspect
import json
import math
import re
import sys
from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np
import pytest

from mixedtraffic.actions import ACTIONS
from mixedtraffic.learning.training_config import SMOKE, TrainingConfig
from mixedtraffic.policies import Blocking, GapOpening
from mixedtraffic.safety import FASTER, IDLE, SLOWER
from mixedtraffic.traffic.behaviours import AGGRESSIVE, CONSERVATIVE, DriverBehaviour

SOLUTIONS = Path(__file__).parent.parent / "tutorials" / "solutions"
sys.path.insert(0, str(SOLUTIONS))  # as when a solution runs as a script: its shared helpers import


def solution(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"tutorial_{name}", SOLUTIONS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def plan_sections() -> dict[str, str]:
    """The lesson plans' ``## NN · ...`` sections by notebook number, and "schedules"."""
    plans = (SOLUTIONS.parent / "lesson-plans.md").read_text()
    sections = {}
    for block in re.split(r"^## ", plans, flags=re.M)[1:]:
        heading = block.splitlines()[0]
        number = re.match(r"(\d\d) ·", heading)
        sections[number.group(1) if number else heading.strip().lower()] = block
    return sections


def bullets(section: str) -> list[str]:
    """The section's ``- `` items, each with its continuation lines joined."""
    items: list[str] = []
    for line in section.splitlines():
        if line.startswith("- "):
            items.append(line[2:].strip())
        elif line.startswith("  ") and items:
            items[-1] += " " + line.strip()
    return items


def minutes(text: str) -> list[int]:
    return [int(m) for m in re.findall(r"(\d+) min\b", text)]


def notebook_exercises() -> dict[str, set[int]]:
    """Exercise numbers under each notebook's ``## Exercises`` heading."""
    found = {}
    for path in sorted((SOLUTIONS.parent.parent / "notebooks").glob("[0-9][0-9]-*.py")):
        text = path.read_text()
        tail = text[text.index("# ## Exercises") :]
        found[path.name[:2]] = {int(n) for n in re.findall(r"^# (\d+)\. ", tail, flags=re.M)}
    return found


def solved_exercises(module: Path) -> tuple[str, set[int]]:
    """(notebook, exercise numbers) from a solution's docstring, "Notebook NN, exercise(s) N[ and
    M]"."""
    doc = ast.get_docstring(ast.parse(module.read_text())) or ""
    match = re.match(r"Notebook (\d\d), exercises? (\d+)(?: and (\d+))?:", doc)
    assert match, f"{module.name}: the docstring must open with 'Notebook NN, exercise N: ...'"
    return match.group(1), {int(n) for n in match.groups()[1:] if n}


def test_every_lesson_plan_names_an_existing_notebook() -> None:
    plans = (SOLUTIONS.parent / "lesson-plans.md").read_text()
    sections = plan_sections()
    notebooks = sorted((SOLUTIONS.parent.parent / "notebooks").glob("[0-9][0-9]-*.ipynb"))
    for notebook in notebooks:
        assert f"notebooks/{notebook.name}" in plans, f"no lesson plan for {notebook.name}"
        assert f"notebooks/{notebook.name}" in sections[notebook.name[:2]].splitlines()[0]
    for module in SOLUTIONS.glob("ex*.py"):
        assert f"solutions/{module.name}" in plans, f"lesson plans do not point at {module.name}"
        notebook, _ = solved_exercises(module)
        assert module.name.startswith(f"ex{notebook}_"), module.name
        assert f"solutions/{module.name}" in sections[notebook], (
            f"the plan of notebook {notebook} does not point at {module.name}"
        )


def test_every_exercise_has_a_solution_module_with_a_main() -> None:
    exercises = notebook_exercises()
    assert sum(len(numbers) for numbers in exercises.values()) == 25
    solved: dict[str, set[int]] = {notebook: set() for notebook in exercises}
    modules = sorted(SOLUTIONS.glob("ex*.py"))
    for module in modules:
        notebook, numbers = solved_exercises(module)
        assert numbers <= exercises[notebook], f"{module.name} solves exercises the notebook lacks"
        solved[notebook] |= numbers
        source = module.read_text()
        assert 'if __name__ == "__main__":\n    main()' in source, f"{module.name} must run main()"
        loaded = solution(module.stem)
        assert callable(getattr(loaded, "main", None)), f"{module.name} has no main()"
        assert not [
            p
            for p in inspect.signature(loaded.main).parameters.values()
            if p.default is inspect.Parameter.empty
        ], f"{module.name}: main() needs arguments"
    assert solved == exercises


def test_lesson_plan_timings_add_up() -> None:
    sections = plan_sections()
    totals = {}
    for notebook, section in sections.items():
        if not notebook.isdigit():
            continue
        heading = section.splitlines()[0]
        (total,) = minutes(heading)
        timing = [b for b in bullets(section) if b.startswith("**Timing:**")]
        assert len(timing) == 1, f"plan {notebook} needs one Timing line"
        assert sum(minutes(timing[0])) == total, (
            f"plan {notebook}: {timing[0]} does not make {total} min"
        )
        totals[notebook] = total
    schedules = bullets(sections["schedules"])
    assert len(schedules) == 4
    for schedule in schedules:
        label, parts = schedule.split(":**", 1)
        (total,) = minutes(label)
        hours = re.search(r"= (\d+) h(?: (\d+))?\)", label)
        if hours:  # "(150 min = 2 h 30)"
            assert total == 60 * int(hours.group(1)) + int(hours.group(2) or 0), label
        assert sum(minutes(parts)) == total, (
            f"{label}: the parts add up to {sum(minutes(parts))} min"
        )
        for length, notebook in re.findall(r"(\d+) min notebook (\d\d)", parts):
            assert int(length) == totals[notebook], (
                f"{label}: notebook {notebook} takes {totals[notebook]} min"
            )
    day = " ".join(schedules[:2])
    assert sorted(re.findall(r"min notebook (\d\d)", day)) == sorted(totals), (
        "the day covers every notebook"
    )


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
    env = gym.make(
        "mixedtraffic/merge-v0", config={"reward": reward, "humans_count": 6, "duration": 3}
    )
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
    # highway-env's segment search: drivers near a boundary see no leader, and Δa_th = 0 lets them
    # go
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
            assert by_hand == pytest.approx(scores[ACTIONS[action]])
    assert ex04.distance_to_be_safe(IDLE) == pytest.approx(27.5)
    assert 45.0 < ex04.distance_to_be_safe(FASTER) < 50.0
    for action in (IDLE, FASTER):
        ahead = ex04.distance_to_be_safe(action)
        assert ACTIONS[action] not in ex04.safe_actions(ahead - 0.05)
        assert ACTIONS[action] in ex04.safe_actions(ahead + 0.05)


def test_the_first_intervention_replaced_an_action_recorded_below_the_threshold(
    tmp_path: Path,
) -> None:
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
        ACTIONS[truth.original], ACTIONS[truth.replacement],
    )  # fmt: skip
    recorded = ex06.safety_scores_at(path, first.av, first.time)
    assert recorded["threshold"] == 1.5
    assert recorded[first.original] == pytest.approx(truth.original_score)
    assert recorded[first.original] < 1.5
    below = ex06.actions_below_threshold(path, first.av, first.time)
    assert first.original in below and first.replacement not in below
    ex06.record_yielding(tmp_path / "no-mask.rrd", seed=0, config=small, threshold=0.0)
    assert ex06.first_intervention(tmp_path / "no-mask.rrd") is None


SMALL = {"humans_count": 6, "duration": 3}


def smoke_config(**changes: object) -> TrainingConfig:
    """A training run at the ``--smoke`` budget."""
    base = TrainingConfig(
        episodes=SMOKE["episodes"], duration=SMOKE["duration"], humans=SMOKE["humans"],
        checkpoint_every=SMOKE["checkpoint_every"], rotation_steps=5, dqn=SMOKE["dqn"],
    )  # fmt: skip
    return dataclasses.replace(base, **changes)


@pytest.fixture(scope="module")
def merge_pair() -> dict[str, object]:
    return solution("ex03_axis").learned_pair("merge")


def test_crashes_are_listed_in_crash_order_and_match_the_agents_flags() -> None:
    ex00 = solution("ex00_crash_order")
    log = ex00.crash_log(seed=1)  # random AVs among aggressive HVs: crashes at step 2
    assert log.crashed and log.steps == max(log.crash_step.values())  # ends at the first AV crash
    assert {av for av, c in zip(log.agent_ids, log.agents_crashed, strict=True) if c} == (
        set(log.crashed) & set(log.agent_ids)
    )
    steps = [log.crash_step[vid] for vid in log.crashed]
    assert steps == sorted(steps) and set(log.crash_step) == set(log.crashed)
    longer = ex00.crash_log(seed=0, config={"terminate_on": "never", "duration": 5})
    assert longer.steps == 5 and len(ex00.describe(longer)) == len(set(longer.crash_step.values()))


def test_the_median_time_gap_falls_with_the_longitudinal_level() -> None:
    ex01 = solution("ex01_time_gaps")
    gaps = ex01.graded_time_gaps(1.0, [0], SMALL)
    assert gaps.size > 0 and (gaps >= 0).all()
    medians = ex01.median_gaps((0.0, 0.5, 1.0), seeds=[0])
    assert ex01.is_monotonic(medians) and medians[0.0] > 2 * medians[1.0]
    assert not ex01.is_monotonic({0.0: 1.0, 0.5: 2.0, 1.0: 0.5})


def test_mixed_exit_traffic_is_painted_by_preset() -> None:
    from mixedtraffic.traffic.scenarios import AV_COLOUR, BEHAVIOUR_COLOURS, MISSION_COLOUR

    ex01 = solution("ex01_exit_colours")
    counts = ex01.colour_counts(seed=0, config={"humans_count": 12})
    assert counts["av"] == (4, AV_COLOUR) and counts["mission"] == (1, MISSION_COLOUR)
    presets = {name: value for name, value in counts.items() if name not in ("av", "mission")}
    assert set(presets) <= {"aggressive", "moderate", "conservative"} and len(presets) >= 2
    assert sum(count for count, _ in presets.values()) == 12 - 1  # the mission HV is one of the 12
    assert all(colour == BEHAVIOUR_COLOURS[name] for name, (_, colour) in presets.items())


def test_the_mission_bonus_against_the_speed_term_makes_the_gap_between_the_curves() -> None:
    ex02 = solution("ex02_term_gap")
    gaps = ex02.term_gaps(seed=0)  # the notebook's aggressive episodes
    assert max(gaps, key=gaps.get) == "social/mission_bonus" and gaps["ego/speed"] < 0
    assert sum(v for k, v in gaps.items() if k.startswith("ego/")) == pytest.approx(gaps["ego"])
    assert sum(v for k, v in gaps.items() if k.startswith("social/")) == pytest.approx(
        gaps["social"]
    )
    angle = ex02.crossing_angle(gaps)
    assert 0 < angle < 45 and ex02.gap_at(gaps, angle) == pytest.approx(0, abs=1e-9)
    assert ex02.gap_at(gaps, 0) < 0 < ex02.gap_at(gaps, 45)
    assert ex02.crossing_angle({"ego": 1.0, "social": 2.0}) is None


def test_gap_opening_earns_more_just_above_the_break_even_weight() -> None:
    ex02 = solution("ex02_mission_weight")
    weight = ex02.break_even_weight("follower", seeds=[0])
    assert 0 < weight < 200
    below, above = (
        ex02.mean_returns(weight - 1, seeds=[0]),
        ex02.mean_returns(weight + 1, seeds=[0]),
    )
    assert below["gap-opening"] < below["blocking"] and above["gap-opening"] > above["blocking"]
    assert ex02.break_even_weight("follower", seeds=[0], config=SMALL) is None  # no merge in 3 s


def test_the_comfort_term_is_the_weighted_speed_change() -> None:
    ex02 = solution("ex02_comfort_term")
    comfort, expected = ex02.comfort_check(weight=0.2, config=SMALL)
    assert comfort.size == 2 and comfort == pytest.approx(expected, abs=1e-6)


def test_the_axis_table_holds_each_policy_under_each_axis(merge_pair: dict[str, object]) -> None:
    ex03 = solution("ex03_axis")
    table = ex03.axis_table(merge_pair, "merge", episodes=1, config=SMALL)
    assert set(table) == {"lateral", "longitudinal"}
    for row in table.values():
        assert set(row) == {"social", "egoistic"}
        assert all(
            share in (0.0, 100.0) and low <= share <= high for share, low, high in row.values()
        )
    exit_table = ex03.axis_table(
        {"social": GapOpening(), "egoistic": Blocking()}, "exit", 1, config=SMALL
    )
    assert set(exit_table) == {"lateral", "longitudinal"}
    made_up = {
        "lateral": {"social": (20.0, 6.0, 51.0), "egoistic": (50.0, 24.0, 76.0)},
        "longitudinal": {"social": (40.0, 17.0, 69.0), "egoistic": (100.0, 72.0, 100.0)},
    }
    assert ex03.harder_axis(made_up) == "longitudinal"
    assert ex03.cooperation_gain(made_up) == {"lateral": 30.0, "longitudinal": 60.0}
    assert not ex03.separated(made_up["lateral"]["egoistic"], made_up["longitudinal"]["egoistic"])
    assert ex03.separated((10.0, 2.0, 30.0), (60.0, 40.0, 80.0))


def test_the_measured_mission_failure_gain_is_read_from_the_measured_table(
    merge_pair: dict[str, object],
) -> None:
    ex03 = solution("ex03_mission_gain")
    table = ex03.measured_table(merge_pair, behaviours=("aggressive",), episodes=1, config=SMALL)
    gain = ex03.mission_failure_gain(table, "social", "egoistic")
    row = table["aggressive"]
    assert gain == {"aggressive": row["egoistic"][0] - row["social"][0]}


def test_any_mask_removes_the_random_avs_crashes() -> None:
    ex04 = solution("ex04_threshold_sweep")
    rows = ex04.random_av_rows((0.0, 3.0), behaviours=("aggressive",), episodes=2)
    rates, counts = ex04.crash_rates(rows), ex04.interventions(rows)
    assert rates[0.0][0] == 100.0 and rates[3.0][0] < rates[0.0][0]
    assert counts[0.0] == 0 and counts[3.0] > 0
    made_up = {
        0.0: (100.0, 0, 0),
        0.5: (7.0, 0, 0),
        1.0: (0.0, 0, 0),
        1.5: (6.0, 0, 0),
        3.0: (3.0, 0, 0),
    }
    assert ex04.flattens_at(made_up) == 0.5 and ex04.flattens_at(made_up, tolerance=1.0) == 3.0


def test_a_longer_threshold_intervenes_more_often_on_the_same_seeds() -> None:
    ex04 = solution("ex04_threshold_cost")
    rows = ex04.yielding_rows((1.5, 3.0), behaviours=("aggressive",), episodes=2)
    costs = ex04.costs(rows)
    assert costs[3.0]["interventions"] > costs[1.5]["interventions"]
    for threshold, cell in rows.items():
        failed = sum(r["mission"] != "accomplished" for r in cell)
        assert costs[threshold]["mission_failure"].value == pytest.approx(100 * failed / len(cell))
        assert costs[threshold]["episodes"] == 2


def test_shared_experience_fills_the_buffer_faster(tmp_path: Path) -> None:
    ex05 = solution("ex05_share_experience")
    runs = ex05.with_and_without(smoke_config(), tmp_path)
    assert runs[True].buffer_transitions > 2 * runs[False].buffer_transitions
    for run in runs.values():
        assert run.returns.size == SMOKE["episodes"] and len(ex05.quarter_means(run.returns)) == 4
    assert isinstance(ex05.rises_sooner(runs), bool)


def test_a_long_rotation_never_syncs_and_keeps_av_0_learning(tmp_path: Path) -> None:
    ex05 = solution("ex05_rotation")
    runs = ex05.compare_rotations(smoke_config(), tmp_path, rotations=(5, 5000))
    assert runs[5000].syncs == 0 and set(runs[5000].learners) == {0}
    assert runs[5].syncs >= 2 and runs[5].learner_changes >= 1 and len(set(runs[5].learners)) >= 2
    assert len(runs[5].learners) == SMOKE["episodes"]


def test_the_egoistic_run_trains_at_phi_zero_and_is_tested_like_the_social_one(
    tmp_path: Path,
) -> None:
    ex05 = solution("ex05_egoistic_run")
    config = smoke_config()
    models = ex05.train_pair(config, tmp_path)
    for name, phi in (("social", 45.0), ("egoistic", 0.0)):
        assert json.loads((tmp_path / name / "config.json").read_text())["phi_degrees"] == phi
        assert models[name].completed_episodes == SMOKE["episodes"]
    failures = ex05.mission_failures(models, config, episodes=1)
    assert all(estimate.value in (0.0, 100.0) for estimate in failures.values())
    assert ex05.episodes_to_separate(10.0, 20.0) == solution(
        "ex07_separation"
    ).episodes_to_separate(0.1, 0.2)
    assert ex05.episodes_to_separate(100.0, 100.0) is None


def test_behind_blocking_avs_the_merging_car_halts_at_the_end_of_the_merge_lane(
    tmp_path: Path,
) -> None:
    ex06 = solution("ex06_blocking_replay")
    recorded = ex06.record_policies(tmp_path, seed=0)  # the notebook's aggressive episode
    for path, rollout in recorded.values():
        ((time, level, text),) = ex06.mission_events(path)
        assert time == pytest.approx(rollout.mission["time"])
        assert text == f"mission {rollout.mission['status']} at t = {rollout.mission['time']:.0f} s"
        assert level == ("INFO" if rollout.mission["status"] == "accomplished" else "WARN")
    blocked = ex06.mission_end(recorded["blocking"][1])
    assert blocked.status == "failed" and blocked.speed < 1.0
    assert blocked.lane == 2 and blocked.to_obstacle is not None and 0 < blocked.to_obstacle < 15
    assert ex06.mission_end(recorded["yielding"][1]).status == "accomplished"


def test_without_substeps_only_the_world_loses_rows(tmp_path: Path) -> None:
    ex06 = solution("ex06_substeps")
    both = ex06.record_both(tmp_path, seed=0, config=SMALL)
    (full_size, full_rows), (slim_size, slim_rows) = both[True], both[False]
    assert slim_size < full_size
    full, slim = ex06.rows_by_group(full_rows), ex06.rows_by_group(slim_rows)
    assert {g: n for g, n in full.items() if g != "world"} == {
        g: n for g, n in slim.items() if g != "world"
    }
    frames_full, frames_slim = 3 * 15 + 1, 3 + 1  # 3 decisions of 15 simulation frames
    assert full["world"] * frames_slim == slim["world"] * frames_full


def test_the_course_adaptation_study_is_at_most_54000_env_steps() -> None:
    from mixedtraffic.experiments import study_budget

    ex07 = solution("ex07_course_budget")
    assert ex07.study_env_steps(study_budget("adaptation", "course")) == {
        "train": 8 * 250 * 15, "test": 8 * 8 * 25 * 15, "total": 54_000,
    }  # fmt: skip
    assert (
        ex07.study_env_steps(study_budget("adaptation", "smoke"))["total"]
        == 8 * 2 * 3 + 8 * 8 * 1 * 3
    )
    speed = ex07.measure_training_speed(
        episodes=2, humans=SMOKE["humans"], duration=2.0, dqn=SMOKE["dqn"]
    )
    assert speed > 0 and ex07.study_hours(3600, 1.0) == 1.0


def test_a_resumed_sweep_skips_the_finished_adaptation_jobs(tmp_path: Path) -> None:
    from mixedtraffic.experiments import adaptation, study_budget

    ex07 = solution("ex07_adaptation_matrix")
    budget = study_budget("adaptation", "smoke")
    jobs = adaptation.jobs(budget)
    ex07.run_adaptation(tmp_path, budget, jobs[:1])  # what the notebook ran
    report, matrix = ex07.run_adaptation(tmp_path, budget, jobs[:2])
    assert report.skipped == [jobs[0].name] and set(report.results) == {jobs[0].name, jobs[1].name}
    assert np.isfinite(matrix[:2]).all() and np.isnan(matrix[2:]).all()
    contrast = ex07.diagonal_contrast(matrix)
    assert contrast["rows"] == 2
    assert contrast["diagonal"] == pytest.approx((matrix[0, 0] + matrix[1, 1]) / 2)
    committed, episodes = ex07.committed_matrix()
    course = ex07.diagonal_contrast(committed)
    assert episodes == 25 and course["rows"] == 8 and course["diagonal"] < course["off_diagonal"]


def test_the_committed_comparison_has_disjoint_crash_intervals(tmp_path: Path) -> None:
    ex07 = solution("ex07_separation")
    pairs = ex07.separated_pairs()
    assert ("aggressive", "full", "conv3d_dqn_no_mask") in [p[:3] for p in pairs]
    assert all(low[2] < high[1] for _, _, _, low, high in pairs)
    table = tmp_path / "comparison.csv"
    with table.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["approach", "behaviour", "C", "C_low", "C_high"])
        writer.writerows([["a", "aggressive", 10, 3, 30], ["b", "aggressive", 20, 9, 40]])
    assert ex07.separated_pairs(table) == []
    assert math.isclose(ex07.episodes_to_separate(0.1, 0.2), 208)
