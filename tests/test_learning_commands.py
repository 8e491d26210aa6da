"""``mixedtraffic train`` / ``evaluate``: smoke run, checkpoint card, reload, resume, wrong
configs."""

from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import mixedtraffic
from mixedtraffic.cli import main
from mixedtraffic.cli.learning import (
    add_evaluate_parser,
    add_train_parser,
    training_config,
)
from mixedtraffic.env import multi_agent_env
from mixedtraffic.evaluation.metrics import evaluate
from mixedtraffic.learning import training_run
from mixedtraffic.learning.checkpoint_io import IncompatibleCheckpointError, load_policy
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.learning.training_run import run_training
from mixedtraffic.rewards import default_social, social_sum

SMALL = {
    "agents": 2,
    "humans": 5,
    "duration": 4.0,
    "checkpoint_every": 2,
    "rotation_steps": 3,
    "validation_episodes": 0,
}
DQN = {"prefill_episodes": 1, "buffer_size": 200, "batch_size": 8}


def test_parsers_register_on_any_subparsers_and_set_func() -> None:
    parser = argparse.ArgumentParser()
    subparsers = parser.add_subparsers(dest="command")
    add_train_parser(subparsers)
    add_evaluate_parser(subparsers)
    args = parser.parse_args(
        ["train", "--smoke", "--out", "x", "--phi", "0", "--safety-threshold", "0"]
    )
    assert callable(args.func) and args.phi == 0.0 and args.safety_threshold == 0.0
    assert callable(parser.parse_args(["evaluate", "--scripted", "yielding"]).func)


def test_trained_model_predicts_the_same_after_save_and_reload(tmp_path: Path) -> None:
    config = TrainingConfig(episodes=4, **SMALL, dqn=DQN, seed=3)
    trainer = run_training(config, tmp_path, progress=False)
    assert trainer.model._n_updates > 0  # it did learn something
    env = gym.make(config.env_id, config=config.env_config())
    batches, masks = [], []
    observations, _ = env.reset(seed=0)
    for _ in range(3):
        batches.append(np.stack(observations))
        masks.append(multi_agent_env(env).action_masks())
        observations, *_ = env.step((3, 4))
    batch, mask = np.concatenate(batches), np.concatenate(masks)
    before, _ = trainer.model.predict(batch, deterministic=True, action_masks=mask)
    reloaded, card = load_policy(tmp_path / "final", env)
    after, _ = reloaded.predict(batch, deterministic=True, action_masks=mask)
    assert np.array_equal(before, after)
    assert np.array_equal(trainer.model.q_values(batch), reloaded.q_values(batch))
    assert card["progress"]["episodes"] == 4
    with_model = evaluate(trainer.model, config.env_id, config.env_config(), episodes=2, seed=7)
    with_reloaded = evaluate(reloaded, config.env_id, config.env_config(), episodes=2, seed=7)
    assert with_model.to_frame() == with_reloaded.to_frame()
    with pytest.raises(TypeError, match="is a path; load the checkpoint first"):
        evaluate(tmp_path / "final", config.env_id, config.env_config(), episodes=1)


def test_smoke_command_writes_a_checkpoint_card_and_evaluates_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["train", "--smoke", "--out", str(out), "--no-progress", "--seed", "3"]) == 0
    assert capsys.readouterr().out.startswith(f"training 4 episodes into {out}\n")
    card = json.loads((out / "final" / "checkpoint.json").read_text())
    assert card["library_version"] == mixedtraffic.__version__
    assert card["config"]["seed"] == 3 and card["config"]["phi_degrees"] == 45.0
    assert card["observation_shape"] == [11, 8] and card["action_count"] == 5
    with (out / "episodes.csv").open() as handle:
        assert len(list(csv.DictReader(handle))) == card["progress"]["episodes"] == 4
    test_out = tmp_path / "test"
    assert (
        main(["evaluate", str(out / "final"), "--smoke", "--no-progress", "--out", str(test_out)])
        == 0
    )
    summary = json.loads((test_out / "summary.json").read_text())
    assert summary["episodes"] == 3 and {"C", "MF", "DT", "C_low", "MF_high"} <= set(summary)
    with (test_out / "episodes.csv").open() as handle:
        assert len(list(csv.DictReader(handle))) == 3


