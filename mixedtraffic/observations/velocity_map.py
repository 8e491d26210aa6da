"""The VelocityMap observation, paper §4: a stack of ego-centred top-down images per AV.

Each AV gets a multi-channel image of its surroundings, in a frame that moves with it and stays
aligned with the road (x forward along the highway, y to the right, not rotated with the ego's
heading). The channels are::

    0 "av"         other AVs and the ego itself
    1 "hv"         human-driven vehicles (the mission vehicle excluded)
    2 "mission"    the mission vehicle
    3 "ego"        attention map: 1 on the ego's footprint
    4 "road"       1 on drivable road (within half a lane width of a lane centreline)

A vehicle is drawn with its footprint: every pixel whose centre lies inside its length x width
rectangle. In channels 0-2 its pixels carry its speed relative to the ego along the road,
``dv = vx_k - vx_ego`` [m/s], through a signed, clipped speed map ``s(dv)`` in [-1, 1]::

    log (default): s(dv) = sign(dv) * min(1, log(1 + |dv| / v_s) / log(1 + v_clip / v_s))
    linear:        s(dv) = clip(dv / v_clip, -1, 1)

Both are odd and monotonic, so approaching and receding vehicles differ in sign. The pixel value
is ``occupied + speed_gain * s(dv)`` (defaults 1 and 0.5, so vehicle pixels lie in [0.5, 1.5]
and empty pixels are 0): a vehicle moving at the ego's speed stays visible. Set ``occupied=0``
and ``speed_gain=1`` for the bare signed map (then such a vehicle is invisible). Where
footprints overlap (a crash), a pixel holds the mean of the overlapping values.

The last ``history`` frames are stacked in time. One agent's observation has the layout
``(C, T, H, W) = (5, history, rows, columns)``, float32, which is what ``torch.nn.Conv3d``
reads (channels, depth = time, height, width). Time runs oldest to newest (index ``T - 1`` is
the current frame); rows run from the left (``dy = -lateral``) to the right (``dy = +lateral``);
columns from behind (``dx = -behind``) to ahead (``dx = +ahead``). ``reset`` clears the history;
each ``observe`` pushes one frame.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from mixedtraffic.scene import AV, HV, MISSION, RoadLayout, Scene
from mixedtraffic.validation import is_finite_number

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "CHANNELS",
    "SPEED_MAPS",
    "VelocityMap",
    "linear_speed_map",
    "signed_log_speed_map",
]

CHANNELS = ("av", "hv", "mission", "ego", "road")
SPEED_MAPS = ("log", "linear")
_VEHICLE_KINDS = (AV, HV, MISSION)  # channel c draws vehicles of kind _VEHICLE_KINDS[c]
_ROAD_OVERSAMPLE = 2  # the road is rasterised at resolution / 2 at reset, then sampled


def signed_log_speed_map(dv: np.ndarray | float, clip: float, scale: float = 1.0) -> np.ndarray:
    """Signed clipped log map of a relative speed, in [-1, 1].

    :param dv: relative speed(s) [m/s]
    :param clip: ``|dv|`` at which the map saturates at +-1 [m/s]
    :param scale: speed below which the map is nearly linear [m/s]
    """
    dv = np.asarray(dv, dtype=float)
    magnitude = np.log1p(np.abs(dv) / scale) / math.log1p(clip / scale)
    return np.sign(dv) * np.minimum(magnitude, 1.0)


def linear_speed_map(dv: np.ndarray | float, clip: float) -> np.ndarray:
    """Linear clipped map of a relative speed, in [-1, 1].

    :param dv: relative speed(s) [m/s]
    :param clip: ``|dv|`` at which the map saturates at +-1 [m/s]
    """
    return np.clip(np.asarray(dv, dtype=float) / clip, -1.0, 1.0)


MAX_PIXELS = 250_000  # rows x columns of one channel: memory grows with it
MAX_HISTORY = 64  # frames


def _positive(name: str, value: Any, allow_zero: bool = False) -> None:
    if not is_finite_number(value) or value < 0 or (value == 0 and not allow_zero):
        allowed = "a number >= 0" if allow_zero else "a positive number"
        raise ValueError(f"{name}={value!r} must be {allowed}")


@dataclass
class VelocityMap:
    """Ego-centred multi-channel image per AV with a history stack (see the module docstring).

    :param ahead: extent in front of the ego [m]
    :param behind: extent behind the ego [m]
    :param lateral: extent to each side of the ego [m]
    :param resolution: pixel size [m/px], the same along both axes
    :param history: number of stacked frames T
    :param speed_map: "log" (signed clipped log) or "linear"
    :param speed_clip: relative speed at which the map saturates [m/s]
    :param speed_log_scale: speed scale v_s of the log map [m/s]
    :param occupied: pixel value of a vehicle at the ego's speed
    :param speed_gain: pixel change per unit of the speed map
    :param history_fill: "zeros" (an episode starts from empty past frames) or "repeat" (the
        first frame fills the whole stack)
    """

    ahead: float = 60.0  # [m]
    behind: float = 30.0  # [m]
    lateral: float = 14.0  # [m] each side
    resolution: float = 1.0  # [m/px]
    history: int = 4  # frames
    speed_map: str = "log"
    speed_clip: float = 20.0  # [m/s]
    speed_log_scale: float = 1.0  # [m/s]
    occupied: float = 1.0
    speed_gain: float = 0.5
    history_fill: str = "zeros"

    def __post_init__(self) -> None:
        for key in ("ahead", "behind"):
            _positive(key, getattr(self, key), allow_zero=True)
        for key in ("lateral", "resolution", "speed_clip", "speed_log_scale", "speed_gain"):
            _positive(key, getattr(self, key))
        _positive("occupied", self.occupied, allow_zero=True)
        if self.ahead + self.behind <= 0:
            raise ValueError(f"ahead={self.ahead!r} + behind={self.behind!r} must be positive")
        if isinstance(self.history, bool) or not isinstance(self.history, int) or self.history < 1:
            raise ValueError(f"history={self.history!r} must be an integer >= 1")
        if self.speed_map not in SPEED_MAPS:
            raise ValueError(f"speed_map={self.speed_map!r} is unknown; choose one of {SPEED_MAPS}")
        if self.history_fill not in ("zeros", "repeat"):
            raise ValueError(f"history_fill={self.history_fill!r} must be 'zeros' or 'repeat'")
        if 0 < self.occupied <= self.speed_gain:
            raise ValueError(
                f"occupied={self.occupied!r} must be 0 or exceed speed_gain={self.speed_gain!r}, "
                "otherwise a fast-approaching vehicle would look like empty road"
            )
        if self.history > MAX_HISTORY:
            raise ValueError(f"history={self.history!r} must be at most {MAX_HISTORY} frames")
        res = self.resolution
        self.columns = max(1, round((self.ahead + self.behind) / res))
        self.rows = max(1, round(2 * self.lateral / res))
        if self.rows * self.columns > MAX_PIXELS:
            raise ValueError(
                f"resolution={res!r} gives {self.rows} x {self.columns} pixels per channel for an "
                "extent of "
                f"{self.ahead + self.behind:g} x {2 * self.lateral:g} m; at most {MAX_PIXELS:,} "
                "are allowed (a replay buffer holds 16,000 maps)"
            )
        # pixel centres in the ego frame [m]
        self._dx = -self.behind + (np.arange(self.columns) + 0.5) * res
        self._dy = -self.lateral + (np.arange(self.rows) + 0.5) * res
        self._history: np.ndarray | None = None
        self._fresh = True
        self._last_scene: Scene | None = None
        self._last_output: np.ndarray | None = None
        self._road: RoadLayout | None = None
        self._road_raster = np.zeros((0, 0), dtype=np.float32)
        self._road_origin = (0.0, 0.0)

    # ------------------------------------------------------------------ interface

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """One agent's observation shape (C, T, H, W)."""
        return (len(CHANNELS), self.history, self.rows, self.columns)

    def space(self) -> spaces.Box:
        low = min(0.0, self.occupied - self.speed_gain)
        high = max(1.0, self.occupied + self.speed_gain)
        return spaces.Box(low=low, high=high, shape=self.shape, dtype=np.float32)

    def encode_speed(self, dv: np.ndarray | float) -> np.ndarray:
        """The configured speed map s(dv) in [-1, 1] of relative speeds ``dv`` [m/s]."""
        if self.speed_map == "log":
            return signed_log_speed_map(dv, self.speed_clip, self.speed_log_scale)
        return linear_speed_map(dv, self.speed_clip)

    def reset(self, scene: Scene) -> None:
        """Start an episode: clear the history and rasterise the road once."""
        self._history = np.zeros((scene.agents.size, *self.shape), dtype=np.float32)
        self._fresh = True
        self._last_scene = self._last_output = None
        self._ensure_road(scene.road)

    def observe(self, scene: Scene) -> np.ndarray:
        """Push the current frame and return the stacks of all AVs, shape (N, C, T, H, W).

        Calling it twice with the same scene object returns the same stacks without pushing.
        """
        if scene is self._last_scene and self._last_output is not None:
            return self._last_output.copy()
        if self._history is None:
            self.reset(scene)
        assert self._history is not None
        if scene.agents.size != self._history.shape[0]:
            raise ValueError(
                f"the scene has {scene.agents.size} AVs but the history was reset with "
                f"{self._history.shape[0]}; the AV count must stay fixed within an episode"
            )
        frame = self.frame(scene)
        if self._fresh and self.history_fill == "repeat":
            self._history[:] = frame[:, :, None]
        else:
            self._history[:, :, :-1] = self._history[:, :, 1:]
            self._history[:, :, -1] = frame
        self._fresh = False
        output = self._history.copy()
        self._last_scene, self._last_output = scene, output
        return output

    # ------------------------------------------------------------------ one frame

    def frame(self, scene: Scene) -> np.ndarray:
        """The current frame of every AV, shape (N, C, H, W), without touching the history."""
        agents = scene.agents
        n_agents = agents.size
        out = np.zeros((n_agents, len(CHANNELS), self.rows, self.columns), dtype=np.float32)
        if n_agents == 0:
            return out
        ego_pos = scene.position[agents]  # (N, 2)
        rel = scene.position[None, :, :] - ego_pos[:, None, :]  # (N, n, 2)
        half_len = 0.5 * scene.length[None, :, None]
        half_wid = 0.5 * scene.width[None, :, None]
        dx, dy = rel[..., 0:1], rel[..., 1:2]  # (N, n, 1)
        # footprint as separable masks: pixel centre inside [centre - half, centre + half)
        cols = ((self._dx >= dx - half_len) & (self._dx < dx + half_len)).astype(np.float32)
        rows = ((self._dy >= dy - half_wid) & (self._dy < dy + half_wid)).astype(np.float32)
        dv = scene.velocity[None, :, 0] - scene.velocity[agents, 0][:, None]  # (N, n)
        value = self.occupied + self.speed_gain * self.encode_speed(dv)
        kinds = np.stack([scene.kind == k for k in _VEHICLE_KINDS], axis=1)  # (n, 3)
        # (N, 3, H, n) @ (N, 1, n, W): each channel sums the footprints of its vehicles
        rows_t = rows.transpose(0, 2, 1)[:, None]  # (N, 1, H, n)
        weights = (value[:, :, None] * kinds[None]).transpose(0, 2, 1)[:, :, None, :]
        total = (rows_t * weights) @ cols[:, None]
        count = (rows_t * kinds.T[None, :, None, :]) @ cols[:, None]
        out[:, :3] = np.where(count > 1, total / np.maximum(count, 1), total)
        ego_index = np.arange(n_agents)
        out[:, 3] = rows[ego_index, agents][:, :, None] * cols[ego_index, agents][:, None, :]
        out[:, 4] = self._sample_road(scene.road, ego_pos)
        return out

    def _ensure_road(self, road: RoadLayout | None) -> None:
        if road is self._road:
            return
        if road is not None and self._road is not None and _same_road(road, self._road):
            self._road = road
            return
        self._road = road
        self._road_raster, self._road_origin = road_raster(road, self.resolution / _ROAD_OVERSAMPLE)

    def _sample_road(self, road: RoadLayout | None, ego_pos: np.ndarray) -> np.ndarray:
        self._ensure_road(road)
        raster = self._road_raster
        if raster.size == 0:
            return np.zeros((ego_pos.shape[0], self.rows, self.columns), dtype=np.float32)
        cell = self.resolution / _ROAD_OVERSAMPLE
        x0, y0 = self._road_origin
        ix = np.floor((ego_pos[:, 0:1] + self._dx - x0) / cell).astype(int)  # (N, W)
        iy = np.floor((ego_pos[:, 1:2] + self._dy - y0) / cell).astype(int)  # (N, H)
        in_x = (ix >= 0) & (ix < raster.shape[1])
        in_y = (iy >= 0) & (iy < raster.shape[0])
        ix, iy = np.clip(ix, 0, raster.shape[1] - 1), np.clip(iy, 0, raster.shape[0] - 1)
        sampled = raster[iy[:, :, None], ix[:, None, :]]
        return sampled * (in_y[:, :, None] & in_x[:, None, :])

    # ------------------------------------------------------------------ rendering

    def to_rgb(
        self,
        observation: np.ndarray,
        frames: int | list[int] | None = -1,
        scale: int = 4,
        vertical: bool = False,
    ) -> np.ndarray:
        """Render one agent's observation as an RGB image, channels side by side.

        Vehicle channels show the speed map in colour (blue: slower than the ego, grey: same
        speed, red: faster); the attention and road channels are grey levels. Each selected
        frame is one row (or column, if ``vertical``) of panels.

        :param observation: one agent's observation, shape (C, T, H, W)
        :param frames: time index, list of indices, or None for the whole history
        :param scale: pixels per map cell in the image
        :param vertical: stack the channels top to bottom instead of left to right
        :return: uint8 array (height, width, 3)
        """
        obs = np.asarray(observation)
        if obs.shape != self.shape:
            raise ValueError(f"observation shape {obs.shape} must be one agent's {self.shape}")
        picked = (
            range(obs.shape[1])
            if frames is None
            else [frames]
            if isinstance(frames, int)
            else frames
        )
        gap = (
            np.full((self.rows, 1, 3), 0.25)
            if not vertical
            else np.full((1, self.columns, 3), 0.25)
        )
        strips = []
        for t in picked:
            panels: list[np.ndarray] = []
            for c in range(len(CHANNELS)):
                panels += [self._colour(c, obs[c, t]), gap]
            strips.append(np.concatenate(panels[:-1], axis=0 if vertical else 1))
        sep = (
            np.full((strips[0].shape[0], 2, 3), 0.0)
            if vertical
            else np.full((2, strips[0].shape[1], 3), 0.0)
        )
        image = np.concatenate(
            [p for s in strips for p in (s, sep)][:-1], axis=1 if vertical else 0
        )
        image = np.repeat(np.repeat(image, scale, axis=0), scale, axis=1)
        return (np.clip(image, 0.0, 1.0) * 255).astype(np.uint8)

    def _colour(self, channel: int, values: np.ndarray) -> np.ndarray:
        rgb = np.ones((*values.shape, 3))
        if channel >= 3:  # attention (black) and road (light grey)
            depth = 1.0 if channel == 3 else 0.25
            return rgb * (1.0 - depth * np.clip(values, 0.0, 1.0))[..., None]
        occupied = values != 0
        s = np.clip((values - self.occupied) / self.speed_gain, -1.0, 1.0)
        slow, fast = np.array([0.15, 0.35, 0.85]), np.array([0.85, 0.15, 0.15])
        neutral = np.array([0.45, 0.45, 0.45])
        weight = np.abs(s)[..., None]
        colour = np.where(s[..., None] < 0, slow, fast) * weight + neutral * (1 - weight)
        rgb[occupied] = colour[occupied]
        return rgb

    def plot(self, observation: np.ndarray, frame: int = -1, vertical: bool = True) -> Figure:
        """A matplotlib figure of one frame, one titled panel per channel.

        :param observation: one agent's observation, shape (C, T, H, W)
        :param frame: time index (-1 is the current frame)
        :param vertical: panels top to bottom (the maps are wide) or left to right
        """
        import matplotlib.pyplot as plt

        n = len(CHANNELS)
        fig, axes = plt.subplots(
            n if vertical else 1,
            1 if vertical else n,
            figsize=(8, 1.2 * n) if vertical else (3 * n, 1.6),
            squeeze=False,
        )
        extent = (
            -self.behind,
            self.columns * self.resolution - self.behind,
            self.lateral,
            -self.lateral,
        )
        for c, ax in enumerate(axes.ravel()):
            ax.imshow(self._colour(c, np.asarray(observation)[c, frame]), extent=extent)
            ax.set_title(CHANNELS[c], fontsize=9)
            ax.set_ylabel("dy [m]", fontsize=8)
        axes.ravel()[-1].set_xlabel("dx [m]", fontsize=8)
        fig.tight_layout()
        return fig


