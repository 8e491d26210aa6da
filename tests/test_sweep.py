"""The sweep runner: results on disk, resume, retries, failures reported, Ray backend."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

from mixedtraffic.experiments import Job, load_result, run_jobs

sys.path.insert(0, str(Path(__file__).parent))


def jobs(*names: str, fn: str = "_sweep_jobs:square") -> list[Job]:
    return [Job(name=name, fn=fn, kwargs={"x": i}) for i, name in enumerate(names)]


def test_local_sweep_writes_results_and_resumes(tmp_path: Path) -> None:
    report = run_jobs(jobs("a", "b", "c"), tmp_path, workers=2, progress=False)
    assert report.ok and report.skipped == []
    assert report.results["c"] == {"x": 2, "square": 4}
    stored = json.loads((tmp_path / "jobs" / "b" / "result.json").read_text())
    assert stored["result"] == {"x": 1, "square": 1} and stored["job"]["fn"] == "_sweep_jobs:square"
    assert (tmp_path / "jobs" / "a" / "note.txt").read_text() == "0"
    again = run_jobs(jobs("a", "b", "c", "d"), tmp_path, workers=2, progress=False)
    assert sorted(again.skipped) == ["a", "b", "c"] and again.results["d"]["square"] == 9


def test_a_corrupt_result_is_run_again_not_fatal(tmp_path: Path) -> None:
    run_jobs(jobs("a", "b"), tmp_path, workers=1, progress=False)
    (tmp_path / "jobs" / "b" / "result.json").write_text('{"result": {"x": 1')  # cut short
    with pytest.warns(UserWarning, match="unreadable"):
        again = run_jobs(jobs("a", "b"), tmp_path, workers=1, progress=False)
    assert again.skipped == ["a"] and again.results["b"] == {"x": 1, "square": 1}
    assert (tmp_path / "jobs" / "b" / "result.json.corrupt").exists()


def test_a_failing_job_is_retried_then_reported_without_losing_the_others(tmp_path: Path) -> None:
    sweep = [
        *jobs("good"),
        Job("flaky", "_sweep_jobs:flaky", {"x": 5}),
        Job("broken", "_sweep_jobs:broken", {"x": 7}),
    ]
    report = run_jobs(sweep, tmp_path, workers=2, retries=1, progress=False)
    assert report.results["good"]["square"] == 0
    assert report.results["flaky"] == {"x": 5}  # second attempt
    assert list(report.failures) == ["broken"] and "cannot work" in report.failures["broken"]
    error = json.loads((tmp_path / "jobs" / "broken" / "error.json").read_text())
    assert "ValueError" in error["error"]
    assert load_result(tmp_path, "broken") is None


def test_bad_sweeps_are_rejected(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="unique"):
        run_jobs(jobs("a", "a"), tmp_path, progress=False)
    with pytest.raises(ValueError, match="backend='slurm'"):
        run_jobs(jobs("a"), tmp_path, backend="slurm", progress=False)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="job name"):
        Job("a/b", "_sweep_jobs:square")


def test_ray_backend_runs_the_same_jobs_into_the_same_layout(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("ray")
    here = str(Path(__file__).parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([here, os.environ.get("PYTHONPATH", "")]))
    sweep = [*jobs("r1", "r2"), Job("broken", "_sweep_jobs:broken", {"x": 1})]
    report = run_jobs(sweep, tmp_path, backend="ray", workers=2, retries=0, progress=False)
    assert report.results["r2"] == {"x": 1, "square": 1}
    assert (tmp_path / "jobs" / "r1" / "result.json").exists()
    assert list(report.failures) == ["broken"] and "cannot work" in report.failures["broken"]


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses Linux's parent-death signal")
def test_each_job_runs_in_a_process_of_its_own(tmp_path: Path) -> None:
    """A worker reused job after job would keep each training's memory (see ``_run_local``)."""
    report = run_jobs(
        jobs("a", "b", "c", "d", fn="_sweep_jobs:process_id"), tmp_path, workers=2, progress=False
    )
    pids = [r["pid"] for r in report.results.values()]
    assert report.ok and len(set(pids)) == 4 and os.getpid() not in pids


