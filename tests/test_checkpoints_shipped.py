"""The pretrained checkpoints shipped in ``mixedtraffic/checkpoints`` and the demo that uses
them."""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mixedtraffic
from mixedtraffic import checkpoints
from mixedtraffic.cli import build_parser, main
from mixedtraffic.cli.learning import training_config
from mixedtraffic.learning.checkpoint_io import IncompatibleCheckpointError, read_card
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.observations import env_config_for
from mixedtraffic.policies import GapOpening

REQUIRED = ("merge-social", "merge-egoistic", "exit-social", "exit-egoistic")


def test_social_and_egoistic_ship_for_both_scenarios() -> None:
    assert set(REQUIRED) <= set(checkpoints.list_pretrained())
    for name in REQUIRED:
        config = checkpoints.training_config(name)
        scenario, _, kind = name.partition("-")
        assert config.scenario == scenario
        assert config.phi_degrees == (45.0 if kind == "social" else 0.0)
        assert config.safety_threshold > 0, "trained with the safety mask on"
        assert config.behaviour == "mixed", "trained over mixed human behaviours"


@pytest.mark.parametrize("name", REQUIRED)
def test_recorded_command_made_the_checkpoint(name: str) -> None:
    command = (checkpoints.pretrained_path(name) / "COMMAND.txt").read_text().splitlines()[0]
    argv = shlex.split(command)
    assert argv[0] == "mixedtraffic"
    args = build_parser().parse_args(argv[1:])
    assert args.command == "train"
    card = checkpoints.card(name)
    # cards written before a TrainingConfig field existed load it at its default
    assert set(card["config"]) <= set(TrainingConfig(episodes=1).to_json())
    assert training_config(args).to_json() == TrainingConfig.from_json(card["config"]).to_json()
    assert card["progress"]["episodes"] == card["config"]["episodes"], "trained to its budget"
    assert card["library_version"] == mixedtraffic.__version__


def test_checkpoints_are_small() -> None:
    files = [p for p in checkpoints.FOLDER.rglob("*") if p.is_file()]
    assert not [p.name for p in files if p.name in ("replay.pkl", "frozen.pt")], "no resume state"
    for name in checkpoints.list_pretrained():  # a few MB each at most
        assert sum(p.stat().st_size for p in files if p.parent.name == name) < 5e6  # [bytes]


def test_a_shipped_policy_drives_the_env_of_its_observation() -> None:
    model = checkpoints.pretrained("merge-social")
    assert model.observation_config == {"type": "velocity_map"}  # the paper's full method
    config = env_config_for(model, {"humans_count": 6, "duration": 3})
    env = gym.make("mixedtraffic/merge-v0", config=config)
    observations, _ = env.reset(seed=1)
    checkpoints.pretrained("merge-social", env)  # fits
    actions, _ = model.predict(np.stack(observations), deterministic=True)
    assert actions.shape == (4,)
    assert set(actions.tolist()) <= set(range(5))
    env.close()
    with pytest.raises(ValueError, match="reads observation type 'velocity_map'"):
        env_config_for(model, {"observation": {"type": "kinematics"}})
    assert env_config_for(GapOpening(), {"duration": 3}) == {"duration": 3}  # scripted: unchanged


def test_evaluators_and_rollouts_feed_a_learned_policy_its_own_observation() -> None:
    from mixedtraffic.evaluation.metrics import evaluate
    from mixedtraffic.evaluation.rollout import run_rollout
    from mixedtraffic.viz.compare import compare_policies

    model = checkpoints.pretrained("merge-egoistic")
    small = {"humans_count": 6, "duration": 2}
    report = evaluate(model, "mixedtraffic/merge-v0", small, episodes=1, seed=3)
    assert report.records[0].steps > 0
    rows = compare_policies(
        {"egoistic": model, "gap-opening": GapOpening()},
        behaviours=("aggressive",),
        episodes=1,
        seed=3,
        config=small,
    )
    assert [row["policy"] for row in rows] == ["egoistic", "gap-opening"]
    kinematics = gym.make("mixedtraffic/merge-v0", config=small)
    with pytest.raises(
        ValueError, match="reads observation type 'velocity_map' but the env gives 'kinematics'"
    ):
        run_rollout(kinematics, model, seed=3)
    kinematics.close()


