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
# # 00 · Quickstart: one merge, four AVs
#
# The method, in short: [docs/method.md](../docs/method.md).
#
# A human driver (magenta) must merge from an on-ramp onto a busy highway. Four autonomous
# vehicles (AVs, green) share the road with human drivers (HVs, red = aggressive). Whether the
# merge succeeds depends on what the AVs do.
#
# **Learning goals**
# - create the environment and read what it returns: one observation and one reward per AV;
# - drive the AVs with a scripted policy for one seeded episode;
# - look at the episode: a snapshot, an animation and its metrics.

# %% tags=["parameters"]
import os

SMOKE = os.environ.get("MIXEDTRAFFIC_SMOKE") == "1"  # the test suite sets it: tiny budgets
SEED = 0  # episode seed: one seed, one rollout

# %%
import gymnasium as gym
from IPython.display import HTML

import mixedtraffic
from mixedtraffic.policies import GapOpening
from mixedtraffic.viz import plots, run_rollout
from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel

# %% [markdown]
# ## The environment
#
# `gym.make` builds the merge scenario. The action is a tuple with one meta-action per AV
# (0 LANE_LEFT, 1 IDLE, 2 LANE_RIGHT, 3 FASTER, 4 SLOWER); the observation is a tuple with one
# array per AV.

# %%
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive"})
observations, info = env.reset(seed=SEED)
print(env.action_space)
print(len(observations), "observations of shape", observations[0].shape)

# %% [markdown]
# `env.unwrapped.scene()` is the traffic as numpy arrays, the same snapshot the rewards and the
# safety mask read. A scripted policy maps it to actions.

# %%
scene = env.unwrapped.scene()
# the AV behind the merging car drops back to open a gap, the ones ahead clear
policy = GapOpening()
actions = policy(scene)
observations, reward, terminated, truncated, info = env.step(actions)
print("actions:", [mixedtraffic.ACTIONS[a] for a in actions])
print("per-AV rewards:", [round(r, 3) for r in info["agents_rewards"]])
print("mission:", info["mission"])

# %% [markdown]
# ## One recorded episode
#
# `run_rollout` plays a whole seeded episode and keeps every simulation frame, the actions, the
# reward terms and the safety scores. `mask=True` puts the AVs behind the env's safety mask (its
# `safety` config: a TTC threshold of 1.5 s), which replaces any action that would bring an AV
# too close to another vehicle; `interventions` counts the replacements. Without it the mask only
# scores the actions.

# %%
rollout = run_rollout(env, GapOpening(), seed=SEED, mask=True)
rollout.metrics()

# %%
plots.plot_frame(rollout, index=0);

# %%
plots.plot_frame(rollout, index=-1);

# %% [markdown]
# The animation follows the mission vehicle (press play; no ffmpeg needed).

# %%
HTML(plots.animation_html(plots.animate_rollout(rollout)))

# %% [markdown]
# ## Try it
#
# Pick another policy or seed and press **Run**. `gap-opening` is what good cooperation looks like;
# `yielding` simply slows down near the merging car; `blocking` AVs tailgate and leave no gap.
# The panel runs behind the same mask (threshold 1.5 s), so `gap-opening` at seed 0 replays the
# episode above.

# %%
RolloutPanel(
    PanelSettings(policy="gap-opening", behaviour="aggressive"), controls=("policy", "seed")
)

# %% [markdown]
# ## Exercises
#
# 1. Run the `blocking` policy with seeds 0 to 4. In how many episodes does the merge fail?
# 2. Change `"behaviour"` to `"conservative"`. Does the blocking policy still make the merge fail?
# 3. Read `info["agents_crashed"]` and `info["crashed"]` after an episode: which vehicles crashed,
#    in what order?
