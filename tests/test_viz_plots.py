"""Figures: intervals, heatmaps, bars, the road view, the animation and the reward decomposition."""

from __future__ import annotations

import gymnasium as gym
import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

import mixedtraffic  # noqa: E402
from mixedtraffic.evaluation.records import Rollout  # noqa: E402
from mixedtraffic.evaluation.rollout import run_rollout  # noqa: E402
from mixedtraffic.policies import Yielding  # noqa: E402
from mixedtraffic.viz import plots  # noqa: E402

SMALL = {"behaviour": "aggressive", "duration": 4, "humans_count": 10, "controlled_vehicles": 2}


@pytest.fixture(scope="module")
def rollout() -> Rollout:
    env = gym.make(mixedtraffic.SCENARIO_IDS["merge"], config=SMALL)
    return run_rollout(env, Yielding(), seed=0)


def teardown_function() -> None:
    plt.close("all")


def test_tables_take_their_intervals_from_the_evaluation_module() -> None:
    """One home for the interval statistics: the comparison tables use evaluation.metrics' own."""
    from mixedtraffic.evaluation.metrics import mean_interval, wilson_interval
    from mixedtraffic.viz.compare import mean_table, share_table

    assert not hasattr(plots, "wilson_interval") and not hasattr(plots, "mean_interval")
    rows = [
        {"behaviour": "b", "policy": "p", "crash": i < 3, "distance_m": float(i)} for i in range(10)
    ]
    share = share_table(rows, "crash")["b"]["p"]
    assert share == wilson_interval(3, 10).interval() and share[0] == 30.0  # in %
    assert 0 < share[1] < 30 < share[2] < 100
    mean = mean_table(rows)["b"]["p"]
    assert mean == mean_interval([float(i) for i in range(10)]).interval() and mean[0] == 4.5


def test_heatmap_log_scale_and_shape_check() -> None:
    fig = plots.heatmap([[1, 10], [100, 0]], ["a", "b"], ["c", "d"], log=True)
    image = fig.axes[0].images[0]
    assert isinstance(image.norm, LogNorm) and image.norm.vmin == 1 and image.norm.vmax == 100
    assert [t.get_text() for t in fig.axes[0].texts] == ["1", "10", "1e+02", "0"]
    with pytest.raises(ValueError, match="shape"):
        plots.heatmap(np.zeros((2, 3)), ["a", "b"], ["c", "d"])


def test_adaptation_matrix_and_sensitivity_grid_axes() -> None:
    pairs = ["merge/mixed", "merge/aggressive", "exit/mixed"]
    fig = plots.adaptation_matrix(np.eye(3), pairs)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "trained in" and ax.get_xlabel() == "tested in"
    assert [t.get_text() for t in ax.get_yticklabels()] == pairs
    fig = plots.sensitivity_grid(np.arange(6).reshape(2, 3) + 1.0, [0, 0.5, 1], [0, 1], log=True)
    ax = fig.axes[0]
    assert ax.get_ylim()[0] < ax.get_ylim()[1]  # longitudinal level grows upward
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0", "0.5", "1"]


def test_metric_bars_draw_one_bar_per_cell_with_its_interval() -> None:
    table = {
        "aggressive": {"yielding": (10.0, 2.0, 30.0), "blocking": (60.0, 40.0, 80.0)},
        "conservative": {"yielding": 0.0, "blocking": (20.0, 5.0, 45.0)},
    }
    fig = plots.metric_bars(table, ylabel="mission failed [%]")
    ax = fig.axes[0]
    bars = [p for p in ax.patches if isinstance(p, Rectangle)]
    assert sorted(b.get_height() for b in bars) == [0.0, 10.0, 20.0, 60.0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["aggressive", "conservative"]


def test_learning_curves_smoothing_adds_a_faint_raw_line() -> None:
    x = np.arange(50)
    fig = plots.learning_curves({"social": (x, np.sin(x)), "egoistic": (x, np.cos(x))}, smooth=5)
    lines = fig.axes[0].lines
    assert len(lines) == 4 and len(lines[1].get_xdata()) == 46


def test_plot_frame_draws_every_vehicle_and_the_obstacle(rollout: Rollout) -> None:
    fig = plots.plot_frame(rollout, index=0)
    patches = fig.axes[0].patches
    assert len(patches) == len(rollout.ids) + len(rollout.obstacles)
    av = patches[len(rollout.obstacles) + int(rollout.agents[0])]
    assert np.allclose(av.get_facecolor()[:3], np.array([50, 200, 0]) / 255)
    assert "mission pending" in fig.axes[0].get_title()


def test_animation_has_one_frame_per_kept_simulation_frame(rollout: Rollout) -> None:
    assert len(rollout.frames) == 1 + 15 * 4
    animation = plots.animate_rollout(rollout, every=10)
    html = plots.animation_html(animation)
    assert html.count("data:image/png;base64") == 7  # frames 0, 10, ..., 60
    assert "<script" in html


def _frames(html: str) -> list[np.ndarray]:
    import base64
    import io
    import re

    from PIL import Image

    return [
        np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB"), float)
        for data in re.findall(r'data:image/png;base64,([^"]+)"', html)
    ]


def test_the_animation_redraws_what_moves_as_matplotlib_draws_the_whole_figure(
    rollout: Rollout,
) -> None:
    ours = _frames(plots.animation_html(plots.animate_rollout(rollout, every=10)))
    reference = _frames(plots.animate_rollout(rollout, every=10).to_jshtml(default_mode="once"))
    assert len(ours) == len(reference) == 7
    assert np.abs(ours[0] - ours[-1]).mean() > 1  # the frames move
    for mine, theirs in zip(ours, reference, strict=True):
        assert mine.shape == theirs.shape
        assert (np.abs(mine - theirs).max(axis=2) > 40).mean() < 1e-3  # the same picture


def test_reward_decomposition_shows_every_term(rollout: Rollout) -> None:
    fig = plots.reward_decomposition(rollout, agent=1)
    left, right = fig.axes[:2]
    terms = list(rollout.term_series(1))
    assert {"ego/speed", "social/sympathy", "svo"} <= set(terms)
    assert len(left.lines) == len(terms)
    assert [t.get_text() for t in right.get_yticklabels()] == terms


def test_safety_scores_plot_caps_inf_at_the_horizon(rollout: Rollout) -> None:
    fig = plots.safety_scores(rollout, agent=0)
    values = np.concatenate([line.get_ydata() for line in fig.axes[0].lines[:5]])
    assert np.all(np.isfinite(values)) and values.max() <= 3.0


def test_velocity_map_channel_view() -> None:
    from mixedtraffic.observations.velocity_map import VelocityMap

    env = gym.make(
        mixedtraffic.SCENARIO_IDS["merge"],
        config={**SMALL, "observation": {"type": "velocity_map"}},
    )
    observations, _ = env.reset(seed=0)
    model = VelocityMap()
    fig = plots.velocity_map_channels(model, observations[0])
    assert [ax.get_title() for ax in fig.axes] == ["av", "hv", "mission", "ego", "road"]
