"""Matplotlib figures for the notebooks: the road, a rollout's animation and reward terms, and
the figures of the experiments (learning curves, metric bars with confidence intervals,
heatmaps of the adaptation matrix and of the 2D sensitivity grid, the VelocityMap channels).

Every function returns the matplotlib ``Figure`` (or ``FuncAnimation``) it drew; pass ``ax``
to draw into an existing axes instead. Road views keep the road frame of highway-env: x along
the highway [m], y to the right [m] (lane 0 on top); the lateral scale is exaggerated
(``aspect``) so that a 250 m window stays readable.

Confidence intervals: a share (crash %, mission failure %) uses the Wilson score interval,
``(p + z²/2n ± z sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)``; a mean uses the normal
approximation ``mean ± z s / sqrt(n)``; z = 1.96 for 95 %.
"""

from __future__ import annotations

import base64
import io
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, HTMLWriter
from matplotlib.axes import Axes
from matplotlib.colors import LogNorm, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

from mixedtraffic.actions import ACTIONS
from mixedtraffic.evaluation.records import CLASS_COLOURS, Rollout

__all__ = [
    "adaptation_matrix",
    "animate_rollout",
    "animation_html",
    "heatmap",
    "learning_curves",
    "metric_bars",
    "plot_frame",
    "reward_decomposition",
    "safety_scores",
    "sensitivity_grid",
    "velocity_map_channels",
]

Interval = tuple[float, float, float]
"""(estimate, low, high): ``Estimate.interval()`` of :mod:`mixedtraffic.evaluation.metrics`, the one
home of the interval statistics."""


def _axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure, Axes]:
    if ax is not None:
        return ax.figure, ax  # type: ignore[return-value]
    fig, new_ax = plt.subplots(figsize=figsize)
    return fig, new_ax


# ---------------------------------------------------------------------- road and rollout


def _window(
    rollout: Rollout, index: int, follow: str, span: tuple[float, float]
) -> tuple[float, float]:
    position = rollout.frames[index].position
    if follow == "mission" and "mission" in rollout.ids:
        x = position[rollout.ids.index("mission"), 0]
    else:
        x = float(position[rollout.agents, 0].mean())
    return x + span[0], x + span[1]


def _draw_road(ax: Axes, rollout: Rollout) -> None:
    road = rollout.road
    if road is not None:
        for line, width in zip(road.centrelines, road.widths, strict=True):
            tangent = np.gradient(line, axis=0)
            tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
            normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
            for side in (-0.5, 0.5):
                edge = line + side * width * normal
                ax.plot(edge[:, 0], edge[:, 1], color="0.6", lw=0.8, zorder=1)
    for x, y, length, width in rollout.obstacles:
        ax.add_patch(
            Rectangle((x - length / 2, y - width / 2), length, width, color="0.35", zorder=2)
        )


def _road_axes(ax: Axes, rollout: Rollout, aspect: float) -> None:
    lane_width = rollout.road.lane_width if rollout.road else 4.0
    lanes = rollout.road.lanes_count if rollout.road else 1
    # the highway, its ramp lane and some ramp beyond; lane 0 on top
    ax.set_ylim((lanes + 2.5) * lane_width, -lane_width)
    ax.set_aspect(aspect)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _vehicle_patches(ax: Axes, rollout: Rollout, aspect: float = 1.0) -> list[Rectangle]:
    """One rectangle per vehicle, its width drawn at the x scale (``width / aspect`` in y units), so
    that a car looks like a car on a laterally stretched road."""
    patches = []
    for length, width, colour in zip(
        rollout.length, rollout.width, rollout.colours / 255, strict=True
    ):
        patch = Rectangle(
            (0, 0), length, width / aspect, facecolor=colour, edgecolor="black", lw=0.5, zorder=3
        )
        ax.add_patch(patch)
        patches.append(patch)
    return patches


