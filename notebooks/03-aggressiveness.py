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
# and **egoistic** (φ = 0°), both trained by `mixedtraffic train` over mixed human drivers, beside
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
EPISODES = 1 if SMOKE else 8  # episodes per (behaviour, policy) pair
SEED = 0
THRESHOLD = 1.5  # [s] safety mask for all AVs (0 = off)

# %%
from mixedtraffic import checkpoints
from mixedtraffic.policies import Blocking, GapOpening, Yielding
from mixedtraffic.viz import plots
from mixedtraffic.viz.compare import compare_policies, share_table
from mixedtraffic.viz.widgets import DEFAULT_LEARNED, PanelSettings, RolloutPanel

social, egoistic = checkpoints.pretrained("merge-social"), checkpoints.pretrained("merge-egoistic")
POLICIES = {"social": social, "egoistic": egoistic, "gap-opening": GapOpening(), "yielding": Yielding(),
            "blocking": Blocking()}

# %%
rows = compare_policies(POLICIES, behaviours=("conservative", "moderate", "aggressive"),
                        episodes=EPISODES, seed=SEED, threshold=THRESHOLD)
len(rows)

# %%
plots.metric_bars(share_table(rows, "mission_failed"), ylabel="mission failed [%]",
                  title=f"mission failure, {EPISODES} episodes per bar (95 % Wilson CI)");

# %%
plots.metric_bars(share_table(rows, "crash"), ylabel="episodes with a crash [%]", title="crashes (any vehicle)");

# %% [markdown]
# Reading the bars: with aggressive HVs nobody leaves a gap, so the mission depends on what the
# AVs do. Gap-opening AVs make room and the merge succeeds; blocking AVs make it fail; the mask
# keeps crashes rare for all of them. The learned pair had a small training budget (300
# episodes) on an earlier version of the environment (`mixedtraffic/checkpoints/README.md`):
# on the demo's 40 aggressive merges (`mixedtraffic demo`, seeds 100000–100039, mask on) the
# social AVs failed 75 % [60, 86] of the merges and the egoistic ones 97.5 % [87, 99.6], gap-opening
# AVs 17.5 % [9, 32] and blocking ones 100 %, with no crash in any of the 160 episodes. The social
# AVs cooperate a little; the scripted reference shows how much room is left. Look at the whiskers before calling any difference real.
# The whiskers are 95 % intervals: with few episodes per bar, overlapping whiskers mean "not yet
# shown". Raise `EPISODES` in the parameters cell to narrow them.

# %% [markdown]
# ## Graded aggressiveness
#
# The learned pair along the graded scale, from conservative (0) to aggressive (1) on both
# axes at once.

# %%
graded_rows = compare_policies({"social": social, "egoistic": egoistic}, behaviours=(0.0, 0.5, 1.0),
                               episodes=EPISODES, seed=SEED, threshold=THRESHOLD)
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
# 3. The paper's performance gain is PG = C(egoistic) − C(social). Compute a mission-failure
#    version of it per behaviour from `share_table` and check that it grows with aggressiveness.