def test_loading_into_another_observation_names_what_differs(tmp_path: Path) -> None:
    config = TrainingConfig(episodes=2, **SMALL, dqn=DQN)
    run_training(config, tmp_path, progress=False)
    other = TrainingConfig(
        episodes=2, **SMALL, observation="velocity_map",
        observation_params={"ahead": 10.0, "behind": 5.0, "lateral": 4.0, "history": 2},
    )
    env = gym.make(other.env_id, config=other.env_config())
    with pytest.raises(
        IncompatibleCheckpointError, match=r"observation shape: checkpoint \(11, 8\)"
    ):
        load_policy(tmp_path / "final", env)
    with pytest.raises(IncompatibleCheckpointError, match="observation shape"):
        run_training(other, tmp_path, resume=True, progress=False)


def test_resume_continues_to_the_budget(tmp_path: Path) -> None:
    run_training(TrainingConfig(episodes=3, **SMALL, dqn=DQN), tmp_path, progress=False)
    first = json.loads((tmp_path / "checkpoint" / "checkpoint.json").read_text())["progress"]
    trainer = run_training(
        TrainingConfig(episodes=5, **SMALL, dqn=DQN), tmp_path, resume=True, progress=False
    )
    assert first["episodes"] == 3
    assert trainer.model.completed_episodes == 5
    assert trainer.model.num_timesteps > first["timesteps"]
    assert trainer.model.replay_buffer.size() >= first["timesteps"]  # type: ignore[union-attr]
    with (tmp_path / "episodes.csv").open() as handle:
        assert [int(r["episode"]) for r in csv.DictReader(handle)] == [1, 2, 3, 4, 5]
    with (tmp_path / "learning.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4, 5]  # one row per episode, none twice
    assert list(rows[0]) == list(training_run.LEARNING_COLUMNS)
    learned = [r for r in rows if int(r["updates"]) > 0]
    assert learned, "no episode had gradient steps"
    assert all(float(r["grad_norm"]) > 0 and np.isfinite(float(r["q_mean"])) for r in learned)
    # the last steps: no row yet
    assert 0 < sum(int(r["updates"]) for r in rows) <= trainer.model._n_updates
    assert int(rows[-1]["unsafe_stored"]) == trainer.model.unsafe_stored_count


def test_evaluate_offers_every_scripted_policy_of_by_name() -> None:
    from mixedtraffic.cli.learning import SCRIPTED
    from mixedtraffic.policies import BY_NAME

    assert sorted(SCRIPTED) == sorted(BY_NAME)
    parser = argparse.ArgumentParser()
    add_evaluate_parser(parser.add_subparsers(dest="command"))
    assert parser.parse_args(["evaluate", "--scripted", "gap-opening"]).scripted == "gap-opening"
    with pytest.raises(SystemExit):
        parser.parse_args(["evaluate", "--scripted", "gap-opening", "--seed", "-1"])


def test_evaluate_command_runs_a_scripted_policy(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["evaluate", "--scripted", "blocking", "--smoke", "--no-progress"]) == 0
    assert "3 episodes: C" in capsys.readouterr().out


def test_social_parameters_reach_the_reward_and_bad_keys_are_named() -> None:
    config = TrainingConfig(
        episodes=1, social={"average": True, "distance_exponent": 0.0, "mission_weight": 20.0}
    )
    reward = config.env_config()["reward"]
    assert reward.social == social_sum(average=True, distance_exponent=0.0, mission_weight=20.0)
    assert reward.social != TrainingConfig(episodes=1).env_config()["reward"].social
    assert TrainingConfig(episodes=1).env_config()["reward"].social == default_social()
    assert TrainingConfig.from_json(config.to_json()).social == config.social
    with pytest.raises(ValueError, match="mission_wieght"):
        TrainingConfig(episodes=1, social={"mission_wieght": 20.0})
    with pytest.raises(ValueError, match="distance_exponent"):
        TrainingConfig(episodes=1, social={"distance_exponent": -1.0})


def test_train_command_passes_social_json_and_rejects_bad_json(
    capsys: pytest.CaptureFixture[str],
) -> None:
    parser = argparse.ArgumentParser()
    add_train_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        ["train", "--out", "x", "--social", '{"average": true, "mission_weight": 20}']
    )
    assert training_config(args).social == {"average": True, "mission_weight": 20}
    assert training_config(parser.parse_args(["train", "--out", "x"])).social == {}
    for bad in ("{average: true}", "[1, 2]"):
        with pytest.raises(SystemExit):
            parser.parse_args(["train", "--out", "x", "--social", bad])
        assert "--social" in capsys.readouterr().err


