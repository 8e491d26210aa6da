"""Rerun recordings of a rollout: read back with rerun.chunk.RrdReader."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import mixedtraffic
from mixedtraffic.actions import ACTIONS
from mixedtraffic.cli import main
from mixedtraffic.env import multi_agent_env
from mixedtraffic.evaluation.rollout import run_rollout
from mixedtraffic.policies import PolicyInput, PredictPolicy, Yielding, as_policy
from mixedtraffic.safety import SafetyMask
from mixedtraffic.viz.human_driving import RandomPolicy
from mixedtraffic.viz.rerun import entity_rows, event_log, record_rollout, replay_command, show

SPEEDS = (10.0, 15.0, 20.0, 25.0, 30.0)
SMALL = {"behaviour": "aggressive", "duration": 6, "humans_count": 12, "controlled_vehicles": 3}


@pytest.fixture(scope="module")
def crash_recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """Aggressive HVs, random AVs, no mask, no termination: seed 0 has several crashes."""
    config = {"behaviour": "aggressive", "safety": None, "terminate_on": "never"}
    env = gym.make(mixedtraffic.SCENARIO_IDS["merge"], config=config)
    path = tmp_path_factory.mktemp("rrd") / "crash.rrd"
    rollout = record_rollout(env, RandomPolicy(0), path, seed=0)
    return path, rollout


@pytest.fixture(scope="module")
def masked_recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    env = gym.make(mixedtraffic.SCENARIO_IDS["merge"], config=SMALL)
    path = tmp_path_factory.mktemp("rrd") / "masked.rrd"
    rollout = record_rollout(env, Yielding(), path, seed=0, mask=SafetyMask(target_speeds=SPEEDS))
    return path, rollout


def test_entities_and_step_counts(masked_recording: tuple[Path, object]) -> None:
    path, rollout = masked_recording
    rows = entity_rows(path)
    steps = len(rollout.steps)  # type: ignore[attr-defined]
    assert steps == 6  # 6 s at 1 Hz
    assert rows["/world/road/lanes"] == 0 and "/world/road/lanes" in rows  # static
    assert rows["/world/vehicles"] == rows["/world/velocity"] == 1 + 15 * steps  # every sim frame
    assert rows["/world/follow"] == rows["/world/labels"] == rows["/world/vehicles"]
    for av in ("av_0", "av_1", "av_2"):
        assert rows[f"/speed/{av}"] == steps
        assert rows[f"/reward/{av}/total"] == steps
        for term in ("ego/speed", "ego/crash", "social/sympathy", "social/cooperation", "svo"):
            assert rows[f"/reward/{av}/{term}"] == steps
        for action in ACTIONS:
            assert rows[f"/safety/{av}/{action}"] == steps
    assert "/speed/av_3" not in rows


def test_event_log_lists_actions_and_interventions(masked_recording: tuple[Path, object]) -> None:
    path, rollout = masked_recording
    events = event_log(path)
    infos = [text for _, level, text in events if text.startswith("step ")]
    assert len(infos) == len(rollout.steps)  # type: ignore[attr-defined]
    warnings = [text for _, level, text in events if level == "WARN" and text.startswith("mask:")]
    interventions = rollout.metrics()["interventions"]  # type: ignore[attr-defined]
    assert interventions > 0 and len(warnings) == interventions
    assert "→" in warnings[0] and "TTC" in warnings[0]
    mission = [text for _, _, text in events if text.startswith("mission ")]
    assert len(mission) == 1 and rollout.mission["status"] in mission[0]  # type: ignore[attr-defined]


def test_crashes_are_logged_as_errors(crash_recording: tuple[Path, object]) -> None:
    path, rollout = crash_recording
    crashed = rollout.steps[-1].crashed  # type: ignore[attr-defined]
    assert crashed, "random AVs without the mask should crash"
    errors = [text for _, level, text in event_log(path) if level == "ERROR"]
    assert errors == [f"crash: {vid}" for vid in crashed]


def test_blueprint_is_stored(masked_recording: tuple[Path, object]) -> None:
    from rerun.chunk import RrdReader

    reader = RrdReader(masked_recording[0])
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    assert reader.recordings()[0].application_id == "mixedtraffic"


def test_the_road_view_follows_the_mission_car_and_names_the_avs(
    masked_recording: tuple[Path, object],
) -> None:
    from rerun.chunk import RrdReader

    path, rollout = masked_recording
    mission = rollout.classes.index("mission")  # type: ignore[attr-defined]
    columns: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path in ("/world/follow", "/world/labels") and not chunk.is_static:
            for key, values in chunk.to_record_batch().to_pydict().items():
                columns.setdefault(chunk.entity_path, {}).setdefault(key, []).extend(values)
    follow = columns["/world/follow"]
    order = np.argsort([t.total_seconds() for t in follow["time"]], kind="stable")
    x = [follow["Transform3D:translation"][k][0][0] for k in order]
    frames = rollout.frames  # type: ignore[attr-defined]
    np.testing.assert_allclose(x, [f.position[mission, 0] for f in frames], rtol=1e-6)
    assert all(t[0][1] == 0.0 for t in follow["Transform3D:translation"])  # along the road only
    named = {label for labels in columns["/world/labels"]["Points2D:labels"] for label in labels}
    ids = rollout.ids  # type: ignore[attr-defined]
    assert named == {ids[int(slot)] for slot in rollout.agents} | {ids[mission]}  # type: ignore[attr-defined]


def test_decision_frames_only(tmp_path: Path) -> None:
    env = gym.make(mixedtraffic.SCENARIO_IDS["exit"], config=SMALL)
    record_rollout(env, Yielding(), tmp_path / "exit.rrd", seed=1, substeps=False)
    assert entity_rows(tmp_path / "exit.rrd")["/world/vehicles"] == 6 + 1


def test_rollout_is_seeded() -> None:
    env = gym.make(mixedtraffic.SCENARIO_IDS["merge"], config=SMALL)
    a = run_rollout(env, Yielding(), seed=3, substeps=False)
    b = run_rollout(env, Yielding(), seed=3, substeps=False)
    np.testing.assert_array_equal(a.frames[-1].position, b.frames[-1].position)
    assert a.metrics() == b.metrics()


def test_predict_policy_gets_each_observation_and_mask() -> None:
    calls: list[tuple[np.ndarray, np.ndarray | None]] = []

    class Model:
        def predict(
            self,
            observation: np.ndarray,
            deterministic: bool = True,
            action_masks: np.ndarray | None = None,
        ) -> tuple[int, None]:
            calls.append((observation, action_masks))
            return 4, None

    policy = as_policy(Model())
    assert isinstance(policy, PredictPolicy)
    env = gym.make(mixedtraffic.SCENARIO_IDS["merge"], config=SMALL)
    rollout = run_rollout(env, Model(), seed=0, mask=True, substeps=False)  # the env's own mask
    assert all(r.chosen == (4, 4, 4) for r in rollout.steps)
    masked = [c for c in calls if c[1] is not None]  # the others are the unmasked proposals
    assert len(masked) == 3 * len(rollout.steps)
    assert len(calls) - len(masked) == 3 * sum(
        not (r.safety_scores >= 1.5).all() for r in rollout.steps
    )
    assert any(not c[1].all() for c in masked)
    calls.clear()
    # no mask applied: all actions allowed
    unmasked = run_rollout(env, Model(), seed=0, substeps=False)
    assert len(calls) == 3 * len(unmasked.steps) and all(c[1].all() for c in calls)
    observations, info = env.reset(seed=0)
    state = PolicyInput(multi_agent_env(env).scene(), tuple(observations), np.ones((3, 5), bool))
    assert tuple(as_policy(Yielding()).act(state)) == Yielding()(state.scene)
    with pytest.raises(TypeError, match="policy"):
        as_policy(42)


def test_show_returns_a_notebook_viewer(masked_recording: tuple[Path, object]) -> None:
    from rerun.notebook import Viewer

    assert isinstance(show(masked_recording[0]), Viewer)
    with pytest.raises(FileNotFoundError, match="record_rollout"):
        show("missing.rrd")


def test_replay_command_dry_run(
    masked_recording: tuple[Path, object], capsys: pytest.CaptureFixture[str]
) -> None:
    path = masked_recording[0]
    # this machine only
    assert replay_command(path)[-4:] == ["rerun", "--bind", "127.0.0.1", str(path)]
    assert main(["replay", str(path), "--dry-run"]) == 0
    assert "-m rerun" in capsys.readouterr().out
    assert main(["replay", "missing.rrd", "--dry-run"]) == 2
    assert "not a file" in capsys.readouterr().err
    for content in (b"", b"garbage, not a recording"):
        fake = path.with_name("fake.rrd")
        fake.write_bytes(content)
        assert main(["replay", str(fake), "--dry-run"]) == 2
        assert "is not a rerun recording" in capsys.readouterr().err


def test_mask_interventions_inside_a_learned_policy_reach_the_rollout_and_the_recording(
    tmp_path: Path,
) -> None:
    from mixedtraffic import checkpoints
    from mixedtraffic.evaluation.metrics import evaluate

    config = checkpoints.training_config("merge-social").env_config()
    config.update(behaviour="aggressive", duration=8)
    model = checkpoints.pretrained("merge-social")
    report = evaluate(model, "mixedtraffic/merge-v0", config, 2, 100_000, progress=False)
    env = gym.make("mixedtraffic/merge-v0", config=config)
    counts = []
    for k, record in enumerate(report.records):
        rollout = run_rollout(env, model, 100_000 + k, mask=True, substeps=False)
        counts.append(sum(len(step.interventions) for step in rollout.steps))
        assert counts[-1] == record.interventions  # what evaluate counts, the rollout records
        for step in rollout.steps:
            # the greedy action was unsafe, the executed one is not
            for intervention in step.interventions:
                assert (
                    intervention.original_score
                    < rollout.safety_threshold
                    <= intervention.replacement_score
                )
                assert step.executed[intervention.agent] == intervention.replacement
    assert sum(counts) > 0
    path = tmp_path / "learned.rrd"
    record_rollout(env, model, path, seed=100_000, mask=True, substeps=False)
    logged = [
        text for _, level, text in event_log(path) if level == "WARN" and text.startswith("mask:")
    ]
    assert len(logged) == counts[0]


def test_replay_without_a_display_says_how_to_view_the_file(
    masked_recording: tuple[Path, object],
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    path = masked_recording[0]
    assert main(["replay", str(path)]) == 1  # no viewer started
    err = capsys.readouterr().err
    assert "no display" in err and f"rerun {path}" in err
    assert "--web-viewer" in err and "show(" in err


def test_the_notebook_viewer_loads_its_assets_from_this_machine_by_default(
    masked_recording: tuple[Path, object], monkeypatch: pytest.MonkeyPatch
) -> None:
    import urllib.request

    import rerun_notebook

    from mixedtraffic.viz import rerun as viz_rerun

    monkeypatch.delenv("RERUN_NOTEBOOK_ASSET", raising=False)
    monkeypatch.setattr(viz_rerun, "_assets", {})
    for name in ("_esm", "ESM_MOD", "ASSET_ENV", "ASSET_IS_URL"):  # restored after the test
        target = rerun_notebook.Viewer if name == "_esm" else rerun_notebook
        monkeypatch.setattr(target, name, getattr(target, name))
    viewer = show(masked_recording[0])
    url = viewer._viewer._esm
    assert url.startswith("http://localhost:") and url.endswith("/widget.js")
    with urllib.request.urlopen(url, timeout=30) as response:  # served offline, from the wheel
        assert response.read() == Path(rerun_notebook.WIDGET_PATH).read_bytes()
    wasm = url.replace("widget.js", "re_viewer_bg.wasm")
    head = urllib.request.Request(wasm, method="HEAD")
    with urllib.request.urlopen(head, timeout=30) as response:
        assert response.status == 200
    assert rerun_notebook.ASSET_IS_URL is False  # no "failed to fetch" banner for the hosted files
    assert viz_rerun.viewer_assets("hosted").startswith("https://app.rerun.io/version/")
    assert show(masked_recording[0])._viewer._esm.startswith("https://app.rerun.io/")  # no restart
    assert rerun_notebook.ASSET_IS_URL is True
    assert viz_rerun.viewer_assets("local") == url  # one server, started once
    assert show(masked_recording[0], assets="local")._viewer._esm == url
    with pytest.raises(ValueError, match="mode='cdn'.*'local', 'hosted', 'inline'"):
        viz_rerun.viewer_assets("cdn")


def test_a_rerun_notebook_asset_set_by_the_user_stands(
    masked_recording: tuple[Path, object], monkeypatch: pytest.MonkeyPatch
) -> None:
    import rerun_notebook

    from mixedtraffic.viz import rerun as viz_rerun

    monkeypatch.setenv("RERUN_NOTEBOOK_ASSET", "https://example.org/widget.js")
    monkeypatch.setattr(viz_rerun, "_assets", {})
    monkeypatch.setattr(rerun_notebook.Viewer, "_esm", "https://example.org/widget.js")
    assert show(masked_recording[0])._viewer._esm == "https://example.org/widget.js"