def _same_road(a: RoadLayout, b: RoadLayout) -> bool:
    return (
        a.widths == b.widths
        and len(a.centrelines) == len(b.centrelines)
        and all(np.array_equal(p, q) for p, q in zip(a.centrelines, b.centrelines, strict=True))
    )


_RASTERS: OrderedDict[tuple[Any, ...], tuple[np.ndarray, tuple[float, float]]] = OrderedDict()
_RASTERS_KEPT = 8  # roads (and resolutions) whose raster is kept


def road_raster(road: RoadLayout | None, cell: float) -> tuple[np.ndarray, tuple[float, float]]:
    """:func:`_rasterise_road`, computed once per road geometry and cell size, then reused.

    The env builds a new observation model at every reset while its road stays the same, so the
    raster is kept here, keyed by the lane centrelines, widths and cell size (the last
    ``_RASTERS_KEPT`` of them). The returned raster is read-only.
    """
    if road is None or not road.centrelines:
        return _rasterise_road(road, cell)
    key = (cell, road.widths, tuple((line.shape, line.tobytes()) for line in road.centrelines))
    if key in _RASTERS:
        _RASTERS.move_to_end(key)
        return _RASTERS[key]
    raster, origin = _rasterise_road(road, cell)
    raster.flags.writeable = False
    _RASTERS[key] = (raster, origin)
    while len(_RASTERS) > _RASTERS_KEPT:
        _RASTERS.popitem(last=False)
    return raster, origin


