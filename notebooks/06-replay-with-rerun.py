# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 06 · Replay a rollout with rerun
#
# [rerun](https://rerun.io) records a rollout to a `.rrd` file that you can scrub through frame by
# frame: the road, every vehicle with its velocity, each AV's speed, reward terms and safety
# scores, and a log of actions, mask interventions, crashes and the mission.
#
# **Learning goals**
# - record a rollout to a file and know what it holds;
# - replay it in the notebook, and in the native viewer;
# - find the moment the mask intervened and read why.

# %% tags=["parameters"]
import os

SMOKE = os.environ.get("MIXEDTRAFFIC_SMOKE") == "1"  # the test suite sets it: tiny budgets
SEED = 0
OUT_DIR = os.environ.get("MIXEDTRAFFIC_OUT", "rollouts")  # where the .rrd files go
VIEWER_ASSETS = "local"  # where the browser loads the viewer from: "local", "hosted" or "inline"

# %%
from pathlib import Path

import gymnasium as gym

from mixedtraffic.cli import main as mixedtraffic_cli
from mixedtraffic.policies import Yielding
from mixedtraffic.safety import SafetyMask
from mixedtraffic.viz.rerun import entity_rows, event_log, record_rollout, show

# %%
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive"})
path = Path(OUT_DIR) / f"merge-yielding-seed{SEED}.rrd"
mask = SafetyMask(threshold=1.5, target_speeds=(10.0, 15.0, 20.0, 25.0, 30.0))
rollout = record_rollout(env, Yielding(), path, seed=SEED, mask=mask)
print(path, f"{path.stat().st_size / 1e6:.1f} MB", rollout.metrics())

# %% [markdown]
# ## What is in the file
#
# Entities are paths: `world/...` for the 2D view, `speed/<av>`, `reward/<av>/<term>` and
# `safety/<av>/<action>` for the time series, `events` for the log. Each row is one logged instant.

# %%
rows = entity_rows(path)
for entity in sorted(rows):
    if entity.startswith(("/world", "/events", "/speed", "/reward/av_0", "/safety/av_0")):
        print(f"{entity:32} {rows[entity]:4d} rows")

# %%
for time, level, text in event_log(path):
    if level != "INFO" or text.startswith("mission"):
        print(f"{time:5.1f} s {level:5} {text}")

# %% [markdown]
# ## Replay in the notebook
#
# The viewer opens with the road on the left, following the mission car over 120 m (the tab
# beside it shows the whole road), the event log below it, and the time series on the right.
# **Scrub** by dragging the time cursor at the bottom (or press play); **zoom** the road with
# Ctrl + mouse wheel (pinch on a touchpad), pan by dragging, double-click to reset. Hover over a
# box for its id; click it to select it. Pick another AV's tab for its rewards and TTC scores.
#
# *No internet in the room?* Nothing to do: the viewer's files are served from this machine
# (`VIEWER_ASSETS = "local"`). If the browser runs on another machine than Python (a JupyterHub),
# use `"hosted"` (needs internet) or `"inline"` (offline; each viewer output then carries about
# 30 MB). Changing it takes effect at the next `show`, with no restart.

# %%
show(path, assets=VIEWER_ASSETS)

# %% [markdown]
# ## Replay in the native viewer
#
# From a terminal: `mixedtraffic replay rollouts/merge-yielding-seed0.rrd`. Here we only print the
# command it runs (`--dry-run`).

# %%
mixedtraffic_cli(["replay", str(path), "--dry-run"])

# %% [markdown]
# ## Exercises
#
# 1. Record the `Blocking` policy on the same seed and open both files: where does the mission fail?
# 2. Find the first intervention in the event log, then the `safety/av_*` plots at that time:
#    which action's TTC fell below the threshold?
# 3. Record with `substeps=False`. How much smaller is the file, and what do you lose when
#    scrubbing?
