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
# # 02 · The SVO reward and its terms
#
# The method behind it: [docs/method.md](../docs/method.md), section 4 (the SVO reward).
#
# Each AV i gets its own reward R_i = cos φ · r_i + sin φ · [social terms]. The social value
# orientation angle φ sets how much the AV cares about the others: φ = 0 is egoistic,
# φ = 90° purely altruistic.
#
# **Learning goals**
# - read the reward's formula from the object itself;
# - decompose an episode's rewards into their terms;
# - see how φ weighs a cooperative and an uncooperative episode;
# - write a reward term of your own.

# %% tags=["parameters"]
import os

SMOKE = os.environ.get("MIXEDTRAFFIC_SMOKE") == "1"  # the test suite sets it: tiny budgets
SEED = 0

# %%
from dataclasses import dataclass

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from mixedtraffic.policies import Blocking, GapOpening, Yielding
from mixedtraffic.rewards import (
    RewardContext,
    RewardTerm,
    SVOReward,
    default_ego_utility,
    default_reward,
)
from mixedtraffic.viz import plots, run_rollout
from mixedtraffic.viz.widgets import PHI_POLICY, PanelSettings, RolloutPanel

# %%
print(default_reward())

# %% [markdown]
# ## Decomposition
#
# `info["reward_terms"]` holds every term's value per AV and step: `ego/<term>` add up to `ego`
# (r_i), `social/<term>` to `social`, and `svo` is R_i.

# %%
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive"})
yielding = run_rollout(env, Yielding(), seed=SEED, substeps=False)
plots.reward_decomposition(yielding, agent=0);

# %% [markdown]
# On the left, av_0 (yielding AVs, aggressive HVs, seed 0) earns almost nothing for its own
# speed (0.55 over the episode, in 3 of its 20 steps) and a steady 0.07–0.13 per step of
# sympathy. At t = 13 s the mission is accomplished and av_0, the merging car's AV follower, is
# credited the mission bonus of 200: one step of 141.5 in R
# (200 · sin 45°), which is why the axis is logarithmic beyond the small terms. On the right,
# averaged over the four AVs, the bonus (50, all of it av_0's) dwarfs sympathy (1.39) and speed
# (0.21): the other three AVs' returns are 0.7–1.2 against av_0's 143.

# %% [markdown]
# ## What φ rewards
#
# A scripted policy does not read its reward, so the same two episodes can be scored at every φ:
# R(φ) = cos φ · Σ ego + sin φ · Σ social. With a large φ the AVs are paid for the traffic
# around them, including the merging driver.

# %%
# behind the env's safety mask, as the scripted references are measured
gap_opening = run_rollout(env, GapOpening(), seed=SEED, mask=True, substeps=False)
blocking = run_rollout(env, Blocking(), seed=SEED, mask=True, substeps=False)
phis = np.radians(np.arange(0, 91, 5))
fig, ax = plt.subplots(figsize=(6, 3.5))
for name, rollout in (("gap-opening", gap_opening), ("yielding", yielding), ("blocking", blocking)):
    agents = range(len(rollout.agents))
    ego = np.mean([rollout.term_series(i)["ego"].sum() for i in agents])
    social = np.mean([rollout.term_series(i)["social"].sum() for i in agents])
    returns = np.cos(phis) * ego + np.sin(phis) * social
    ax.plot(np.degrees(phis), returns, label=f"{name} (mission {rollout.mission['status']})")
ax.set(xlabel="φ [deg]", ylabel="episode return (mean over AVs)")
ax.legend();


# %% [markdown]
# Read the curves before you trust a reward: does the episode in which the mission succeeds
# earn more? At φ = 0 it does not: slowing down to open a gap costs the cooperative AVs their
# speed term, and the blocking AVs, which keep their speed, earn the most. As φ grows, the social
# sum takes over. It pays the mean utility of the vehicles around the AV (`average=True`: having
# many HVs near earns nothing by itself) and a mission bonus w = 200 to the mission vehicle's
# **AV follower**, the AV that held the traffic back to open the gap (`MissionBonus(credit=
# "follower")`). So from a moderate φ on, the cooperative episodes earn far more. Whether
# cooperation pays is a property of the reward's weights and of who gets the credit, not of φ
# alone, and it is what a learned AV will optimise: with the paper's plain form (sums, the bonus
# paid to every AV near the merging car, `social_sum(average=False, mission_exponent=1,
# mission_credit="nearby")`) blocking out-earned gap opening even at φ = 45°, because an AV
# alongside the merging car collects the bonus and the one that dropped back is too far to.
# `python benchmarks/cooperation.py` measures these returns over many seeds.

# %% [markdown]
# ## A term of your own
#
# A term is a small frozen dataclass with a `name` and `__call__(ctx, agent)`. This one penalises
# harsh braking (deceleration above 3 m/s²); it joins the ego utility.

# %%
@dataclass(frozen=True, repr=False)
class HarshBraking(RewardTerm):
    threshold: float = 3.0  # [m/s²]
    name: str = "harsh_braking"

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        return float(-ctx.acceleration[ctx.agent_slot(agent)] > self.threshold)


reward = SVOReward.from_degrees(45, ego=default_ego_utility() - 0.5 * HarshBraking())
print(reward)

# %%
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive", "reward": reward})
rollout = run_rollout(env, Yielding(), seed=SEED, substeps=False)
print("harsh braking per step, av_0:", rollout.term_series(0)["ego/harsh_braking"])
plots.reward_decomposition(rollout, agent=0);

# %% [markdown]
# ## Try it
#
# φ changes the reward, not what a scripted policy does: watch the decomposition's balance move.

# %%
RolloutPanel(PanelSettings(phi_degrees=0), controls=("policy", "phi", "seed"), animate=False)

# %% [markdown]
# ## A φ that changes behaviour
#
# The policy **trained at φ** is one of twelve small policies trained with the same command at
# φ = 0°, 15°, 30°, 45°, 60° and 90° (`mixedtraffic/checkpoints/phi-family/README.md`): each run
# drives the one trained nearest to the slider's φ and says which. Tested on 200 aggressive
# merges each, the egoistic one (0°) lets the mission car in in none (MF 100 %), the one
# trained at 15° fails about half (48 and 56 % on two seed blocks), those at 30° and 45° 7–19 %,
# and those at 60° and 90° 0–4 %. Each is one training seed, so 30° and 45° swap places on
# another seed; the contrast between 0° and the rest is what holds.

# %%
RolloutPanel(
    PanelSettings(policy=PHI_POLICY, phi_degrees=45, behaviour="aggressive"),
    controls=("phi", "seed"),
)

# %% [markdown]
# ## Exercises
#
# 1. Which terms make the gap between the curves? Compare the decompositions of `gap_opening` and
#    `blocking`.
# 2. Change the mission bonus weight w with
#    `SVOReward.from_degrees(45, social=social_sum(mission_weight=w))` (from `mixedtraffic.rewards`;
#    the default is 200) and rerun the episodes with that reward. Below which w does the
#    gap-opening episode stop earning more? And with `social_sum(mission_credit="nearby")`?
# 3. Write a `Comfort` term that penalises `|acceleration|` linearly, and check its values in the
#    decomposition.
