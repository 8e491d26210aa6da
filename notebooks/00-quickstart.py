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

# %% [markdown]
# The first frame, t = 0 (the window follows the mission vehicle): the mission car (magenta) is on
# the ramp at x ≈ 303 m, the four AVs (green) drive between aggressive HVs in the right highway
# lane at x ≈ 224, 274, 325 and 377 m, and a platoon of HVs fills the left lane.
#
# The next cell draws the frame at which the mission is accomplished (`mission_time_s` above),
# where what the AVs did shows, and prints each AV's position and speed there.

# %%
merged_at = rollout.metrics()["mission_time_s"] or rollout.frames[-1].time  # [s]; else the end
index = min(range(len(rollout.frames)), key=lambda i: abs(rollout.frames[i].time - merged_at))
frame = rollout.frames[index]
for name in (*rollout.agent_ids, "mission"):
    slot = rollout.ids.index(name)
    print(f"{name:8} x = {frame.position[slot, 0]:5.1f} m, {frame.speed[slot]:4.1f} m/s")
plots.plot_frame(rollout, index=index);

# %% [markdown]
# At t = 10 s the mission car (x = 539 m, 23.6 m/s) crosses into the right lane in the gap that
# av_1 opened: av_1 dropped back to 10.2 m/s and is 34 m behind it (centre to centre), with an
# aggressive HV, av_2 (15.0 m/s) and another HV queued behind; av_0 went ahead (614 m, 30 m/s) to
# clear the way, and av_3 (396 m) is out of the window, 143 m back. The last frame (t = 20 s)
# would show almost no AV: the window follows the mission car, which has driven on ahead of them.

# %% [markdown]
# The animation follows the mission vehicle (press play; no ffmpeg needed).

# %%
HTML(plots.animation_html(plots.animate_rollout(rollout)))

# %% [markdown]
# In the animation av_1 lets the mission car pass on the merge lane before it crosses, and
# av_0 speeds away ahead of it; the car reaches the highway at t = 10 s and drives on ahead of
# the AVs. The episode runs its 20 steps with no crash, and the mask replaced 5 of the 80 AV
# decisions (`interventions` in the metrics above).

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
