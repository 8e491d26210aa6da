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
# # 04 · The safety mask
#
# The method behind it: [docs/method.md](../docs/method.md), section 6 (the prioritizer, Algorithms
# 2 and 3).
#
# Before an AV acts, the safety prioritizer predicts a few seconds of driving under each of its
# five meta-actions and scores each by its time to collision (TTC = gap / closing speed). Actions
# scoring below the threshold are removed, and an unsafe choice is replaced.
#
# **Learning goals**
# - compute TTC scores on a hand-built scene and read which actions the mask removes;
# - follow the mask's interventions during an episode;
# - measure crashes with and without the mask;
# - know what the mask does during training: explore among safe actions, learn from the unsafe ones.

# %% tags=["parameters"]
import os

SMOKE = os.environ.get("MIXEDTRAFFIC_SMOKE") == "1"  # the test suite sets it: tiny budgets
EPISODES = 2 if SMOKE else 10  # random-AV episodes per behaviour, with and without the mask
SEED = 0
THRESHOLD = 1.5  # [s]

# %%
import gymnasium as gym

from mixedtraffic.actions import ACTIONS
from mixedtraffic.policies import Yielding
from mixedtraffic.safety import SafetyMask
from mixedtraffic.scene import AV, HV, make_scene
from mixedtraffic.viz import plots, run_rollout
from mixedtraffic.viz.compare import compare_policies, share_table
from mixedtraffic.viz.human_driving import RandomPolicy
from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel

# %% [markdown]
# ## TTC on a hand-built scene
#
# An AV at 25 m/s in lane 0 (the left lane), a slower car (20 m/s) 25 m ahead in the same lane,
# and a car alongside in lane 1.

# %%
scene = make_scene([[0, 0], [25, 0], [1, 4]], speed=[25, 20, 25], kind=[AV, HV, HV], lanes_count=2)
assessment = SafetyMask(threshold=THRESHOLD).evaluate(scene)
for action, score, safe in zip(ACTIONS, assessment.scores[0], assessment.mask[0], strict=True):
    print(f"{action:10} TTC {score:6.2f} s  {'safe' if safe else 'REMOVED'}")

# %% [markdown]
# A predicted overlap scores below 0, the sooner the lower: `t − 4 s` for an overlap predicted
# at time t (4 s is the longest plan the mask predicts, the 3 s horizon after the 1 s to the
# next decision). The lane change into the car alongside scores −4 s (an overlap now), and
# speeding up −1.5 s (it would touch the slow car 2.5 s from now). When no action is safe, the
# mask takes the highest score, so it puts the overlap off longest. Keeping the speed, the 20 m
# gap shrinks by 5 m/s to 5 m at the end of the 3 s horizon: TTC = 5 m / 5 m/s = 1 s, below the
# threshold. There is no lane to the left, so LANE_LEFT acts as IDLE. Braking is the safe way
# out.
#
# ## Interventions during an episode
#
# Yielding AVs brake to open a gap. The mask predicts that the HV behind reacts like a cautious
# driver (`others="reactive"`: it keeps its speed for 0.5 s, then brakes at most 3.5 m/s²), so a
# yielding AV may brake in front of a tailgater; the mask replaces SLOWER only when that follower
# is too close or too fast to stop in comfort. Vehicles ahead and beside keep the plain TTC test.
# With `others="constant"` (the paper's constant-speed prediction) the same tailgater would make
# nearly every SLOWER unsafe, and the mask would forbid yielding.

# %%
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive"})
mask = SafetyMask(threshold=THRESHOLD, target_speeds=(10.0, 15.0, 20.0, 25.0, 30.0))
rollout = run_rollout(env, Yielding(), seed=SEED, mask=mask, substeps=False)
for record in rollout.steps:
    for intervention in record.interventions:
        print(f"t = {record.time:4.1f} s  {intervention}")

# %% [markdown]
# The plot follows the AV the mask corrected most often (grey marks: steps where it intervened).

# %%
counts = [
    sum(i.agent == a for r in rollout.steps for i in r.interventions)
    for a in range(len(rollout.agents))
]
busiest = max(range(len(counts)), key=counts.__getitem__)
print(f"interventions per AV: {counts}; plotted: av_{busiest}")
plots.safety_scores(rollout, agent=busiest);