def test_a_mismatched_env_is_refused_by_name() -> None:
    env = gym.make("mixedtraffic/merge-v0", config={"observation": {"vehicles_count": 4}})
    with pytest.raises(IncompatibleCheckpointError, match="observation shape"):
        checkpoints.pretrained("merge-social", env)
    env.close()
    with pytest.raises(ValueError, match="merge-social"):
        checkpoints.pretrained_path("merge-altruistic")


def test_the_widgets_offer_the_shipped_policies() -> None:
    from mixedtraffic.viz import widgets

    assert {"social (merge)", "egoistic (merge)", "social (exit)", "egoistic (exit)"} <= set(
        widgets.available_policies()
    )
    assert widgets.DEFAULT_LEARNED == "social (merge)"
    assert hasattr(widgets.POLICIES["egoistic (exit)"](), "predict")


@pytest.mark.slow
def test_demo_prints_the_table_and_writes_two_recordings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["demo", "--episodes", "1", "--out", str(tmp_path), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "merge-social" in printed and "merge-egoistic" in printed
    assert "gap-opening (scripted)" in printed and "blocking (scripted)" in printed
    assert "C %" in printed and "MF %" in printed and "DT m" in printed
    summary = json.loads((tmp_path / "demo_summary.json").read_text())
    assert [p["policy"] for p in summary["policies"]] == [
        "merge-social", "merge-egoistic", "gap-opening (scripted)", "blocking (scripted)"
    ]
    assert all(isinstance(p[k], float) for p in summary["policies"] for k in ("C", "MF_low", "DT"))
    recordings = sorted(tmp_path.glob("*.rrd"))
    assert [p.name.split("-seed")[0] for p in recordings] == ["merge-egoistic", "merge-social"]
    assert f"mixedtraffic replay {recordings[0]}" in printed


@pytest.mark.parametrize("scenario", ["merge", "exit"])
def test_the_phi_family_is_trained_at_its_angles_with_one_command(scenario: str) -> None:
    family = checkpoints.phi_family(scenario)
    assert set(family) == {0.0, 15.0, 30.0, 45.0, 60.0, 90.0}
    commands = set()
    for degrees, folder in family.items():
        config = TrainingConfig.from_json(read_card(folder)["config"])
        assert config.scenario == scenario and config.phi_degrees == degrees
        assert config.observation == "kinematics"
        words = shlex.split((folder / "COMMAND.txt").read_text().splitlines()[0])
        phi = words.index("--phi")
        assert float(words[phi + 1]) == degrees and "--out" in words
        commands.add(shlex.join(words[:phi] + words[phi + 2 : words.index("--out")]))
    assert len(commands) == 1, f"the family differs in more than φ: {commands}"


def test_nearest_phi_picks_the_closest_trained_angle() -> None:
    family = sorted(checkpoints.phi_family("merge"))
    for low, high in zip(family, family[1:], strict=False):
        assert checkpoints.nearest_phi("merge", low + 0.4 * (high - low)) == low
        assert checkpoints.nearest_phi("merge", low + 0.6 * (high - low)) == high
        assert checkpoints.nearest_phi("merge", (low + high) / 2) == low  # a tie: the smaller
    assert checkpoints.nearest_phi("merge", 90.0) == family[-1]
    model, trained = checkpoints.pretrained_phi("merge", family[-1] + 1)
    assert trained == family[-1] and checkpoints.pretrained_phi("merge", family[-1])[0] is model
    with pytest.raises(ValueError, match="scenario='roundabout' has no φ family; the family"):
        checkpoints.phi_family("roundabout")