CLASS_LABELS = {
    "av": "AV",
    "mission": "mission HV",
    "aggressive": "aggressive HV",
    "paper_aggressive": "aggressive HV (paper)",
    "moderate": "moderate HV",
    "conservative": "conservative HV",
    "other": "other HV",
}
"""Legend text of each vehicle class."""


def _rgb(colour: tuple[int, int, int]) -> tuple[float, float, float]:
    return colour[0] / 255, colour[1] / 255, colour[2] / 255


def _legend(ax: Axes, rollout: Rollout) -> None:
    """A colour legend of the vehicle classes on the road, beside the axes."""
    from matplotlib.patches import Patch

    present = [c for c in CLASS_COLOURS if c in rollout.classes]
    handles = [
        Patch(
            facecolor=_rgb(CLASS_COLOURS[c]),
            edgecolor="black",
            lw=0.5,
            label=CLASS_LABELS.get(c, c),
        )
        for c in present
    ]
    handles.append(Patch(facecolor="white", edgecolor="red", lw=2.0, label="crashed"))
    ax.legend(
        handles=handles, fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False
    )


def _update(patches: list[Rectangle], rollout: Rollout, index: int) -> None:
    frame = rollout.frames[index]
    for k, patch in enumerate(patches):
        patch.set_xy(
            (
                frame.position[k, 0] - rollout.length[k] / 2,
                frame.position[k, 1] - patch.get_height() / 2,
            )
        )
        patch.set_edgecolor("black" if not frame.crashed[k] else "red")
        patch.set_linewidth(0.5 if not frame.crashed[k] else 2.0)


def _caption(rollout: Rollout, index: int) -> str:
    frame = rollout.frames[index]
    status = "pending"
    for record in rollout.steps:
        if record.mission["step"] is not None and record.mission["time"] <= frame.time + 1e-9:
            status = record.mission["status"]
            break
    crashed = int(frame.crashed.sum())
    return (
        f"{rollout.scenario}, seed {rollout.seed}: t = {frame.time:4.1f} s, mission {status}, "
        f"{crashed} crashed"
    )


def plot_frame(
    rollout: Rollout,
    index: int = -1,
    ax: Axes | None = None,
    follow: str = "mission",
    span: tuple[float, float] = (-120.0, 130.0),
    aspect: float = 2.0,
) -> Figure:
    """The road and every vehicle at one recorded frame (crashed vehicles outlined in red).

    :param rollout: a recorded rollout
    :param index: frame index (-1: the last)
    :param follow: centre the window on the "mission" vehicle or on the "agents"
    :param span: window around that centre [m]
    :param aspect: lateral exaggeration (a y metre drawn this many times an x metre; the
        vehicles keep their shape)
    """
    fig, ax = _axes(ax, (11, 2.6))
    _draw_road(ax, rollout)
    patches = _vehicle_patches(ax, rollout, aspect)
    index = index % len(rollout.frames)
    _update(patches, rollout, index)
    ax.set_xlim(*_window(rollout, index, follow, span))
    _road_axes(ax, rollout, aspect)
    ax.set_title(_caption(rollout, index), fontsize=9)
    _legend(ax, rollout)
    fig.tight_layout()
    return fig


