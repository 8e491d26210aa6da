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
# # 03 · Why cooperation matters more with aggressive drivers
#
# Aggressive human drivers keep short gaps and never yield, so the merging driver finds no room
# unless the AVs make some. Here the AVs are the shipped learned policies, **social** (φ = 45°)
# and **egoistic** (φ = 0°), both trained by `mixedtraffic train` over mixed human drivers with
# the paper's full method (VelocityMap + Conv3D, double DQN behind the safety mask, 10,000
# episodes; `mixedtraffic/checkpoints/README.md`), beside
# scripted references: **gap-opening** AVs (the one behind the merging car drops back, the ones
# ahead clear the way), **yielding** AVs (slow down near the merging car) and **blocking** AVs
# (close the gaps).
#
# **Learning goals**
# - measure mission failure and crash rates across behaviours, with confidence intervals;
# - compare the gap between cooperative and uncooperative AVs from conservative to aggressive HVs;
# - tell an effect from noise: how many episodes a difference needs.

# %% tags=["parameters"]
import os

SMOKE = os.environ.get("MIXEDTRAFFIC_SMOKE") == "1"  # the test suite sets it: tiny budgets
EPISODES = 1 if SMOKE else 10  # episodes per (behaviour, policy) pair
SEED = 100_000  # the first test seed (the demo's; training episodes use other seeds)
THRESHOLD = 1.5  # [s] safety mask for all AVs (0 = off)

# %%
from mixedtraffic import checkpoints
from mixedtraffic.policies import Blocking, GapOpening, Yielding
from mixedtraffic.viz import plots
from mixedtraffic.viz.compare import compare_policies, share_table
from mixedtraffic.viz.widgets import DEFAULT_LEARNED, PanelSettings, RolloutPanel

social, egoistic = checkpoints.pretrained("merge-social"), checkpoints.pretrained("merge-egoistic")
POLICIES = {
    "social": social,
    "egoistic": egoistic,
    "gap-opening": GapOpening(),
    "yielding": Yielding(),
    "blocking": Blocking(),
}

# %%
rows = compare_policies(POLICIES, behaviours=("conservative", "moderate", "aggressive"),
                        episodes=EPISODES, seed=SEED, threshold=THRESHOLD, progress=True)
len(rows)

# %%
plots.metric_bars(share_table(rows, "mission_failed"), ylabel="mission failed [%]",
                  title=f"mission failure, {EPISODES} episodes per bar (95 % Wilson CI)");

# %%
plots.metric_bars(
    share_table(rows, "crash"), ylabel="episodes with a crash [%]", title="crashes (any vehicle)"
);

# %% [markdown]
# Reading the bars: with aggressive HVs nobody leaves a gap, so the mission depends on what the
# AVs do. At the default parameters (10 episodes per bar, seeds 100000–100009, mask on) the
# egoistic AVs fail every aggressive merge, 100 % [72, 100], the social ones 40 % [17, 69]: the
# whiskers do not overlap, the social AVs make room. With moderate HVs the order is the same
# (social 30 % [11, 60], egoistic 100 % [72, 100]); with conservative HVs, who yield by
# themselves, ten episodes do not tell the two apart (social 20 % [6, 51], egoistic 0 % [0, 28]).
# Gap-opening AVs (the scripted reference) fail none, blocking ones 100 % with moderate and
# aggressive HVs (50 % with conservative ones), and no bar has a crash: the mask keeps them at
# zero here. On 300 test episodes per cell (`mixedtraffic/checkpoints/README.md`, measured on the
# env the checkpoints were trained on) the same checkpoints fail 21.7 % [17.4, 26.7] (social)
# against 98.7 % [96.6, 99.5] (egoistic) of the aggressive merges, 18.0 against 51.7 % with
# moderate HVs and 17.0 against 26.0 % with conservative ones.
#
# The whiskers are 95 % intervals: with few episodes per bar, overlapping whiskers mean "not yet
# shown". Raise `EPISODES` in the parameters cell to narrow them.

# %% [markdown]
# ## Graded aggressiveness
#
# The learned pair along the graded scale, from conservative (0) to aggressive (1) on both
# axes at once. Level 0 is the conservative preset and level 1 the aggressive one, parameter for
# parameter (`behaviours.graded`), so their bars reuse the episodes above and only level 0.5
# runs here. At the default parameters only the aggressive end separates them (social 40 %,
# egoistic 100 %); at 0 and 0.5 both fail 0–40 % and ten episodes do not tell them apart (at
# 0.5 the social AVs failed 4 of 10, the egoistic ones 3). On 300 episodes per level the same
# pair fails 18.7 % [14.7, 23.5] (social) against 3.3 % [1.8, 6.0] (egoistic) at level 0.5: in
# the middle of the scale the merging human gets in by itself, and the social AVs' room-making
# gets in its way. Over four training seeds per arm, the social AVs' mission gain (egoistic MF
# minus social MF) is +14.0 pp at level 0, −13.6 pp at 0.5 and +45.5 pp at 1: largest at the
# aggressive end, but not growing steadily (`results/full-method/sensitivity.md`).

# %%
LEVELS = {"conservative": "0.0", "aggressive": "1.0"}  # graded(0) and graded(1): the presets
ends = [{**row, "behaviour": LEVELS[row["behaviour"]]} for row in rows
        if row["policy"] in ("social", "egoistic") and row["behaviour"] in LEVELS]
middle = compare_policies({"social": social, "egoistic": egoistic}, behaviours=(0.5,),
                          episodes=EPISODES, seed=SEED, threshold=THRESHOLD, progress=True)
graded_rows = sorted(ends + middle, key=lambda row: float(row["behaviour"]))
plots.metric_bars(share_table(graded_rows, "mission_failed"), ylabel="mission failed [%]",
                  title="mission failure vs aggressiveness level");

# %% [markdown]
# ## Try it
#
# Set the human drivers, then compare `social (merge)` and `egoistic (merge)` (or the scripted
# `yielding` and `blocking`) on the same seed.

# %%
RolloutPanel(PanelSettings(policy=DEFAULT_LEARNED, behaviour="aggressive"),
             controls=("policy", "behaviour", "lateral", "longitudinal", "seed"))

# %% [markdown]
# ## Exercises
#
# 1. Which axis matters more for the merge: lateral or longitudinal aggressiveness? Compare
#    `{"lateral": 1, "longitudinal": 0}` with `{"lateral": 0, "longitudinal": 1}`.
# 2. Repeat the comparison in the exit scenario (`scenario="exit"`). Is the pattern the same?
# 3. The paper's safety gain is PG_safety = C(egoistic) − C(social) (`docs/method.md`, section 7).
#    Compute a mission-failure version of it, MF(egoistic) − MF(social), per behaviour from
#    `share_table` and check whether it grows with aggressiveness.
