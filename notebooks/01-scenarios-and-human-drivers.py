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
# # 01 · Scenarios and human drivers
#
# The method behind it: [docs/method.md](../docs/method.md), section 1 (traffic: IDM, MOBIL and the
# presets).
#
# **Learning goals**
# - know the two scenarios, merge and exit, and what the mission vehicle must do in each;
# - read the three behaviour presets (IDM + MOBIL parameters) and graded aggressiveness;
# - see what the parameters do: aggressive drivers keep shorter gaps and change lanes more.

# %% tags=["parameters"]
import os

SMOKE = os.environ.get("MIXEDTRAFFIC_SMOKE") == "1"  # the test suite sets it: tiny budgets
EPISODES = 1 if SMOKE else 3  # episodes per preset for the gap and lane-change measures
SEED = 0

# %%
import gymnasium as gym
import numpy as np

from mixedtraffic.evaluation import mean_interval
from mixedtraffic.policies import KeepHeadway
from mixedtraffic.traffic import behaviours
from mixedtraffic.viz import plots, run_rollout
from mixedtraffic.viz.human_driving import lane_changes, time_gaps
from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel

# %% [markdown]
# ## Two scenarios
#
# In **merge** the mission HV starts on an on-ramp and must reach a highway lane before the
# merge lane ends. In **exit** it starts in the left lane and must reach the exit lane on the right.

# %%
for scenario in ("merge", "exit"):
    env = gym.make(f"mixedtraffic/{scenario}-v0", config={"behaviour": "mixed"})
    plots.plot_frame(run_rollout(env, KeepHeadway(), seed=SEED, substeps=False), index=0)

# %% [markdown]
# ## Behaviour presets
#
# IDM sets the speed (time gap T, minimum gap d0, acceleration a_max, comfortable braking
# a_des); MOBIL decides lane changes (politeness p, incentive threshold Δa_th, safe braking b_safe).

# %%
names = [
    "politeness",
    "min_acc_gain",
    "max_braking_imposed",
    "time_gap",
    "min_gap",
    "acc_max",
    "comfort_decel",
]
print(f"{'':14}" + "".join(f"{n:>20}" for n in names))
for preset in behaviours.PRESETS.values():
    print(f"{preset.name:14}" + "".join(f"{getattr(preset, n):>20g}" for n in names))

# %% [markdown]
# **Graded aggressiveness** interpolates from conservative (0) to aggressive (1), separately for
# the lateral (MOBIL) and the longitudinal (IDM) parameters.

# %%
behaviours.graded(lateral=0.5, longitudinal=0.0)

# %% [markdown]
# ## What the parameters do
#
# Drive the AVs with a plain headway keeper and measure, for each preset, the HVs' time gaps to
# their leader and their lane changes.

# %%
gaps, changes = {}, {}
for name in behaviours.PRESETS:
    env = gym.make("mixedtraffic/merge-v0", config={"behaviour": name})
    runs = [run_rollout(env, KeepHeadway(), seed=SEED + k) for k in range(EPISODES)]
    gaps[name] = np.concatenate([time_gaps(r, name) for r in runs])
    changes[name] = sum(lane_changes(r, name) for r in runs) / EPISODES
    print(
        f"{name:13} median time gap {np.median(gaps[name]):.2f} s, {changes[name]:.0f} lane "
        "changes per episode"
    )

# %%
plots.metric_bars(
    {name: {"time gap [s]": mean_interval(g).interval()} for name, g in gaps.items()},
    ylabel="time gap to the leader [s]", title="mean HV time gap (95 % CI)",
);

# %% [markdown]
# ## Try it
#
# Choose a preset or `graded` with its two levels, and watch the HVs. Aggressive lateral levels
# make them weave; aggressive longitudinal levels make them tailgate.

# %%
RolloutPanel(
    PanelSettings(policy="keep-headway", behaviour="graded", lateral=1.0, longitudinal=0.0),
    controls=("scenario", "behaviour", "lateral", "longitudinal", "seed"),
)

# %% [markdown]
# ## Exercises
#
# 1. Measure time gaps for `behaviours.graded(lateral=0, longitudinal=x)` with x in 0, 0.5, 1 (pass
#    the dict `{"lateral": 0, "longitudinal": x}` as `behaviour`). Is the median gap monotonic in x?
# 2. Which parameter keeps conservative drivers in their lane here: p, Δa_th or b_safe?
#    Build a `DriverBehaviour` that differs from conservative in only one of them and count lane
#    changes.
# 3. In exit, how does the `"mixed"` traffic colour the vehicles? Count the presets in one episode.