def animate_rollout(
    rollout: Rollout,
    every: int = 5,
    follow: str = "mission",
    span: tuple[float, float] = (-120.0, 130.0),
    aspect: float = 2.0,
    speed_up: float = 2.0,
    dpi: float = 60.0,
) -> FuncAnimation:
    """A matplotlib animation of a rollout, the window following a vehicle.

    Render it with :func:`animation_html` (``to_jshtml``, no ffmpeg needed).

    :param rollout: a recorded rollout (``substeps=True`` gives smooth motion)
    :param every: keep one frame in ``every``
    :param follow: "mission" or "agents"
    :param span: window around the followed vehicle [m]
    :param aspect: lateral exaggeration
    :param speed_up: playback speed relative to real time
    :param dpi: resolution of the frames (the HTML grows with its square)
    """
    fig, ax = plt.subplots(figsize=(11, 2.6), dpi=dpi)
    _draw_road(ax, rollout)
    patches = _vehicle_patches(ax, rollout, aspect)
    _road_axes(ax, rollout, aspect)
    _legend(ax, rollout)
    indices = list(range(0, len(rollout.frames), max(1, every)))
    if indices[-1] != len(rollout.frames) - 1:
        indices.append(len(rollout.frames) - 1)
    title = ax.set_title("", fontsize=9)
    fig.tight_layout()

    def draw(index: int) -> list[Any]:
        _update(patches, rollout, index)
        ax.set_xlim(*_window(rollout, index, follow, span))
        title.set_text(_caption(rollout, index))
        return [*patches, title]

    times = [rollout.frames[i].time for i in indices]
    interval = 1000 * float(np.median(np.diff(times))) / speed_up if len(times) > 1 else 200.0
    animation = FuncAnimation(fig, draw, frames=indices, interval=interval, blit=False)
    plt.close(fig)  # shown through its HTML, not as a static figure
    return animation


class _WindowHTMLWriter(HTMLWriter):
    """matplotlib's HTML writer for :func:`animate_rollout`, redrawing only what moves.

    The window follows a vehicle, so a frame changes the axes' contents, the x axis and the
    title; the legend, the y axis and the frame around them are drawn once and restored
    (matplotlib's blitting), and the pixels are PNG-encoded as they are. The same player and
    the same frames as ``to_jshtml``, with less drawing per frame.
    """

    # set by HTMLWriter (not in matplotlib's type stubs)
    _saved_frames: list[str]
    _total_bytes: int
    _bytes_limit: float

    def setup(
        self, fig: Figure, outfile: Any, dpi: float | None = None, frame_dir: Any = None
    ) -> None:
        super().setup(fig, outfile, dpi, frame_dir)
        self._background: Any = None
        self._moving: list[Any] = []

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from PIL import Image

        canvas = self.fig.canvas
        if not isinstance(canvas, FigureCanvasAgg):  # a closed figure keeps a bare canvas
            canvas = FigureCanvasAgg(self.fig)
        if self._background is None:
            for ax in self.fig.axes:
                self._moving += [*ax.lines, *ax.patches, *ax.collections, *ax.texts]
                self._moving += [ax.xaxis, ax.title]
            self._moving.sort(key=lambda artist: artist.get_zorder())
            for artist in self._moving:
                artist.set_animated(True)  # left out of the background
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        canvas.restore_region(self._background)
        for artist in self._moving:
            self.fig.draw_artist(artist)
        width, height = canvas.get_width_height(physical=True)
        image = Image.frombuffer("RGBA", (width, height), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        buffer = io.BytesIO()
        image.convert("RGB").save(buffer, format="png", compress_level=1)
        data = base64.encodebytes(buffer.getvalue()).decode("ascii")
        self._total_bytes += len(data)
        if self._total_bytes >= self._bytes_limit:
            raise ValueError(
                f"the animation's frames exceed matplotlib's animation.embed_limit "
                f"({self._bytes_limit / 2**20:.0f} MB): keep fewer frames (every) or a lower dpi"
            )
        self._saved_frames.append(data)

    def finish(self) -> None:
        for artist in self._moving:
            artist.set_animated(False)
        super().finish()


def animation_html(animation: FuncAnimation) -> str:
    """An :func:`animate_rollout` animation as self-contained HTML/JavaScript: matplotlib's
    ``to_jshtml`` player (no ffmpeg needed), each frame redrawing only what moves."""
    fps = 1000 / animation._interval  # type: ignore[attr-defined]
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder, "animation.html")
        writer = _WindowHTMLWriter(fps=fps, embed_frames=True, default_mode="once")
        animation.save(str(path), writer=writer, dpi=animation._fig.dpi)  # type: ignore[attr-defined]
        return path.read_text()


