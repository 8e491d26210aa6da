"""Regenerate the scenario figures of environment.md: ``python docs/make_figures.py``."""

from __future__ import annotations

import gymnasium as gym
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

import mixedtraffic  # noqa: E402, F401
from mixedtraffic.traffic.scenarios import AV_COLOUR, BEHAVIOUR_COLOURS, MISSION_COLOUR  # noqa: E402

VIEW = {
    "screen_width": 1400,
    "screen_height": 300,
    "scaling": 2.0,
    "centering_position": [0.42, 0.3],
}

for scenario in ("merge", "exit"):
    env = gym.make(f"mixedtraffic/{scenario}-v0", render_mode="rgb_array", config=VIEW)
    env.reset(seed=0)
    for _ in range(4):
        env.step((1, 1, 1, 1))
    frame = env.render()
    rows = np.flatnonzero((frame != frame[0, 0]).any(axis=(1, 2)))
    crop = frame[max(rows[0] - 15, 0) : rows[-1] + 15]
    fig, ax = plt.subplots(figsize=(14, 14 * crop.shape[0] / crop.shape[1] + 0.6), dpi=100)
    ax.imshow(crop)
    ax.axis("off")
    handles = [
        Patch(color=np.array(AV_COLOUR) / 255, label="AV"),
        Patch(color=np.array(MISSION_COLOUR) / 255, label="mission HV"),
    ] + [Patch(color=np.array(c) / 255, label=f"HV, {n}") for n, c in BEHAVIOUR_COLOURS.items()]
    ax.legend(handles=handles, loc="lower right", ncol=5, fontsize=8)
    ax.set_title(f"mixedtraffic/{scenario}-v0 after 4 s (seed 0, mixed behaviours)", fontsize=10)
    fig.savefig(f"docs/{scenario}.png", bbox_inches="tight")
    plt.close(fig)