def test_cpu_knobs_reach_the_learner_the_extractor_and_the_map(tmp_path: Path) -> None:
    parser = argparse.ArgumentParser()
    add_train_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(
        [
            "train",
            "--out",
            "x",
            "--observation",
            "velocity_map",
            "--train-freq",
            "3",
            "--channels",
            "8,12",
            "--resolution",
            "2",
        ]
    )
    config = training_config(args)
    assert config.train_freq == 3 and config.extractor_params == {"channels": [8, 12]}
    assert config.env_config()["observation"] == {"type": "velocity_map", "resolution": 2.0}
    small = TrainingConfig(
        observation="velocity_map",
        observation_params={
            "resolution": 3.0,
            "ahead": 30.0,
            "behind": 15.0,
            "lateral": 6.0,
            "history": 3,
        },
        extractor_params={"channels": [4, 6]},
        train_freq=3,
        episodes=2,
        **SMALL,
        dqn=DQN,
    )
    trainer = run_training(small, tmp_path / "run", progress=False)
    model = trainer.model
    convolutions = model.q_net.features_extractor.convolutions
    assert (convolutions[0].out_channels, convolutions[2].out_channels) == (4, 6)
    # 12 m / 3 m/px rows, 45 m / 3 m/px columns
    assert model.observation_space.shape == (5, 3, 4, 15)
    assert model.train_freq.frequency == 3
    card = json.loads((tmp_path / "run" / "final" / "checkpoint.json").read_text())
    assert card["config"]["train_freq"] == 3 and card["config"]["extractor_params"] == {
        "channels": [4, 6]
    }
    for bad in (["--train-freq", "0"], ["--channels", "16"], ["--channels", "a,b"]):
        with pytest.raises((SystemExit, ValueError)):
            training_config(parser.parse_args(["train", "--out", "x", *bad]))
    with pytest.raises(ValueError, match="train_freq"):
        TrainingConfig(episodes=1, train_freq=0)


def test_budgets_must_be_positive_and_zero_is_not_the_default() -> None:
    parser = argparse.ArgumentParser()
    add_train_parser(parser.add_subparsers(dest="command"))
    assert training_config(parser.parse_args(["train", "--out", "x"])).episodes == 10_000
    for bad in (
        ["--episodes", "0"],
        ["--episodes", "-5"],
        ["--steps", "0"],
        ["--checkpoint-every", "0"],
    ):
        with pytest.raises(ValueError, match=bad[0].lstrip("-").replace("-", "_")):
            training_config(parser.parse_args(["train", "--out", "x", *bad]))


def test_the_episode_log_is_flushed_row_by_row_and_gets_its_header_back(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "episodes.csv").write_text("")  # what a kill before the first flush used to leave
    config = TrainingConfig(episodes=3, **SMALL, dqn=DQN)
    seen: list[int] = []
    from mixedtraffic.learning import training_run

    original = training_run.TrainingMonitor._end_episode

    def spy(self: Any, model: Any, info: Any) -> None:
        original(self, model, info)
        # read while the file is open
        seen.append(len((out / "episodes.csv").read_text().splitlines()))

    training_run.TrainingMonitor._end_episode = spy  # type: ignore[method-assign]
    try:
        run_training(config, out, progress=False)
    finally:
        training_run.TrainingMonitor._end_episode = original  # type: ignore[method-assign]
    assert seen == [2, 3, 4]  # the header, then one more row per finished episode
    with (out / "episodes.csv").open() as file:
        assert [int(row["episode"]) for row in csv.DictReader(file)] == [1, 2, 3]


def test_cards_without_train_freq_read_as_one_gradient_step_per_env_step() -> None:
    card = TrainingConfig(episodes=5, train_freq=3).to_json()
    assert TrainingConfig.from_json(card).train_freq == 3
    del card["train_freq"]
    assert TrainingConfig.from_json(card).train_freq == 1


def test_evaluate_accepts_a_shipped_checkpoint_name(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "merge-social", "--smoke", "--no-progress"]) == 0
    assert "MF" in capsys.readouterr().out
    with pytest.raises(FileNotFoundError, match="merge-socail"):
        main(["--debug", "evaluate", "merge-socail", "--smoke", "--no-progress"])