_PLAIN = FuncFormatter(lambda value, _: f"{value:g}")  # "20", not "2×10¹", on log and symlog axes


def reward_decomposition(rollout: Rollout, agent: int = 0) -> Figure:
    """Left: one AV's reward terms over the episode. Right: each term summed over the episode,
    averaged over the AVs.

    Terms are the keys of ``info["reward_terms"]`` (``ego/<term>``, ``social/<term>``,
    ``ego``, ``social``, ``svo``; see :meth:`mixedtraffic.rewards.SVOReward.decompose`).
    """
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 3.6), width_ratios=[3, 2])
    series = rollout.term_series(agent)
    time = np.array([r.time + rollout.policy_period for r in rollout.steps])
    palette = [plt.get_cmap("tab20")(k) for k in range(20)]  # distinct colours, one per term
    for k, (name, values) in enumerate(series.items()):
        style = "-" if name.startswith("ego") else "--" if name.startswith("social") else ":"
        colour = "black" if name == "svo" else palette[k % len(palette)]
        left.plot(time, values, style, color=colour, label=name, lw=2.0 if name == "svo" else 1.2)
    left.set_xlabel("t [s]")
    left.set_ylabel("reward")
    magnitudes = np.abs(np.concatenate([v for v in series.values()])) if series else np.zeros(1)
    magnitudes = magnitudes[np.isfinite(magnitudes) & (magnitudes > 0)]
    if magnitudes.size and magnitudes.max() > 10 * np.percentile(magnitudes, 90):
        # a large, rare term (the mission bonus) would flatten the others on a linear axis
        typical = float(np.percentile(magnitudes, 90))
        left.set_yscale("symlog", linthresh=typical)
        left.yaxis.set_major_formatter(_PLAIN)
        left.set_ylabel(f"reward (linear within ±{typical:.2g}, log beyond)")
    left.set_title(f"{rollout.agent_ids[agent]}: reward terms per step", fontsize=9)
    left.legend(fontsize=7, ncol=2, loc="center left", bbox_to_anchor=(1.0, 0.5), frameon=False)
    names = list(series)
    totals = np.array(
        [
            [
                np.nansum(rollout.term_series(i)[n]) if n in rollout.term_series(i) else 0.0
                for n in names
            ]
            for i in range(len(rollout.agents))
        ]
    )
    mean = totals.mean(axis=0) if totals.size else np.zeros(len(names))
    colours = [
        "C0" if n.startswith("ego") else "C1" if n.startswith("social") else "C2" for n in names
    ]
    right.barh(names, mean, color=colours)
    right.axvline(0, color="black", lw=0.5)
    if mean.size and np.nanmax(np.abs(mean)) > 10 * max(np.nanmedian(np.abs(mean)), 1e-9):
        right.set_xscale("symlog", linthresh=1.0)  # one term dwarfs the others
        right.xaxis.set_major_formatter(_PLAIN)
        right.set_xlabel("episode sum, mean over AVs (log beyond ±1)")
    right.invert_yaxis()
    if right.get_xscale() == "linear":
        right.set_xlabel("episode sum (mean over AVs)")
    right.set_title("decomposition of the return", fontsize=9)
    fig.tight_layout()
    return fig