def test_pool_workers_die_with_a_killed_sweep(tmp_path: Path) -> None:
    import signal
    import subprocess
    import time

    script = tmp_path / "parent.py"
    script.write_text(
        "import os, sys, time\n"
        "from concurrent.futures import ProcessPoolExecutor\n"
        "from mixedtraffic.experiments.sweep import _die_with_parent\n"
        "pool = ProcessPoolExecutor(1, initializer=_die_with_parent, initargs=(os.getpid(),))\n"
        "print(pool.submit(os.getpid).result(), flush=True)\n"
        "pool.submit(time.sleep, 120)\n"
        "time.sleep(120)\n"
    )
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    assert parent.stdout is not None
    worker = int(parent.stdout.readline())
    os.kill(parent.pid, signal.SIGKILL)  # as a kill of the sweep would
    parent.wait()
    for _ in range(100):  # the worker gets SIGTERM from the kernel
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            break
        if Path(f"/proc/{worker}/stat").read_text().split()[2] == "Z":
            break  # exited, only waiting to be reaped
        time.sleep(0.1)
    else:
        os.kill(worker, signal.SIGKILL)
        pytest.fail("the pool worker outlived its killed parent")


def test_a_killed_sweep_resumes_to_the_results_of_an_uninterrupted_one(tmp_path: Path) -> None:
    import signal
    import subprocess
    import time

    names = [f"job{k}" for k in range(8)]
    whole = run_jobs(
        jobs(*names, fn="_sweep_jobs:slow_square"), tmp_path / "whole", workers=2, progress=False
    )
    script = tmp_path / "sweep.py"
    script.write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from mixedtraffic.experiments import Job, run_jobs\n"
        f"jobs = [Job(name=n, fn='_sweep_jobs:slow_square', kwargs={{'x': i}}) for i, n in "
        f"enumerate({names!r})]\n"
        "run_jobs(jobs, sys.argv[1], workers=2, progress=False)\n"
    )
    out = tmp_path / "killed"
    sweep = subprocess.Popen([sys.executable, str(script), str(out)])
    for _ in range(600):  # kill it once some results are in, while others run
        if len(list(out.glob("jobs/*/result.json"))) >= 2:
            break
        time.sleep(0.05)
    os.kill(sweep.pid, signal.SIGKILL)
    sweep.wait()
    done_before = {p.parent.name for p in out.glob("jobs/*/result.json")}
    assert 2 <= len(done_before) < len(names), "killed half-way"
    resumed = run_jobs(jobs(*names, fn="_sweep_jobs:slow_square"), out, workers=2, progress=False)
    assert set(resumed.skipped) == done_before  # what was finished is kept, the rest runs
    assert resumed.ok and resumed.results == whole.results


def test_report_of_a_damaged_study_card_names_the_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mixedtraffic.cli import main
    from mixedtraffic.experiments.studies import STUDY_CARD

    (tmp_path / STUDY_CARD).write_text("{broken")
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(tmp_path / STUDY_CARD) in err and "is not a readable study card" in err


def test_sweep_budgets_must_be_positive(capsys: pytest.CaptureFixture[str]) -> None:
    from mixedtraffic.cli import main

    for option in ("--train-episodes", "--test-episodes", "--workers"):
        with pytest.raises(SystemExit):
            main(["sweep", "comparison", "--out", "x", option, "0"])
        assert "must be >= 1, got 0" in capsys.readouterr().err


def _capture_sweep(monkeypatch: pytest.MonkeyPatch) -> dict[str, object]:
    """Make ``run_study`` record the budget it gets instead of running anything."""
    import mixedtraffic.cli.experiments as commands

    seen: dict[str, object] = {}

    def run_study(study: str, budget: object, *args: object, **kwargs: object) -> dict[str, object]:
        seen.update(study=study, budget=budget)
        return {"ran": [], "skipped": [], "failures": {}}

    monkeypatch.setattr(commands, "run_study", run_study)
    return seen