def test_train_says_when_it_starts_the_papers_budget(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:

    class Stop(Exception):
        pass

    def stop(*args: Any, **kwargs: Any) -> None:
        raise Stop

    monkeypatch.setattr(training_run, "run_training", stop)
    with pytest.raises(Stop):
        main(["--debug", "train", "--out", "x", "--no-progress"])
    assert (
        capsys.readouterr().out
        == "training 10,000 episodes (the paper's budget; --episodes N for fewer) into x\n"
    )


def test_cli_reports_an_input_error_in_one_line_and_debug_shows_the_traceback(
    capsys: pytest.CaptureFixture[str],
) -> None:
    cli_main = main
    assert cli_main(["evaluate", "merge-socail", "--smoke", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith("mixedtraffic evaluate: error: checkpoint='merge-socail'")
        and err.count("\n") == 1
    )
    assert cli_main(["train", "--out", "x", "--episodes", "0"]) == 2
    assert "episodes=0 must be a positive integer" in capsys.readouterr().err
    with pytest.raises(FileNotFoundError):
        cli_main(["--debug", "evaluate", "merge-socail", "--smoke", "--no-progress"])


def test_resume_after_a_kill_mid_save_uses_the_previous_checkpoint_and_logs_each_episode_once(
    tmp_path: Path,
) -> None:
    import shutil

    # checkpoints at 2 and 4
    run_training(TrainingConfig(episodes=4, **SMALL, dqn=DQN), tmp_path, progress=False)
    checkpoint = tmp_path / "checkpoint"
    saved = json.loads((checkpoint / "checkpoint.json").read_text())["progress"]["episodes"]
    assert saved == 4
    # a kill between save_checkpoint's two renames: the complete checkpoint is only in .old,
    # and the log already holds rows past it (logged before the kill)
    shutil.move(str(checkpoint), str(checkpoint.with_name("checkpoint.old")))
    with (tmp_path / "episodes.csv").open("a", newline="") as handle:
        csv.writer(handle).writerow([5, 999, 0, "1.0", 3, 0, 0, "failed", "0.5"])
    with pytest.warns(UserWarning, match="interrupted save"):
        trainer = run_training(
            TrainingConfig(episodes=6, **SMALL, dqn=DQN), tmp_path, resume=True, progress=False
        )
    assert trainer.model.completed_episodes == 6
    with (tmp_path / "episodes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4, 5, 6]  # the stale row 5 was dropped
    assert rows[4]["timesteps"] != "999"


def test_resume_without_a_checkpoint_says_so_and_starts_a_clean_log(tmp_path: Path) -> None:
    (tmp_path / "episodes.csv").write_text(
        "episode,timesteps,learner,return,length,crashed,av_crashed,mission,epsilon\n"
        "7,1,0,0,1,0,0,failed,1\n"
    )
    with pytest.warns(UserWarning, match="no checkpoint"):
        run_training(
            TrainingConfig(episodes=2, **SMALL, dqn=DQN), tmp_path, resume=True, progress=False
        )
    with (tmp_path / "episodes.csv").open() as handle:
        assert [int(r["episode"]) for r in csv.DictReader(handle)] == [1, 2]


def test_ctrl_c_saves_a_checkpoint_that_resume_continues_from(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mixedtraffic.learning import training_run

    original = training_run.TrainingMonitor._end_episode

    def interrupt_after_three(self: Any, model: Any, info: Any) -> None:
        original(self, model, info)
        if model.completed_episodes + 1 == 3:  # the third episode has just been logged
            raise KeyboardInterrupt

    monkeypatch.setattr(training_run.TrainingMonitor, "_end_episode", interrupt_after_three)
    config = TrainingConfig(episodes=5, **{**SMALL, "checkpoint_every": 100}, dqn=DQN)
    with pytest.raises(KeyboardInterrupt):
        run_training(config, tmp_path, progress=False)
    card = json.loads((tmp_path / "checkpoint" / "checkpoint.json").read_text())
    assert card["progress"]["episodes"] == 2  # the third had not been counted when Ctrl-C came
    monkeypatch.setattr(training_run.TrainingMonitor, "_end_episode", original)
    trainer = run_training(config, tmp_path, resume=True, progress=False)
    assert trainer.model.completed_episodes == 5
    with (tmp_path / "episodes.csv").open() as handle:
        assert [int(r["episode"]) for r in csv.DictReader(handle)] == [1, 2, 3, 4, 5]


def test_help_is_plain_text_and_shows_the_defaults() -> None:
    from mixedtraffic.cli import build_parser

    parser = build_parser()
    top = parser.format_help()
    assert "``" not in top and "mixedtraffic demo" in top
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    train = " ".join(commands["train"].format_help().split())
    assert (
        "(default: 2)" in train
        and "--seed SEED seed of the learner and the training episodes (default: 0)" in train
    )
    assert "(default: None)" not in train and "(default: False)" not in train
    evaluate = " ".join(commands["evaluate"].format_help().split())
    assert "--episodes EPISODES test episodes (default: 200)" in evaluate


def test_help_imports_no_simulator_and_no_torch() -> None:
    """``mixedtraffic --help`` parses before any heavy import: highway-env, torch and SB3 load on
    use."""
    import subprocess
    import sys

    code = (
        "import sys, mixedtraffic.cli as cli\n"
        "try:\n    cli.main(['train', '--help'])\nexcept SystemExit:\n    pass\n"
        "heavy = [m for m in ('highway_env', 'torch', 'stable_baselines3', 'mixedtraffic.env') if "
        "m in sys.modules]\n"
        "print('heavy:', heavy)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert "heavy: []" in result.stdout, result.stdout[-300:]
    import mixedtraffic

    # the public names load on use
    assert mixedtraffic.MixedTrafficEnv.__name__ == "MixedTrafficEnv"


def test_checkpoints_fall_on_episode_boundaries(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from mixedtraffic.learning import training_run

    saved: list[tuple[int, int]] = []
    original = training_run.save_checkpoint

    def spy(folder: Any, trainer: Any, config: Any, **kwargs: Any) -> Any:
        if Path(folder).name == "checkpoint":
            saved.append((trainer.model.completed_episodes, trainer.model.num_timesteps))
        return original(folder, trainer, config, **kwargs)

    monkeypatch.setattr(training_run, "save_checkpoint", spy)
    # every 2 episodes
    run_training(TrainingConfig(episodes=5, **SMALL, dqn=DQN), tmp_path, progress=False)
    with (tmp_path / "episodes.csv").open() as handle:
        ends = {int(r["episode"]): int(r["timesteps"]) for r in csv.DictReader(handle)}
    periodic = saved[:-1]  # the last one is the end of the run
    assert [episodes for episodes, _ in periodic] == [2, 4]
    for episodes, timesteps in periodic:
        assert timesteps == ends[episodes]  # taken as the episode ended, not one step into the next


def test_evaluate_refuses_another_scenario_or_av_count_unless_forced(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["evaluate", "exit-social", "--scenario", "merge", "--smoke", "--no-progress"]) == 2
    assert (
        "--scenario merge differs from the checkpoint's scenario (exit)" in capsys.readouterr().err
    )
    assert main(["evaluate", "merge-social", "--agents", "3", "--smoke", "--no-progress"]) == 2
    assert "--agents 3 differs" in capsys.readouterr().err
    assert (
        main(
            [
                "evaluate",
                "exit-social",
                "--scenario",
                "merge",
                "--force",
                "--smoke",
                "--no-progress",
            ]
        )
        == 0
    )


def test_damaged_checkpoint_files_are_named_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import shutil

    from mixedtraffic import checkpoints

    folder = tmp_path / "damaged"
    shutil.copytree(checkpoints.pretrained_path("merge-social"), folder)
    card = folder / "checkpoint.json"
    original = card.read_text()
    for damaged, message in (
        ("{not json", "is not a readable checkpoint card"),
        ('{"progress": {}}', "lacks ['config'"),
    ):
        card.write_text(damaged)
        assert main(["evaluate", str(folder), "--smoke", "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert str(card) in err and message in err and err.count("\n") == 1
    card.write_text(original)
    (folder / "model.zip").write_bytes(b"\0" * 64)
    assert main(["evaluate", str(folder), "--smoke", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert str(folder / "model.zip") in err and "is not a readable SB3 model" in err


KILLED_RUN = """
import sys
from pathlib import Path
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.learning import training_run

out = Path(sys.argv[1])
config = TrainingConfig(
    episodes=10, agents=2, humans=5, duration=4.0, checkpoint_every=2, rotation_steps=3,
    dqn={"prefill_episodes": 1, "buffer_size": 200, "batch_size": 8},
)
original = training_run.TrainingMonitor._end_episode

def announce(self, model, info):
    original(self, model, info)
    print("episode", flush=True)

training_run.TrainingMonitor._end_episode = announce
training_run.run_training(config, out, resume=True, progress=False)
print("done", flush=True)
"""


@pytest.mark.parametrize("episodes_before_kill", [1, 3, 6])
def test_a_run_killed_at_any_moment_resumes_with_every_episode_logged_once(
    tmp_path: Path, episodes_before_kill: int
) -> None:
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "run.py"
    script.write_text(KILLED_RUN)
    out = tmp_path / "run"
    process = subprocess.Popen(
        [sys.executable, str(script), str(out)], stdout=subprocess.PIPE, text=True
    )
    assert process.stdout is not None
    for _ in range(episodes_before_kill):
        assert process.stdout.readline() == "episode\n"
    time.sleep(0.05 * episodes_before_kill)  # somewhere in the next episode, or in a save
    process.send_signal(signal.SIGKILL)
    process.wait()
    finished = subprocess.run(
        [sys.executable, str(script), str(out)], capture_output=True, text=True, check=True
    )
    assert finished.stdout.endswith("done\n")
    with (out / "episodes.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    # the header, then no loss, no repeat
    assert [int(r["episode"]) for r in rows] == list(range(1, 11))
    card = json.loads((out / "final" / "checkpoint.json").read_text())
    assert card["progress"]["episodes"] == 10


class _Killed(BaseException):
    """Stands for a SIGKILL right after a checkpoint was saved (nothing after it runs)."""


def test_a_resumed_run_goes_on_exactly_as_the_uninterrupted_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import torch as th

    from mixedtraffic.learning import training_run

    config = TrainingConfig(
        episodes=8,
        agents=2,
        humans=5,
        duration=5.0,
        checkpoint_every=3,
        rotation_steps=7,
        seed=3,
        dqn={"prefill_episodes": 1, "buffer_size": 300, "batch_size": 8},
    )
    whole = training_run.run_training(config, tmp_path / "whole", progress=False)
    original = training_run.save_checkpoint
    saves: list[int] = []

    def save_then_die(folder: Path, trainer: Any, *args: Any, **kwargs: Any) -> Path:
        path = original(folder, trainer, *args, **kwargs)
        saves.append(trainer.model.completed_episodes)
        if Path(folder).name == "checkpoint" and trainer.model.completed_episodes < config.episodes:
            raise _Killed
        return path

    monkeypatch.setattr(training_run, "save_checkpoint", save_then_die)
    with pytest.raises(_Killed):
        training_run.run_training(config, tmp_path / "killed", progress=False)
    monkeypatch.setattr(training_run, "save_checkpoint", original)
    killed_at = saves[0]
    assert 3 <= killed_at < config.episodes
    resumed = training_run.run_training(config, tmp_path / "killed", resume=True, progress=False)

    def log(folder: Path) -> list[dict[str, str]]:
        with (folder / "episodes.csv").open() as handle:
            return list(csv.DictReader(handle))

    assert log(tmp_path / "killed") == log(tmp_path / "whole")  # the same episodes, returns and ε
    assert resumed.model.num_timesteps == whole.model.num_timesteps
    for a, b in zip(resumed.model.q_net.parameters(), whole.model.q_net.parameters(), strict=True):
        assert th.allclose(a, b, rtol=0, atol=1e-6), (
            "the resumed network learned as the uninterrupted one"
        )


def test_snapshots_keep_each_checkpoints_policy_and_change_nothing_learned(tmp_path: Path) -> None:
    import torch as th

    from mixedtraffic.learning.checkpoint_io import REPLAY
    from mixedtraffic.learning.training_run import snapshot_folder

    config = TrainingConfig(episodes=5, **SMALL, dqn=DQN, seed=2)  # a checkpoint every 2 episodes
    plain = run_training(config, tmp_path / "plain", progress=False)
    args = add_train_parser(argparse.ArgumentParser().add_subparsers()).parse_args(
        ["--episodes", "5", "--out", "x", "--keep-snapshots"]
    )
    assert training_config(args).keep_snapshots
    kept = run_training(
        TrainingConfig(**{**config.to_json(), "keep_snapshots": True}),
        tmp_path / "kept",
        progress=False,
    )
    assert not (tmp_path / "plain" / "snapshots").exists()
    folders = sorted(p.name for p in (tmp_path / "kept" / "snapshots").iterdir())
    assert folders == ["episode-00002", "episode-00004"]
    assert snapshot_folder(tmp_path / "kept", 2).name == "episode-00002"
    env = gym.make(config.env_id, config=config.env_config())
    for episodes in (2, 4):
        folder = snapshot_folder(tmp_path / "kept", episodes)
        assert not (folder / REPLAY).exists()  # the policy only
        _, card = load_policy(folder, env)
        assert card["progress"]["episodes"] == episodes and card["config"]["keep_snapshots"]
    assert (tmp_path / "kept" / "episodes.csv").read_text() == (
        tmp_path / "plain" / "episodes.csv"
    ).read_text()
    for a, b in zip(kept.model.q_net.parameters(), plain.model.q_net.parameters(), strict=True):
        assert th.allclose(a, b, rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="keep_snapshots"):
        TrainingConfig(keep_snapshots="yes")  # type: ignore[arg-type]


def test_a_folder_that_holds_a_run_is_never_silently_replaced(tmp_path: Path) -> None:
    run_training(TrainingConfig(episodes=2, **SMALL, dqn=DQN), tmp_path, progress=False)
    lines = (tmp_path / "episodes.csv").read_text().splitlines()
    with pytest.raises(FileExistsError, match="already holds a run.*--resume.*--overwrite"):
        run_training(TrainingConfig(episodes=1, **SMALL, dqn=DQN), tmp_path, progress=False)
    assert (tmp_path / "episodes.csv").read_text().splitlines() == lines  # untouched
    with pytest.raises(SystemExit, match="already holds a run"):
        main(["train", "--smoke", "--no-progress", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="not both"):
        main(
            ["train", "--smoke", "--no-progress", "--out", str(tmp_path), "--resume", "--overwrite"]
        )
    trainer = run_training(
        TrainingConfig(episodes=1, **SMALL, dqn=DQN), tmp_path, overwrite=True, progress=False
    )
    assert trainer.model.completed_episodes == 1
    # header and the new episode
    assert len((tmp_path / "episodes.csv").read_text().splitlines()) == 2


def test_a_run_locks_its_folder_and_a_stale_lock_is_taken_over(tmp_path: Path) -> None:
    import socket
    import subprocess
    import sys

    from mixedtraffic.learning.training_run import LOCK, run_lock

    config = TrainingConfig(episodes=1, **SMALL, dqn=DQN)
    tmp_path.mkdir(exist_ok=True)
    # a live run: this process
    (tmp_path / LOCK).write_text(f"{os.getpid()} {socket.gethostname()}")
    with pytest.raises(RuntimeError, match="in use by another run"):
        run_training(config, tmp_path, progress=False)
    assert not (tmp_path / "config.json").exists()  # nothing was written
    dead = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True
    )
    # a killed run's lock
    (tmp_path / LOCK).write_text(f"{int(dead.stdout)} {socket.gethostname()}")
    trainer = run_training(config, tmp_path, progress=False)
    assert trainer.model.completed_episodes == 1
    assert not (tmp_path / LOCK).exists()  # released at the end
    # a second run while one trains
    with run_lock(tmp_path), pytest.raises(RuntimeError, match="in use"):
        run_training(config, tmp_path, resume=True, progress=False)
    assert not (tmp_path / LOCK).exists()


def test_validation_keeps_the_best_policy_and_changes_nothing_learned(tmp_path: Path) -> None:
    import torch as th

    from mixedtraffic.learning.checkpoint_io import read_card

    # checkpoints at 2 and 4, then the end
    config = TrainingConfig(episodes=5, **SMALL, dqn=DQN, seed=4)
    plain = run_training(config, tmp_path / "plain", progress=False)
    validated_config = TrainingConfig(
        **{**config.to_json(), "validation_episodes": 2, "validation_seed": 123}
    )
    validated = run_training(validated_config, tmp_path / "validated", progress=False)
    assert (
        not (tmp_path / "plain" / "best").exists()
        and not (tmp_path / "plain" / "validation.csv").exists()
    )
    # the same episodes and the same network: validation draws nothing from the run's random state
    assert (tmp_path / "plain" / "episodes.csv").read_text() == (
        tmp_path / "validated" / "episodes.csv"
    ).read_text()
    for a, b in zip(
        plain.model.policy.parameters(), validated.model.policy.parameters(), strict=True
    ):
        assert th.equal(a, b)
    rows = training_run.validation_rows(tmp_path / "validated")
    assert [(int(r["episode"]), r["behaviour"]) for r in rows] == [
        (n, b) for n in (2, 4, 5) for b in ("aggressive", "moderate", "conservative")
    ]
    assert all(int(r["episodes"]) == 2 and int(r["seed"]) == 123 for r in rows)
    scores = {int(r["episode"]): float(r["score"]) for r in rows}
    for r in rows:  # the score is the mean over the behaviours of MF + C
        same = [float(x["MF"]) + float(x["C"]) for x in rows if x["episode"] == r["episode"]]
        assert float(r["score"]) == pytest.approx(np.mean(same), abs=0.01)
    chosen = min(scores, key=lambda n: (scores[n], n))  # the earliest of the lowest
    best = json.loads((tmp_path / "validated" / "best" / "validation.json").read_text())
    assert best["episode"] == chosen
    assert read_card(tmp_path / "validated" / "best")["progress"]["episodes"] == chosen
    marked = {int(r["episode"]) for r in rows if r["best"] == "1"}
    assert chosen in marked and all(scores[n] <= scores[min(marked)] for n in marked)
    # a run folder given as a checkpoint is its best policy; final/ stays the final one
    model, card = load_policy(tmp_path / "validated")
    assert card["progress"]["episodes"] == chosen
    assert load_policy(tmp_path / "plain")[1]["progress"]["episodes"] == 5  # no best/: the final
    with pytest.raises(ValueError, match="validation_behaviours"):
        TrainingConfig(validation_behaviours=[])
    with pytest.raises(
        ValueError, match=r"validation_behaviours has unknown behaviours \['reckless'\]"
    ):
        run_training(
            TrainingConfig(validation_behaviours=["reckless"]), tmp_path / "never", progress=False
        )
    assert not (tmp_path / "never").exists()
    with pytest.raises(ValueError, match="validation_episodes"):
        TrainingConfig(validation_episodes=-1)


def test_evaluate_out_refuses_to_replace_results_and_locks_its_folder(tmp_path: Path) -> None:
    import socket

    from mixedtraffic.learning.training_run import LOCK

    out = tmp_path / "test"
    command = ["evaluate", "--scripted", "blocking", "--smoke", "--no-progress", "--out", str(out)]
    assert main(command) == 0
    first = (out / "summary.json").read_text()
    with pytest.raises(
        FileExistsError, match=r"already holds results \(summary.json, episodes.csv\).*--overwrite"
    ):
        main(["--debug", *command])
    assert (out / "summary.json").read_text() == first  # untouched
    (out / LOCK).write_text(f"{os.getpid()} {socket.gethostname()}")  # another live run holds it
    with pytest.raises(RuntimeError, match="in use by another run"):
        main(["--debug", *command, "--overwrite"])
    (out / LOCK).unlink()
    assert main([*command, "--seed", "7", "--overwrite"]) == 0
    assert json.loads((out / "summary.json").read_text())["seed"] == 7
    assert not (out / LOCK).exists()


def test_a_sweep_locks_its_study_folder(tmp_path: Path) -> None:
    import socket

    from mixedtraffic.learning.training_run import LOCK

    tmp_path.mkdir(exist_ok=True)
    # a sweep already runs here
    (tmp_path / LOCK).write_text(f"{os.getpid()} {socket.gethostname()}")
    with pytest.raises(RuntimeError, match="in use by another run"):
        main(
            [
                "--debug",
                "sweep",
                "comparison",
                "--budget",
                "smoke",
                "--out",
                str(tmp_path),
                "--no-progress",
            ]
        )
    assert [p.name for p in tmp_path.iterdir()] == [LOCK]  # nothing was started


def test_presets_default_and_paper() -> None:
    from mixedtraffic.learning.training_config import PRESETS

    default, paper, mean = (
        TrainingConfig(),
        TrainingConfig(preset="paper"),
        TrainingConfig(preset="mean"),
    )
    # the paper's: SafeDQN's own defaults
    assert default.preset == "default" and PRESETS["paper"] == {}
    # measured: the default is the paper's table
    assert default.agent_kwargs() == paper.agent_kwargs()
    assert (mean.agent_kwargs()["loss"], mean.agent_kwargs()["reward_scale"]) == ("mse", 0.01)
    assert "loss" not in paper.agent_kwargs()
    own = TrainingConfig(preset="mean", dqn={"reward_scale": 0.5}).agent_kwargs()
    # the run's dqn overrides come on top
    assert own["reward_scale"] == 0.5 and own["loss"] == "mse"
    old_card = {k: v for k, v in default.to_json().items() if k != "preset"}
    assert TrainingConfig.from_json(old_card).preset == "paper"  # cards from before the presets
    args = add_train_parser(argparse.ArgumentParser().add_subparsers()).parse_args(
        ["--out", "x", "--preset", "paper"]
    )
    assert training_config(args).preset == "paper"
    args = add_train_parser(argparse.ArgumentParser().add_subparsers()).parse_args(
        [
            "--out",
            "x",
            "--validation-episodes",
            "60",
            "--validation-behaviours",
            "aggressive",
            "--checkpoint-every",
            "125",
        ]
    )
    config = training_config(args)
    assert (config.validation_episodes, config.validation_behaviours, config.checkpoint_every) == (
        60,
        ["aggressive"],
        125,
    )
    assert TrainingConfig().validation_behaviours == ["aggressive", "moderate", "conservative"]
    with pytest.raises(ValueError, match="preset='fast' is unknown"):
        TrainingConfig(preset="fast")