def safety_scores(
    rollout: Rollout, agent: int = 0, ax: Axes | None = None, cap: float | None = None
) -> Figure:
    """One AV's TTC safety score per meta-action over the episode, with the mask's threshold.

    Scores above ``cap`` (default: the mask's horizon), inf included, are drawn at ``cap``;
    scores below 0 are predicted overlaps (the sooner, the lower), drawn below the grey 0 line.
    """
    fig, ax = _axes(ax, (8, 3))
    records = [r for r in rollout.steps if r.safety_scores is not None]
    top = cap or rollout.safety_horizon or 10.0
    time = np.array([r.time for r in records])
    scores = np.array(
        [np.minimum(r.safety_scores[agent], top) for r in records if r.safety_scores is not None]
    )
    for a, name in enumerate(ACTIONS):
        if scores.size:
            ax.plot(time, scores[:, a], marker=".", label=name)
    if rollout.safety_threshold is not None:
        ax.axhline(rollout.safety_threshold, color="red", ls="--", lw=1, label="threshold")
    for record in rollout.steps:
        for intervention in record.interventions:
            if intervention.agent == agent:
                ax.axvline(record.time, color="0.7", lw=3, alpha=0.5, zorder=0)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("TTC score [s]")
    lowest = float(scores.min()) if scores.size else 0.0
    ax.set_ylim(min(-0.2, lowest - 0.2), top + 0.5)
    ax.set_title(
        f"{rollout.agent_ids[agent]}: safety score per action (grey: mask intervened)", fontsize=9
    )
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------- experiments


def learning_curves(
    curves: Mapping[str, tuple[Sequence[float], Sequence[float]]],
    ax: Axes | None = None,
    smooth: int = 1,
    xlabel: str = "episode",
    ylabel: str = "return",
) -> Figure:
    """Learning curves, one line per label; ``smooth`` > 1 adds a moving average over the
    raw values (drawn faint).

    :param curves: ``{label: (x, y)}``
    """
    fig, ax = _axes(ax, (7, 3.5))
    for k, (label, (x, y)) in enumerate(curves.items()):
        xs, ys = np.asarray(x, float), np.asarray(y, float)
        colour = f"C{k % 10}"
        if smooth > 1 and ys.size >= smooth:
            ax.plot(xs, ys, color=colour, alpha=0.25, lw=0.8)
            kernel = np.ones(smooth) / smooth
            ax.plot(
                xs[smooth - 1 :], np.convolve(ys, kernel, mode="valid"), color=colour, label=label
            )
        else:
            ax.plot(xs, ys, color=colour, label=label)
    if all(
        np.allclose(np.asarray(y, float), np.round(np.asarray(y, float)))
        for _, y in curves.values()
    ):
        # counts and indices: no fractional ticks
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def metric_bars(
    table: Mapping[str, Mapping[str, Interval | float]],
    ax: Axes | None = None,
    ylabel: str = "",
    title: str = "",
) -> Figure:
    """Grouped bars with confidence intervals.

    :param table: ``{group: {series: (estimate, low, high)}}`` (a bare number has no interval);
        for instance ``{"aggressive": {"yielding": (0.1, 0.02, 0.4), "blocking": ...}, ...}``
    """
    fig, ax = _axes(ax, (7, 3.5))
    groups = list(table)
    series: list[str] = []
    for row in table.values():
        series += [s for s in row if s not in series]
    width = 0.8 / max(1, len(series))
    x = np.arange(len(groups))
    for k, name in enumerate(series):
        cells = [table[g].get(name, np.nan) for g in groups]
        values = np.array([c[0] if isinstance(c, tuple) else c for c in cells], dtype=float)
        low = np.array([c[0] - c[1] if isinstance(c, tuple) else 0.0 for c in cells], dtype=float)
        high = np.array([c[2] - c[0] if isinstance(c, tuple) else 0.0 for c in cells], dtype=float)
        ax.bar(
            x + (k - (len(series) - 1) / 2) * width,
            values,
            width,
            yerr=[low, high],
            capsize=3,
            label=name,
        )
    ax.set_xticks(x, groups)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))  # off the bars
    fig.tight_layout()
    return fig