# %% [markdown]
# The two grey marks are the two printed interventions: at t = 2 s av_2's SLOWER scores −1.75 s
# (an overlap 2.25 s ahead) and at t = 3 s 1.03 s, below the dashed 1.5 s threshold, so the mask
# replaced it by IDLE (2.21 and 3.82 s); at t = 4 s SLOWER scores 2.02 s and av_2 brakes after
# all. LANE_LEFT scores below 0 from t = 0 to 16 s but for one step (the left lane's platoon
# leaves no room: a lane change needs 0.5 s of headway in the lane it enters), and FASTER drops
# below the line from t = 6 to 9 s as av_2 closes up behind the car ahead. IDLE's curve is
# hidden under LANE_RIGHT's: there is no lane to the right, so LANE_RIGHT acts as IDLE. Scores
# above the 3 s horizon are drawn at 3 s; scores below 0 are predicted overlaps.

# %% [markdown]
# ## Crashes with and without the mask
#
# Random AVs are the hardest test: they change lanes into cars and brake in front of them.

# %%
rows = []
for threshold in (0.0, THRESHOLD):
    rows += compare_policies(
        {"random": RandomPolicy(SEED)},
        behaviours=("conservative", "moderate", "aggressive"),
        episodes=EPISODES,
        seed=SEED,
        threshold=threshold,
    )
for row in rows:
    row["mask"] = f"TTC ≥ {row['threshold']} s" if row["threshold"] else "no mask"
crashes = share_table(rows, "av_crash", series="mask")
for behaviour, cells in crashes.items():
    print(f"{behaviour:13}", "   ".join(f"{mask}: {share:.0f} % [{low:.0f}, {high:.0f}]"
                                         for mask, (share, low, high) in cells.items()))
plots.metric_bars(crashes, ylabel="episodes with an AV crash [%]",
                  title=f"random AVs, {EPISODES} episodes per bar (95 % Wilson CI)");

# %% [markdown]
# Without the mask the random AVs crash in every episode, 10 of 10 per behaviour (100 %
# [72, 100]). Behind the mask (TTC ≥ 1.5 s) they crash in none (0 % [0, 28]). The mask makes
# crashes rare, not impossible: when a car cuts in, or a leader brakes with a tailgater behind,
# an AV can be left with no safe action, and the mask can only take the one with the highest
# score (the one that puts the predicted overlap off longest). Ten episodes per bar do not pin
# the rate down: on 200 episodes per cell, `benchmarks/cooperation.py` measures 0–1.0 % for
# random AVs behind the mask, 12 crash episodes in 3,200 over both scenarios and four behaviours
# ([results/cooperation-fresh-seeds](../results/cooperation-fresh-seeds/README.md)).

# %% [markdown]
# ## The mask during training
#
# At test time (above) the mask replaces an unsafe action by the safe one the policy prefers
# most. During training (`mixedtraffic/learning/dqn.py`, Algorithm 3) it does two things more:
#
# 1. **Exploration stays among the safe actions.** The learner proposes an action: a random one
#    with probability ε, otherwise its greedy one. If the proposal is unsafe, the executed action
#    is drawn the same way among the safe actions only. So the AV never tries an unsafe action
#    to find out what happens.
# 2. **The unsafe proposal is still learned from.** The pair (s, a_unsafe) goes into the replay
#    buffer with the reward r_unsafe = −5 and a terminal next state, so its target is just −5:
#
#    `y = r_unsafe`  (no bootstrapping from s')
#
#    The network learns that the action is bad without the AV ever taking it.
#
# `docs/method.md` (section 6, paper §7) states both rules with the test-time one.

# %% [markdown]
# ## Try it
#
# Move the threshold: 0 turns the mask off; a large threshold removes more actions. To see a
# crash the mask prevents, choose **random** AVs and aggressive drivers: with the threshold at 0
# they crash within the first 2–3 s on seeds 0–4; at 1.5 s none of those five episodes crashes
# (20–25 interventions each).

# %%
RolloutPanel(
    PanelSettings(threshold=THRESHOLD), controls=("policy", "behaviour", "threshold", "seed")
)

# %% [markdown]
# ## Exercises
#
# 1. In the hand-built scene, move the slow car to 35 m ahead. Which actions become safe again? Why
#    not FASTER?
# 2. Plot the crash rate of random AVs against the threshold (0, 0.5, 1, 1.5, 3 s). Where does it
#    flatten?
# 3. A large threshold is safe but costly: measure the yielding AVs' mission failures at 1.5 s and
#    at 3 s.
