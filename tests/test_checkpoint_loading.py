"""Loading a checkpoint for testing unpickles nothing unless told ``allow_pickle``."""

from __future__ import annotations

import base64
import io
import json
import os
import pickle
import shutil
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mixedtraffic  # noqa: F401
from mixedtraffic import checkpoints
from mixedtraffic.cli import main
from mixedtraffic.learning.checkpoint_io import load_policy
from mixedtraffic.observations import env_config_for


class _MakesADirectory:
    """A pickle that runs code when loaded: it creates ``path``."""

    def __init__(self, path: Path) -> None:
        self.path = str(path)

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return os.mkdir, (self.path,)


def _rewrite(zip_path: Path, name: str, content: bytes) -> None:
    """Replace one member of a zip."""
    with zipfile.ZipFile(zip_path) as archive:
        members = {info.filename: archive.read(info.filename) for info in archive.infolist()}
    members[name] = content
    with zipfile.ZipFile(zip_path, "w") as archive:
        for member, data in members.items():
            archive.writestr(member, data)


@pytest.mark.parametrize("name", ["merge-social", "exit-egoistic"])
def test_weights_only_model_predicts_as_the_full_model(name: str) -> None:
    folder = checkpoints.pretrained_path(name)
    light, card = load_policy(folder)
    full, _ = load_policy(folder, allow_pickle=True)
    assert light.num_timesteps == full.num_timesteps == card["progress"]["timesteps"]
    assert light.observation_config is not None
    assert light.observation_config["type"] == full.observation_config["type"]
    env = gym.make(
        mixedtraffic.SCENARIO_IDS[card["config"]["scenario"]], config=env_config_for(light, {})
    )
    for seed in range(3):
        observations, _ = env.reset(seed=seed)
        batch = np.stack(observations)
        np.testing.assert_allclose(
            light.q_values(batch), full.q_values(batch), rtol=1e-6, atol=1e-6
        )
        masks = np.ones((len(batch), 5), bool)
        masks[:, 3] = False
        assert (
            light.predict(batch, deterministic=True, action_masks=masks)[0].tolist()
            == full.predict(batch, deterministic=True, action_masks=masks)[0].tolist()
        )
    env.close()


def test_a_crafted_model_runs_no_code_unless_pickles_are_allowed(tmp_path: Path) -> None:
    folder = tmp_path / "crafted"
    shutil.copytree(checkpoints.pretrained_path("exit-social"), folder)
    planted = tmp_path / "planted"
    with zipfile.ZipFile(folder / "model.zip") as archive:
        data = json.loads(archive.read("data"))
    data["observation_space"] = {
        ":type:": "<class 'gymnasium.spaces.box.Box'>",
        ":serialized:": base64.b64encode(pickle.dumps(_MakesADirectory(planted))).decode(),
    }
    _rewrite(folder / "model.zip", "data", json.dumps(data).encode())
    model, _ = load_policy(folder)  # the card and the weights only
    assert not planted.exists()
    assert model.predict(np.zeros(model.observation_space.shape, np.float32), deterministic=True)[
        0
    ] in range(5)
    assert main(["evaluate", str(folder), "--smoke", "--no-progress"]) == 0
    assert not planted.exists()
    with pytest.raises(Exception):  # noqa: B017  SB3 unpickles the field (and then fails on it)
        load_policy(folder, allow_pickle=True)
    assert planted.is_dir(), "the crafted field does run code when unpickled"


def test_crafted_weights_are_refused_without_running_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "crafted"
    shutil.copytree(checkpoints.pretrained_path("exit-social"), folder)
    planted = tmp_path / "planted"
    buffer = io.BytesIO()
    import torch

    torch.save({"q_net.weight": _MakesADirectory(planted)}, buffer)
    _rewrite(folder / "model.zip", "policy.pth", buffer.getvalue())
    with pytest.raises(ValueError, match="is not a readable SB3 model"):
        load_policy(folder)
    assert not planted.exists()
    assert main(["evaluate", str(folder), "--smoke", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert str(folder / "model.zip") in err and err.count("\n") == 1
    assert not planted.exists()