def heatmap(
    matrix: np.ndarray | Sequence[Sequence[float]],
    row_labels: Sequence[str],
    column_labels: Sequence[str],
    ax: Axes | None = None,
    log: bool = False,
    cmap: str = "viridis",
    annotate: bool = True,
    fmt: str = "{:.2g}",
    colorbar_label: str = "",
    xlabel: str = "",
    ylabel: str = "",
) -> Figure:
    """A labelled heatmap (rows top to bottom), optionally on a log colour scale.

    :param log: logarithmic colour scale (values must be positive; others are drawn blank)
    :param annotate: write each cell's value in it
    """
    values = np.asarray(matrix, dtype=float)
    if values.shape != (len(row_labels), len(column_labels)):
        raise ValueError(
            f"matrix has shape {values.shape}, expected ({len(row_labels)}, {len(column_labels)}) "
            "from the labels"
        )
    fig, ax = _axes(ax, (1.0 + 0.8 * len(column_labels), 0.8 + 0.6 * len(row_labels)))
    shown = np.where(values > 0, values, np.nan) if log else values
    finite = shown[np.isfinite(shown)]
    norm = (
        LogNorm(vmin=finite.min(), vmax=finite.max())
        if log and finite.size
        else Normalize(
            vmin=finite.min() if finite.size else 0, vmax=finite.max() if finite.size else 1
        )
    )
    image = ax.imshow(shown, cmap=cmap, norm=norm, aspect="auto")
    ax.set_xticks(range(len(column_labels)), column_labels, rotation=45, ha="right")
    ax.set_yticks(range(len(row_labels)), row_labels)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    bar = fig.colorbar(image, ax=ax, label=colorbar_label)
    if log:  # plain numbers on a log scale ("20", not "2×10¹")
        bar.ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        bar.ax.yaxis.set_major_formatter(_PLAIN)
        bar.ax.yaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    if annotate:
        for (r, c), value in np.ndenumerate(values):
            if np.isfinite(value):
                level = norm(shown[r, c]) if np.isfinite(shown[r, c]) else 0.0
                ax.text(c, r, fmt.format(value), ha="center", va="center", fontsize=7,
                        color="white" if level < 0.5 else "black")  # fmt: skip
    return fig


def adaptation_matrix(
    matrix: np.ndarray | Sequence[Sequence[float]],
    pairs: Sequence[str],
    metric: str = "A_error [%]",
    ax: Axes | None = None,
    log: bool = False,
) -> Figure:
    """The domain-adaptation matrix (paper §9, H2): rows = training pair, columns = test pair.

    :param pairs: labels of the (scenario, behaviour) pairs, e.g. "merge/mixed"
    """
    fig = heatmap(
        matrix,
        pairs,
        pairs,
        ax=ax,
        log=log,
        colorbar_label=metric,
        xlabel="tested in",
        ylabel="trained in",
    )
    fig.axes[0].set_title(metric, fontsize=10)
    return fig


def sensitivity_grid(
    values: np.ndarray | Sequence[Sequence[float]],
    lateral: Sequence[float],
    longitudinal: Sequence[float],
    metric: str = "PG_safety",
    ax: Axes | None = None,
    log: bool = False,
) -> Figure:
    """The 2D sensitivity grid (paper §9, H1): rows = longitudinal level, columns = lateral level.

    :param values: (len(longitudinal), len(lateral)) metric values
    """
    fig = heatmap(
        values,
        [f"{v:g}" for v in longitudinal],
        [f"{v:g}" for v in lateral],
        ax=ax,
        log=log,
        colorbar_label=metric,
        xlabel="lateral aggressiveness",
        ylabel="longitudinal aggressiveness",
    )
    fig.axes[0].invert_yaxis()  # aggressiveness grows upward
    return fig


def velocity_map_channels(model: Any, observation: np.ndarray, frame: int = -1) -> Figure:
    """One AV's VelocityMap observation, one titled panel per channel (paper §4).

    :param model: the :class:`~mixedtraffic.observations.velocity_map.VelocityMap` that made it
    :param observation: one agent's observation (C, T, H, W)
    :param frame: history index (-1: the current frame)
    """
    figure: Figure = model.plot(observation, frame=frame)
    return figure
