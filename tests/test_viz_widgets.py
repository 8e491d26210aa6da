"""Widget panels: the callbacks, called directly, and the comparison tables."""

from __future__ import annotations

import math
from dataclasses import replace

import matplotlib
import pytest

matplotlib.use("Agg")

from mixedtraffic.env import multi_agent_env  # noqa: E402
from mixedtraffic.policies import Blocking, Yielding  # noqa: E402
from mixedtraffic.viz import widgets  # noqa: E402
from mixedtraffic.viz.compare import compare_policies, mean_table, share_table  # noqa: E402

SMALL = {"duration": 5, "humans_count": 10, "controlled_vehicles": 2}


def test_settings_make_the_env_config_and_the_mask() -> None:
    settings = widgets.PanelSettings(
        behaviour="graded", lateral=0.2, longitudinal=0.9, phi_degrees=30, threshold=2.0
    )
    config = settings.env_config()
    assert config["behaviour"] == {"lateral": 0.2, "longitudinal": 0.9}
    assert math.isclose(config["reward"].phi, math.radians(30))
    mask = settings.mask()
    assert mask is not None and mask.threshold == 2.0 and mask.target_speeds[0] == 10.0
    assert widgets.PanelSettings(threshold=0.0).mask() is None
    env = settings.make_env()
    assert multi_agent_env(env).config["behaviour"] == {"lateral": 0.2, "longitudinal": 0.9}


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"policy": "nobody"}, "policy"),
        ({"behaviour": "angry"}, "behaviour"),
        ({"threshold": -1.0}, "threshold"),
        ({"scenario": "roundabout"}, "scenario"),
    ],
)
def test_bad_settings_name_the_parameter(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        widgets.PanelSettings(**kwargs)  # type: ignore[arg-type]


def test_run_panel_returns_metrics_decomposition_and_animation() -> None:
    settings = widgets.PanelSettings(behaviour="moderate", seed=2, config=SMALL)
    result = widgets.run_panel(settings, animate=True, every=15)
    assert result.metrics["steps"] == 5 and result.metrics["seed"] == 2
    assert result.animation.count("data:image/png;base64") == 6
    assert "svo" in [t.get_text() for t in result.decomposition.axes[1].get_yticklabels()]
    assert "<th style='text-align:left'>mission</th>" in widgets.metrics_html(result.metrics)


def test_panel_reads_its_widgets_and_runs() -> None:
    panel = widgets.RolloutPanel(widgets.PanelSettings(config=SMALL), animate=False)
    assert panel.inputs["lateral"].disabled
    panel.inputs["behaviour"].value = "graded"
    assert not panel.inputs["lateral"].disabled
    panel.inputs["lateral"].value = 0.3
    panel.inputs["phi"].value = 0
    panel.inputs["policy"].value = "blocking"
    settings = panel.settings()
    assert settings.behaviour_spec() == {"lateral": 0.3, "longitudinal": 1.0}
    assert settings.phi_degrees == 0 and settings.policy == "blocking" and settings.config == SMALL
    result = panel.on_run()
    assert panel.last_result is result and result.settings == settings
    assert not panel.run_button.disabled


def test_controls_subset_and_registered_policies() -> None:
    panel = widgets.RolloutPanel(controls=("behaviour", "seed"), animate=False)
    assert len(panel.widget.children) == 2 + 2  # two knobs, the button, the output
    with pytest.raises(ValueError, match="controls"):
        widgets.RolloutPanel(controls=("colour",))
    widgets.register_policy("always yielding", Yielding)
    try:
        assert "always yielding" in widgets.RolloutPanel().inputs["policy"].options
        assert widgets.PanelSettings(policy="always yielding").policy == "always yielding"
    finally:
        del widgets.POLICIES["always yielding"]


def test_compare_policies_runs_the_same_seeds_for_each_pair() -> None:
    rows = compare_policies(
        {"yielding": Yielding(), "blocking": Blocking()}, behaviours=("aggressive", "conservative"),
        episodes=2, seed=5, config=SMALL,
    )  # fmt: skip
    assert len(rows) == 2 * 2 * 2
    assert [r["seed"] for r in rows[:4]] == [5, 6, 5, 6]
    failed = share_table(rows, "mission_failed")
    assert set(failed) == {"aggressive", "conservative"} and set(failed["aggressive"]) == {
        "yielding",
        "blocking",
    }
    for share, low, high in (c for row in failed.values() for c in row.values()):
        assert 0 <= low <= share <= high <= 100
    distance = mean_table(rows)
    assert all(cell[0] > 0 for row in distance.values() for cell in row.values())


def test_each_run_says_whether_the_mask_was_on_and_what_phi_does() -> None:
    on = widgets.settings_html(
        widgets.PanelSettings(policy="yielding", threshold=1.5), {"interventions": 3}
    )
    assert (
        "mask on (TTC ≥ 1.5 s): 3 interventions" in on
        and "does not change what yielding does" in on
    )
    off = widgets.settings_html(
        widgets.PanelSettings(policy="blocking", threshold=0.0, phi_degrees=30), {}
    )
    assert "mask off" in off and "φ = 30° scores the reward" in off


def test_a_failed_run_says_what_went_wrong_in_the_panel(monkeypatch: pytest.MonkeyPatch) -> None:
    panel = widgets.RolloutPanel(widgets.PanelSettings(config=SMALL), animate=False)
    assert panel.inputs["seed"].min == 0  # the seed box takes no negative seed

    def broken(settings: widgets.PanelSettings, animate: bool = True) -> widgets.PanelResult:
        raise ValueError("threshold=9 is out of range")

    import IPython.display

    # what the panel displays (outside a kernel the Output widget keeps nothing)
    shown: list[str] = []
    monkeypatch.setattr(
        IPython.display, "display", lambda item: shown.append(getattr(item, "data", str(item)))
    )
    monkeypatch.setattr(widgets, "run_panel", broken)
    assert panel.on_run() is None
    assert isinstance(panel.last_error, ValueError)
    assert shown[0] == "<p>running one seeded episode…</p>"
    assert "The run failed" in shown[-1] and "ValueError: threshold=9 is out of range" in shown[-1]
    assert not panel.run_button.disabled
    with pytest.raises(ValueError, match="seed=-1 must be an integer >= 0"):
        widgets.PanelSettings(seed=-1)


def test_phi_drives_the_policy_trained_nearest_to_it() -> None:
    from mixedtraffic import checkpoints

    settings = widgets.PanelSettings(
        policy=widgets.PHI_POLICY, phi_degrees=40, behaviour="aggressive"
    )
    trained = checkpoints.nearest_phi("merge", 40)
    line = widgets.settings_html(settings, {"interventions": 0})
    assert f"policy trained at φ = {trained:g}° (nearest to 40°, merge)" in line
    egoistic = widgets._phi_member("merge", 0)
    assert widgets._phi_member("merge", 40) is checkpoints.pretrained_phi("merge", trained)[0]
    assert widgets._phi_member("merge", 40) is not egoistic
    config = {"duration": 3}  # the family's own traffic (4 AVs), a short episode
    for phi in (0.0, 40.0):
        result = widgets.run_panel(replace(settings, phi_degrees=phi, config=config), animate=False)
        assert result.metrics["steps"] == 3
    exit_line = widgets.settings_html(replace(settings, scenario="exit", phi_degrees=80), {})
    nearest = checkpoints.nearest_phi("exit", 80)
    assert f"trained at φ = {nearest:g}° (nearest to 80°, exit)" in exit_line