def test_sweep_seeds_and_settings_reach_the_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    from mixedtraffic.cli import main
    from mixedtraffic.experiments.studies import study_budget

    seen = _capture_sweep(monkeypatch)
    argv = [
        "sweep",
        "transfer",
        "--budget",
        "paper",
        "--out",
        "x",
        "--train-episodes",
        "1000",
        "--seeds",
        "3",
        "1",
        "--set",
        "source_episodes=500",
        "--set",
        "window=100",
        "--set",
        "phi_degrees=30",
    ]
    assert main(argv) == 0
    expected = study_budget("transfer", "paper").scaled(
        train_episodes=1000, seeds=(3, 1), source_episodes=500, window=100, phi_degrees=30.0
    )
    assert seen["budget"] == expected
    # nothing given: the named budget as it is
    assert main(["sweep", "adaptation", "--out", "x"]) == 0
    assert seen["budget"] == study_budget("adaptation", "course")


@pytest.mark.parametrize(
    ("option", "message"),
    [
        (["--set", "window=abc"], "--set window=abc: window takes an integer"),
        (["--set", "window=0"], "--set window=0: window must be >= 1"),
        (["--set", "foo=1"], "--set foo: not a setting of the transfer budget; choose one of ["),
        (["--set", "dqn=1"], "--set dqn: not a setting of the transfer budget"),
        (["--set", "seeds=1"], "--set seeds: use --seeds instead"),
        (["--set", "train_episodes=5"], "--set train_episodes: use --train-episodes instead"),
        (["--seeds", "0", "0"], "--seeds 0 0: a seed is repeated"),
        (["--set", "phi_degrees=120"], "phi_degrees=120.0 must be an angle in degrees in [0, 90]"),
    ],
)
def test_bad_sweep_settings_name_the_field_and_run_nothing(
    option: list[str],
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import mixedtraffic.experiments.studies as studies
    from mixedtraffic.cli import main

    ran: list[object] = []
    monkeypatch.setattr(studies, "run_jobs", lambda *args, **kwargs: ran.append(args))
    out = tmp_path / "study"
    assert main(["sweep", "transfer", "--out", str(out), *option]) == 2
    assert message in capsys.readouterr().err
    assert ran == [] and not out.exists()  # nothing ran, no folder or card was written


@pytest.mark.parametrize(
    ("option", "message"), [("--seeds", "must be >= 0, got -1"), ("--set", "is not FIELD=VALUE")]
)
def test_malformed_sweep_options_are_usage_errors(
    option: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from mixedtraffic.cli import main

    with pytest.raises(SystemExit):
        main(["sweep", "transfer", "--out", "x", option, "-1" if option == "--seeds" else "window"])
    assert message in capsys.readouterr().err


def test_a_study_resumes_with_more_seeds_but_not_with_other_settings(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mixedtraffic.experiments.studies as studies
    from mixedtraffic.experiments.sweep import SweepReport

    ran: list[list[str]] = []

    def run_jobs(jobs: list[Job], out: Path, **kwargs: object) -> SweepReport:
        ran.append([j.name for j in jobs])
        return SweepReport()

    monkeypatch.setattr(studies, "run_jobs", run_jobs)
    budget = studies.study_budget("adaptation", "smoke")
    studies.run_study("adaptation", budget, tmp_path, "smoke", progress=False)
    studies.run_study("adaptation", budget.scaled(seeds=(0, 1)), tmp_path, "smoke", progress=False)
    assert len(ran[1]) == 2 * len(ran[0])
    assert json.loads((tmp_path / studies.STUDY_CARD).read_text())["settings"]["seeds"] == [0, 1]
    with pytest.raises(
        ValueError, match=r"train_episodes=2 \(now 5\); resume it with the same settings"
    ):
        studies.run_study(
            "adaptation", budget.scaled(train_episodes=5, seeds=(0, 1)), tmp_path, "smoke"
        )
    with pytest.raises(ValueError, match="holds a study of adaptation, not of transfer"):
        studies.run_study("transfer", studies.study_budget("transfer", "smoke"), tmp_path, "smoke")
    assert len(ran) == 2  # the refused resumes ran nothing
    assert (
        json.loads((tmp_path / studies.STUDY_CARD).read_text())["settings"]["train_episodes"] == 2
    )
