"""The studies of paper §9: their job lists, their arithmetic, and one real sweep through the
CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mixedtraffic.cli import main
from mixedtraffic.experiments import adaptation, comparison, sensitivity, transfer
from mixedtraffic.experiments.studies import STUDIES, study_budget, study_module


@pytest.mark.parametrize("study", STUDIES)
def test_smoke_jobs_are_unique_and_serialisable(study: str) -> None:
    jobs = study_module(study).jobs(study_budget(study, "smoke"))
    names = [job.name for job in jobs]
    assert jobs and len(set(names)) == len(names)
    for job in jobs:
        json.dumps(job.kwargs)  # a Ray task or a result card must be able to carry it


@pytest.mark.parametrize("study", STUDIES)
def test_budgets_grow_from_smoke_to_paper(study: str) -> None:
    smoke, course, paper = (study_budget(study, b) for b in ("smoke", "course", "paper"))
    assert smoke.train_episodes < course.train_episodes < paper.train_episodes == 10_000


def test_adaptation_trains_in_each_pair_and_tests_in_all_eight() -> None:
    jobs = adaptation.jobs(study_budget("adaptation", "smoke"))
    trained = {(j.kwargs["training"]["scenario"], j.kwargs["training"]["behaviour"]) for j in jobs}
    assert len(trained) == 8
    assert all([s["name"] for s in j.kwargs["situations"]] == list(adaptation.PAIRS) for j in jobs)


def test_comparison_isolates_the_mask() -> None:
    jobs = {
        j.name.rsplit("_s", 1)[0]: j for j in comparison.jobs(study_budget("comparison", "smoke"))
    }
    full, no_mask = jobs["full"].kwargs["training"], jobs["full_threshold0"].kwargs["training"]
    assert full["safety_threshold"] > 0 and no_mask["safety_threshold"] == 0
    assert {k: v for k, v in full.items() if k != "safety_threshold"} == {
        k: v for k, v in no_mask.items() if k != "safety_threshold"
    }
    assert jobs["conv3d_a2c"].fn.endswith(":train_a2c_and_test")
    assert jobs["conv2d_dqn"].kwargs["training"]["dqn"]["double_q"] is False


def test_transfer_pretrains_on_plain_highway_driving_without_social_reward() -> None:
    jobs = {j.name.split("_")[0]: j for j in transfer.jobs(study_budget("transfer", "smoke"))}
    assert jobs["T1"].kwargs["source"] is None and jobs["T4"].kwargs["source"] is None
    assert jobs["T2"].kwargs["source"]["phi_degrees"] == 0.0
    assert (
        jobs["T3"].kwargs["source"]["scenario"] == "exit"
        and jobs["T3"].kwargs["training"]["scenario"] == "merge"
    )
    assert (
        jobs["T6"].kwargs["source"]["scenario"] == "merge"
        and jobs["T6"].kwargs["training"]["scenario"] == "exit"
    )


def test_steps_to_target_uses_the_moving_average() -> None:
    curve = {"return": [0.0, 1.0, 0.0, 1.0, 1.0], "timesteps": [10.0, 20.0, 30.0, 40.0, 50.0]}
    assert transfer.steps_to_target(curve, 1.0, window=1) == 20.0
    # needs two good episodes in a row
    assert transfer.steps_to_target(curve, 1.0, window=2) == 50.0
    assert np.isnan(transfer.steps_to_target(curve, 2.0, window=1))
    lucky_start = {
        "return": [4.0, 0.0, 0.0, 2.0, 2.0, 2.0],
        "timesteps": [10.0, 20.0, 30.0, 40.0, 50.0, 60.0],
    }
    assert transfer.steps_to_target(lucky_start, 2.0, window=3) == 60.0  # full windows only
    assert np.isnan(transfer.steps_to_target(lucky_start, 2.0, window=7))  # no full window yet


def test_safety_gain_is_positive_when_social_avs_crash_less() -> None:
    social = [{"C": 10.0, "C_low": 4.3, "C_high": 21.4, "DT": 330.0, "MF": 20.0, "episodes": 50}]
    egoistic = [{"C": 30.0, "C_low": 19.1, "C_high": 43.8, "DT": 300.0, "MF": 60.0, "episodes": 50}]
    gain = sensitivity._gain(social, egoistic)
    assert gain["PG_safety"] == pytest.approx(20.0)
    assert gain["PG_efficiency"] == pytest.approx(10.0)
    assert gain["PG_safety_low"] < 20.0 < gain["PG_safety_high"]


def test_smoke_sweep_through_the_cli_writes_results_figures_report_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "sensitivity"
    args = [
        "sweep",
        "sensitivity",
        "--budget",
        "smoke",
        "--out",
        str(out),
        "--workers",
        "2",
        "--no-progress",
        "--test-episodes",
        "1",
    ]
    assert main(args) == 0
    jobs = len(sensitivity.jobs(study_budget("sensitivity", "smoke")))
    assert len(list(out.glob("jobs/*/result.json"))) == jobs
    assert (out / "jobs" / "social_n4_s0" / "train" / "final" / "model.zip").exists()
    assert (out / "jobs" / "social_n4_s0" / "train" / "checkpoint" / "model.zip").exists()
    assert not list(out.glob("jobs/*/*/checkpoint/replay.pkl")), (
        "a finished job keeps no replay buffer"
    )
    rows = json.loads((out / "sensitivity.json").read_text())["1d"]
    assert {r["agents"] for r in rows} == {2, 4} and all(np.isfinite(r["PG_safety"]) for r in rows)
    assert (out / "sensitivity_2d_PG_safety.png").stat().st_size > 1_000
    assert main(["report", str(out)]) == 0
    report = (out / "report.md").read_text()
    assert "## Sensitivity (H1)" in report and "![sensitivity_1d_PG_safety.png]" in report
    capsys.readouterr()
    assert main(args) == 0  # second run: everything is done already
    assert f"0 jobs ran, {jobs} already done" in capsys.readouterr().out


def _write_result(out: Path, name: str, result: dict[str, object]) -> None:
    folder = out / "jobs" / name
    folder.mkdir(parents=True)
    (folder / "result.json").write_text(json.dumps({"result": result}))


def test_adaptation_reports_each_seed_and_intervals_over_seeds(tmp_path: Path) -> None:
    budget = study_budget("adaptation", "smoke").scaled(seeds=(0, 1))
    n = len(adaptation.PAIRS)
    for seed, diagonal in ((0, 2.0), (1, 2.5)):  # each seed tests its own pair best
        error = np.full((n, n), 10.0) + np.arange(n)[:, None]  # later rows adapt worse
        np.fill_diagonal(error, diagonal)
        for r, pair in enumerate(adaptation.PAIRS):
            tests = {
                t: {"A_error": error[r, c], "C": 1.0, "DT": 300.0, "MF": 50.0}
                for c, t in enumerate(adaptation.PAIRS)
            }
            _write_result(tmp_path, adaptation._name(pair, seed), {"tests": tests})
    by_seed = adaptation.seed_matrices(tmp_path, budget)
    assert sorted(by_seed) == [0, 1]
    stats = adaptation.seed_statistics(by_seed)
    assert stats["diagonal_best_columns"] == {0: n, 1: n}
    gaps = stats["diagonal_gap"]["per_seed"]
    assert gaps[0] < gaps[1] < 0  # seed 1's diagonal is worse, both beat the off-diagonal cells
    assert (
        stats["diagonal_gap"]["low"]
        < stats["diagonal_gap"]["mean"]
        < stats["diagonal_gap"]["high"]
        < 0
    )
    rows = stats["by_training_pair"]
    assert rows["merge/mixed"]["mean"] < rows["exit/conservative"]["mean"]
    # the mixed and moderate rows (0, 2, 4, 6) lie below the others
    assert stats["moderate_mixed_gap"]["mean"] < 0
    # same-scenario cells: 8 diagonal ones and 3 per row at 10 + row; the other scenario's: 4 per
    # row
    same = {seed: (8 * d + 3 * sum(range(10, 18))) / 32 for seed, d in ((0, 2.0), (1, 2.5))}
    assert stats["same_scenario_gap"]["per_seed"] == pytest.approx(
        {k: v - 4 * sum(range(10, 18)) / 32 for k, v in same.items()}
    )
    report = adaptation.aggregate(tmp_path, budget)
    assert "### A_error over seeds (0, 1" in report and "### MF over seeds (0, 1" in report
    assert "| merge/mixed |" in report
    saved = json.loads((tmp_path / "adaptation.json").read_text())["over_seeds"]
    assert saved["A_error"]["diagonal_gap"]["mean"] == pytest.approx(stats["diagonal_gap"]["mean"])
    assert saved["MF"]["diagonal_gap"]["mean"] == pytest.approx(0.0)  # MF is 50 % in every cell
    assert (tmp_path / "adaptation_MF.png").stat().st_size > 1_000
    (tmp_path / "jobs" / adaptation._name("exit/moderate", 1) / "result.json").unlink()
    # an unfinished seed is left out
    assert sorted(adaptation.seed_matrices(tmp_path, budget)) == [0]


def test_transfer_reports_steps_to_target_per_seed(tmp_path: Path) -> None:
    budget = study_budget("transfer", "smoke").scaled(seeds=(0, 1), window=2)
    for task in transfer.TASKS:
        for seed in (0, 1):
            # pre-trained tasks reach the target sooner
            fast = task not in transfer.SCRATCH.values()
            returns = [1.0, 1.0, 1.0, 1.0] if fast else [0.0, 0.0, 1.0, 1.0]
            curve = {"episode": [1, 2, 3, 4], "timesteps": [10, 20, 30, 40], "return": returns}
            tests = {"t": {"C": 0.0, "MF": 10.0 * (seed + 1), "DT": 300.0}}
            _write_result(tmp_path, f"{task}_s{seed}", {"curve": curve, "tests": tests})
    report = transfer.aggregate(tmp_path, budget)
    rows = {r["task"]: r for r in json.loads((tmp_path / "transfer.json").read_text())["tasks"]}
    assert rows["T1"]["steps_to_target_per_seed"] == "40 / 40"
    assert rows["T2"]["steps_to_target_per_seed"] == "20 / 20"
    assert rows["T2"]["MF_per_seed"] == "10.0 / 20.0" and rows["T2"]["MF"] == pytest.approx(15.0)
    assert "| T2 | highway → merge | 20 / 20 |" in report
