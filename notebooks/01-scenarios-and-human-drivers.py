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
# Both frames are t = 0 of seed 0 with `"mixed"` traffic: each HV draws a preset (red aggressive,
# orange moderate, blue conservative). In merge the mission car (magenta) starts on the ramp at
# x ≈ 309 m, and the four AVs (green) drive among HVs in the right lane between x ≈ 200 and 410 m;
# the ramp bends toward the highway from 400 m on. In exit the mission car starts in the left
# lane at x ≈ 317 m and must cross the right lane, where the AVs drive, to reach the exit lane,
# which begins at 500 m, beyond the window (one of the four AVs is out of it too, behind).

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
means = {name: mean_interval(g) for name, g in gaps.items()}
for name, mean in means.items():
    print(f"{name:13} mean time gap {mean.value:.2f} s [{mean.low:.2f}, {mean.high:.2f}], "
          f"{gaps[name].size} gaps")
plots.metric_bars(
    {name: {"time gap [s]": mean.interval()} for name, mean in means.items()},
    ylabel="time gap to the leader [s]", title="mean HV time gap (95 % CI)",
);

# %% [markdown]
# The bars are the mean time gaps to the car ahead, pooled over the three episodes (seeds 0–2)
# and every fifth frame: aggressive HVs keep 0.99 s [0.98, 1.01], moderate ones 1.42 s
# [1.41, 1.43] and conservative ones 3.10 s [3.09, 3.12] (medians 0.84, 1.33 and 3.14 s,
# printed above). The order is that of the presets' IDM time gap T (0.5, 1 and 3 s): the
# conservative drivers keep about their T, the aggressive and moderate ones 0.3–0.5 s more. The
# intervals are this narrow because each of the 2,587–2,745 gaps counts as one value, although a
# driver's gaps in successive frames are far from independent: read them as "at least this
# uncertain". The lane changes differ even more: 50 per episode for aggressive HVs, 2 for
# moderate and none for conservative ones.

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