def _rasterise_road(road: RoadLayout | None, cell: float) -> tuple[np.ndarray, tuple[float, float]]:
    """Drivable-area raster of the whole road: 1 within half a width of a lane centreline.

    :param cell: raster cell size [m]
    :return: the (rows, columns) raster along (y, x) and its world origin (x0, y0) [m]
    """
    if road is None or not road.centrelines:
        return np.zeros((0, 0), dtype=np.float32), (0.0, 0.0)
    points = np.concatenate(road.centrelines)
    margin = max(road.widths)
    x0, y0 = points.min(axis=0) - margin
    x1, y1 = points.max(axis=0) + margin
    raster = np.zeros((int((y1 - y0) / cell) + 1, int((x1 - x0) / cell) + 1), dtype=np.float32)
    for line, width in zip(road.centrelines, road.widths, strict=True):
        half = 0.5 * width
        for p, q in zip(line[:-1], line[1:], strict=True):
            lo = np.floor((np.minimum(p, q) - half - (x0, y0)) / cell).astype(int)
            hi = np.ceil((np.maximum(p, q) + half - (x0, y0)) / cell).astype(int) + 1
            cx = x0 + (np.arange(lo[0], hi[0]) + 0.5) * cell
            cy = y0 + (np.arange(lo[1], hi[1]) + 0.5) * cell
            seg = q - p
            length2 = float(seg @ seg) or 1.0
            u = np.clip(
                ((cx[None, :] - p[0]) * seg[0] + (cy[:, None] - p[1]) * seg[1]) / length2, 0, 1
            )
            dist = np.hypot(cx[None, :] - p[0] - u * seg[0], cy[:, None] - p[1] - u * seg[1])
            block = raster[lo[1] : hi[1], lo[0] : hi[0]]
            block[dist[: block.shape[0], : block.shape[1]] <= half] = 1.0
    return raster, (float(x0), float(y0))
