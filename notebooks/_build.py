"""Write the walk-through notebooks (without outputs) from the cell lists below.

Run ``python notebooks/_build.py`` after editing a notebook's cells here, so that the .ipynb
files stay the generated form of this script. Each notebook opens with its learning goals, has
a first code cell tagged ``parameters`` holding its budgets (``MIXEDTRAFFIC_SMOKE=1``, set by
the test suite, shrinks them), and ends with exercises.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).parent

SMOKE = (
    'SMOKE = os.environ.get("MIXEDTRAFFIC_SMOKE") == "1"  # the test suite sets it: tiny budgets'
)


def md(text: str) -> tuple[str, str]:
    return ("md", text.strip())


def code(text: str) -> tuple[str, str]:
    return ("code", text.strip())


def parameters(text: str) -> tuple[str, str]:
    return ("parameters", f"import os\n\n{SMOKE}\n{text.strip()}")


NOTEBOOKS: dict[str, list[tuple[str, str]]] = {}

NOTEBOOKS["00-quickstart"] = [
    md("""
# 00 · Quickstart: one merge, four AVs

The method, in short: [docs/method.md](../docs/method.md).

A human driver (magenta) must merge from an on-ramp onto a busy highway. Four autonomous
vehicles (AVs, green) share the road with human drivers (HVs, red = aggressive). Whether the
merge succeeds depends on what the AVs do.

**Learning goals**
- create the environment and read what it returns: one observation and one reward per AV;
- drive the AVs with a scripted policy for one seeded episode;
- look at the episode: a snapshot, an animation and its metrics.
"""),
    parameters("""
SEED = 0  # episode seed: one seed, one rollout
"""),
    code("""
import gymnasium as gym
from IPython.display import HTML

import mixedtraffic
from mixedtraffic.policies import GapOpening
from mixedtraffic.viz import plots, run_rollout
from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel
"""),
    md("""
## The environment

`gym.make` builds the merge scenario. The action is a tuple with one meta-action per AV
(0 LANE_LEFT, 1 IDLE, 2 LANE_RIGHT, 3 FASTER, 4 SLOWER); the observation is a tuple with one
array per AV.
"""),
    code("""
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive"})
observations, info = env.reset(seed=SEED)
print(env.action_space)
print(len(observations), "observations of shape", observations[0].shape)
"""),
    md("""
`env.unwrapped.scene()` is the traffic as numpy arrays, the same snapshot the rewards and the
safety mask read. A scripted policy maps it to actions.
"""),
    code("""
scene = env.unwrapped.scene()
policy = GapOpening()  # the AV behind the merging car drops back to open a gap, the ones ahead clear
actions = policy(scene)
observations, reward, terminated, truncated, info = env.step(actions)
print("actions:", [mixedtraffic.ACTIONS[a] for a in actions])
print("per-AV rewards:", [round(r, 3) for r in info["agents_rewards"]])
print("mission:", info["mission"])
"""),
    md("""
## One recorded episode

`run_rollout` plays a whole seeded episode and keeps every simulation frame, the actions, the
reward terms and the safety scores.
"""),
    code("""
rollout = run_rollout(env, GapOpening(), seed=SEED)
rollout.metrics()
"""),
    code("""
plots.plot_frame(rollout, index=0);
"""),
    code("""
plots.plot_frame(rollout, index=-1);
"""),
    md("The animation follows the mission vehicle (press play; no ffmpeg needed)."),
    code("""
HTML(plots.animation_html(plots.animate_rollout(rollout)))
"""),
    md("""
## Try it

Pick another policy or seed and press **Run**. `gap-opening` is what good cooperation looks like;
`yielding` simply slows down near the merging car; `blocking` AVs tailgate and leave no gap.
"""),
    code("""
RolloutPanel(PanelSettings(policy="gap-opening", behaviour="aggressive"), controls=("policy", "seed"))
"""),
    md("""
## Exercises

1. Run the `blocking` policy with seeds 0 to 4. In how many episodes does the merge fail?
2. Change `"behaviour"` to `"conservative"`. Does the blocking policy still make the merge fail?
3. Read `info["agents_crashed"]` and `info["crashed"]` after an episode: which vehicles crashed, in what order?
"""),
]

NOTEBOOKS["01-scenarios-and-human-drivers"] = [
    md("""
# 01 · Scenarios and human drivers

The method behind it: [docs/method.md](../docs/method.md), section 1 (traffic: IDM, MOBIL and the presets).

**Learning goals**
- know the two scenarios, merge and exit, and what the mission vehicle must do in each;
- read the three behaviour presets (IDM + MOBIL parameters) and graded aggressiveness;
- see what the parameters do: aggressive drivers keep shorter gaps and change lanes more.
"""),
    parameters("""
EPISODES = 1 if SMOKE else 3  # episodes per preset for the gap and lane-change measures
SEED = 0
"""),
    code("""
import gymnasium as gym
import numpy as np

from mixedtraffic import behaviours
from mixedtraffic.policies import KeepHeadway
from mixedtraffic.viz import plots, run_rollout
from mixedtraffic.viz.traffic import lane_changes, time_gaps
from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel
"""),
    md("""
## Two scenarios

In **merge** the mission HV starts on an on-ramp and must reach a highway lane before the
merge lane ends. In **exit** it starts in the left lane and must reach the exit lane on the right.
"""),
    code("""
for scenario in ("merge", "exit"):
    env = gym.make(f"mixedtraffic/{scenario}-v0", config={"behaviour": "mixed"})
    plots.plot_frame(run_rollout(env, KeepHeadway(), seed=SEED, substeps=False), index=0)
"""),
    md("""
## Behaviour presets

IDM sets the speed (time gap T, minimum gap d0, acceleration a_max, comfortable braking
a_des); MOBIL decides lane changes (politeness p, incentive threshold Δa_th, safe braking b_safe).
"""),
    code("""
names = ["politeness", "min_acc_gain", "max_braking_imposed", "time_gap", "min_gap", "acc_max", "comfort_decel"]
print(f"{'':14}" + "".join(f"{n:>20}" for n in names))
for preset in behaviours.PRESETS.values():
    print(f"{preset.name:14}" + "".join(f"{getattr(preset, n):>20g}" for n in names))
"""),
    md("""
**Graded aggressiveness** interpolates from conservative (0) to aggressive (1), separately for
the lateral (MOBIL) and the longitudinal (IDM) parameters.
"""),
    code("""
behaviours.graded(lateral=0.5, longitudinal=0.0)
"""),
    md("""
## What the parameters do

Drive the AVs with a plain headway keeper and measure, for each preset, the HVs' time gaps to
their leader and their lane changes.
"""),
    code("""
gaps, changes = {}, {}
for name in behaviours.PRESETS:
    env = gym.make("mixedtraffic/merge-v0", config={"behaviour": name})
    runs = [run_rollout(env, KeepHeadway(), seed=SEED + k) for k in range(EPISODES)]
    gaps[name] = np.concatenate([time_gaps(r, name) for r in runs])
    changes[name] = sum(lane_changes(r, name) for r in runs) / EPISODES
    print(f"{name:13} median time gap {np.median(gaps[name]):.2f} s, {changes[name]:.0f} lane changes per episode")
"""),
    code("""
plots.metric_bars(
    {name: {"time gap [s]": plots.mean_interval(g)} for name, g in gaps.items()},
    ylabel="time gap to the leader [s]", title="mean HV time gap (95 % CI)",
);
"""),
    md("""
## Try it

Choose a preset or `graded` with its two levels, and watch the HVs. Aggressive lateral levels
make them weave; aggressive longitudinal levels make them tailgate.
"""),
    code("""
RolloutPanel(
    PanelSettings(policy="keep-headway", behaviour="graded", lateral=1.0, longitudinal=0.0),
    controls=("scenario", "behaviour", "lateral", "longitudinal", "seed"),
)
"""),
    md("""
## Exercises

1. Measure time gaps for `behaviours.graded(lateral=0, longitudinal=x)` with x in 0, 0.5, 1 (pass
   the dict `{"lateral": 0, "longitudinal": x}` as `behaviour`). Is the median gap monotonic in x?
2. Which parameter keeps conservative drivers in their lane here: p, Δa_th or b_safe?
   Build a `DriverBehaviour` that differs from conservative in only one of them and count lane changes.
3. In exit, how does the `"mixed"` traffic colour the vehicles? Count the presets in one episode.
"""),
]

NOTEBOOKS["02-svo-and-reward-terms"] = [
    md("""
# 02 · The SVO reward and its terms

The method behind it: [docs/method.md](../docs/method.md), section 4 (the SVO reward).

Each AV i gets its own reward R_i = cos φ · r_i + sin φ · [social terms]. The social value
orientation angle φ sets how much the AV cares about the others: φ = 0 is egoistic,
φ = 90° purely altruistic.

**Learning goals**
- read the reward's formula from the object itself;
- decompose an episode's rewards into their terms;
- see how φ weighs a cooperative and an uncooperative episode;
- write a reward term of your own.
"""),
    parameters("""
SEED = 0
"""),
    code("""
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
from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel
"""),
    code("""
print(default_reward())
"""),
    md("""
## Decomposition

`info["reward_terms"]` holds every term's value per AV and step: `ego/<term>` add up to `ego`
(r_i), `social/<term>` to `social`, and `svo` is R_i.
"""),
    code("""
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive"})
yielding = run_rollout(env, Yielding(), seed=SEED, substeps=False)
plots.reward_decomposition(yielding, agent=0);
"""),
    md("""
## What φ rewards

A scripted policy does not read its reward, so the same two episodes can be scored at every φ:
R(φ) = cos φ · Σ ego + sin φ · Σ social. With a large φ the AVs are paid for the traffic
around them, including the merging driver.
"""),
    code("""
gap_opening = run_rollout(env, GapOpening(), seed=SEED, substeps=False)
blocking = run_rollout(env, Blocking(), seed=SEED, substeps=False)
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
"""),
    md("""
Read the curves before you trust a reward: does the episode in which the mission succeeds
earn more? At φ = 0 it does not: slowing down to open a gap costs the cooperative AVs their
speed term, and the blocking AVs, which keep their speed, earn the most. As φ grows, the social
sum takes over. It pays the mean utility of the vehicles around the AV (`average=True`: having
many HVs near earns nothing by itself) and a mission bonus w = 200 to the mission vehicle's
**AV follower**, the AV that held the traffic back to open the gap (`MissionBonus(credit=
"follower")`). So from a moderate φ on, the cooperative episodes earn far more. Whether
cooperation pays is a property of the reward's weights and of who gets the credit, not of φ
alone, and it is what a learned AV will optimise: with the paper's plain form (sums, the bonus
paid to every AV near the merging car, `social_sum(average=False, mission_exponent=1,
mission_credit="nearby")`) blocking out-earned gap opening even at φ = 45°, because an AV
alongside the merging car collects the bonus and the one that dropped back is too far to.
`python benchmarks/cooperation.py` measures these returns over many seeds.
"""),
    md("""
## A term of your own

A term is a small frozen dataclass with a `name` and `__call__(ctx, agent)`. This one penalises
harsh braking (deceleration above 3 m/s²); it joins the ego utility.
"""),
    code("""
@dataclass(frozen=True, repr=False)
class HarshBraking(RewardTerm):
    threshold: float = 3.0  # [m/s²]
    name: str = "harsh_braking"

    def __call__(self, ctx: RewardContext, agent: int) -> float:
        return float(-ctx.acceleration[ctx.agent_slot(agent)] > self.threshold)


reward = SVOReward.from_degrees(45, ego=default_ego_utility() - 0.5 * HarshBraking())
print(reward)
"""),
    code("""
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive", "reward": reward})
rollout = run_rollout(env, Yielding(), seed=SEED, substeps=False)
print("harsh braking per step, av_0:", rollout.term_series(0)["ego/harsh_braking"])
plots.reward_decomposition(rollout, agent=0);
"""),
    md("""
## Try it

φ changes the reward, not what a scripted policy does: watch the decomposition's balance move.
"""),
    code("""
RolloutPanel(PanelSettings(phi_degrees=0), controls=("policy", "phi", "seed"), animate=False)
"""),
    md("""
## Exercises

1. Which terms make the gap between the curves? Compare the decompositions of `gap_opening` and `blocking`.
2. Change the mission bonus weight w with
   `SVOReward.from_degrees(45, social=social_sum(mission_weight=w))` (from `mixedtraffic.rewards`;
   the default is 200) and rerun the episodes with that reward. Below which w does the
   gap-opening episode stop earning more? And with `social_sum(mission_credit="nearby")`?
3. Write a `Comfort` term that penalises `|acceleration|` linearly, and check its values in the decomposition.
"""),
]

NOTEBOOKS["03-aggressiveness"] = [
    md("""
# 03 · Why cooperation matters more with aggressive drivers

Aggressive human drivers keep short gaps and never yield, so the merging driver finds no room
unless the AVs make some. Here the AVs are the shipped learned policies, **social** (φ = 45°)
and **egoistic** (φ = 0°), both trained by `mixedtraffic train` over mixed human drivers, beside
scripted references: **gap-opening** AVs (the one behind the merging car drops back, the ones
ahead clear the way), **yielding** AVs (slow down near the merging car) and **blocking** AVs
(close the gaps).

**Learning goals**
- measure mission failure and crash rates across behaviours, with confidence intervals;
- compare the gap between cooperative and uncooperative AVs from conservative to aggressive HVs;
- tell an effect from noise: how many episodes a difference needs.
"""),
    parameters("""
EPISODES = 1 if SMOKE else 8  # episodes per (behaviour, policy) pair
SEED = 0
THRESHOLD = 1.5  # [s] safety mask for all AVs (0 = off)
"""),
    code("""
from mixedtraffic import checkpoints
from mixedtraffic.policies import Blocking, GapOpening, Yielding
from mixedtraffic.viz import plots
from mixedtraffic.viz.compare import compare_policies, share_table
from mixedtraffic.viz.widgets import DEFAULT_LEARNED, PanelSettings, RolloutPanel

social, egoistic = checkpoints.pretrained("merge-social"), checkpoints.pretrained("merge-egoistic")
POLICIES = {"social": social, "egoistic": egoistic, "gap-opening": GapOpening(), "yielding": Yielding(),
            "blocking": Blocking()}
"""),
    code("""
rows = compare_policies(POLICIES, behaviours=("conservative", "moderate", "aggressive"),
                        episodes=EPISODES, seed=SEED, threshold=THRESHOLD)
len(rows)
"""),
    code("""
plots.metric_bars(share_table(rows, "mission_failed"), ylabel="mission failed [%]",
                  title=f"mission failure, {EPISODES} episodes per bar (95 % Wilson CI)");
"""),
    code("""
plots.metric_bars(share_table(rows, "crash"), ylabel="episodes with a crash [%]", title="crashes (any vehicle)");
"""),
    md("""
Reading the bars: with aggressive HVs nobody leaves a gap, so the mission depends on what the
AVs do. Gap-opening AVs make room and the merge succeeds; blocking AVs make it fail; the mask
keeps crashes rare for all of them. The learned pair had a small training budget (300
episodes) on an earlier version of the environment (`mixedtraffic/checkpoints/README.md`):
on the demo's 40 aggressive merges (`mixedtraffic demo`, seeds 100000–100039, mask on) the
social AVs failed 75 % [60, 86] of the merges and the egoistic ones 97.5 % [87, 99.6], gap-opening
AVs 17.5 % [9, 32] and blocking ones 100 %, with no crash in any of the 160 episodes. The social
AVs cooperate a little; the scripted reference shows how much room is left. Look at the whiskers before calling any difference real.
The whiskers are 95 % intervals: with few episodes per bar, overlapping whiskers mean "not yet
shown". Raise `EPISODES` in the parameters cell to narrow them.
"""),
    md("""
## Graded aggressiveness

The learned pair along the graded scale, from conservative (0) to aggressive (1) on both
axes at once.
"""),
    code("""
graded_rows = compare_policies({"social": social, "egoistic": egoistic}, behaviours=(0.0, 0.5, 1.0),
                               episodes=EPISODES, seed=SEED, threshold=THRESHOLD)
plots.metric_bars(share_table(graded_rows, "mission_failed"), ylabel="mission failed [%]",
                  title="mission failure vs aggressiveness level");
"""),
    md("""
## Try it

Set the human drivers, then compare `social (merge)` and `egoistic (merge)` (or the scripted
`yielding` and `blocking`) on the same seed.
"""),
    code("""
RolloutPanel(PanelSettings(policy=DEFAULT_LEARNED, behaviour="aggressive"),
             controls=("policy", "behaviour", "lateral", "longitudinal", "seed"))
"""),
    md("""
## Exercises

1. Which axis matters more for the merge: lateral or longitudinal aggressiveness? Compare
   `{"lateral": 1, "longitudinal": 0}` with `{"lateral": 0, "longitudinal": 1}`.
2. Repeat the comparison in the exit scenario (`scenario="exit"`). Is the pattern the same?
3. The paper's performance gain is PG = C(egoistic) − C(social). Compute a mission-failure
   version of it per behaviour from `share_table` and check that it grows with aggressiveness.
"""),
]

NOTEBOOKS["04-safety-mask"] = [
    md("""
# 04 · The safety mask

The method behind it: [docs/method.md](../docs/method.md), section 6 (the prioritizer, Algorithms 2 and 3).

Before an AV acts, the safety prioritizer predicts a few seconds of driving under each of its
five meta-actions and scores each by its time to collision (TTC = gap / closing speed). Actions
scoring below the threshold are removed, and an unsafe choice is replaced.

**Learning goals**
- compute TTC scores on a hand-built scene and read which actions the mask removes;
- follow the mask's interventions during an episode;
- measure crashes with and without the mask;
- know what the mask does during training: explore among safe actions, learn from the unsafe ones.
"""),
    parameters("""
EPISODES = 2 if SMOKE else 10  # random-AV episodes per behaviour, with and without the mask
SEED = 0
THRESHOLD = 1.5  # [s]
"""),
    code("""
import gymnasium as gym

from mixedtraffic.policies import Yielding
from mixedtraffic.safety import ACTION_NAMES, SafetyMask
from mixedtraffic.scene import AV, HV, make_scene
from mixedtraffic.viz import plots, run_rollout
from mixedtraffic.viz.compare import compare_policies, share_table
from mixedtraffic.viz.traffic import RandomPolicy
from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel
"""),
    md("""
## TTC on a hand-built scene

An AV at 25 m/s in lane 0 (the left lane), a slower car (20 m/s) 25 m ahead in the same lane,
and a car alongside in lane 1.
"""),
    code("""
scene = make_scene([[0, 0], [25, 0], [1, 4]], speed=[25, 20, 25], kind=[AV, HV, HV], lanes_count=2)
assessment = SafetyMask(threshold=THRESHOLD).evaluate(scene)
for action, score, safe in zip(ACTION_NAMES, assessment.scores[0], assessment.mask[0], strict=True):
    print(f"{action:10} TTC {score:6.2f} s  {'safe' if safe else 'REMOVED'}")
"""),
    md("""
The lane change into the car alongside scores 0, and so does speeding up. Keeping the speed,
the 20 m gap shrinks by 5 m/s to 5 m at the end of the 3 s horizon: TTC = 5 m / 5 m/s = 1 s,
below the threshold. There is no lane to the left, so
LANE_LEFT acts as IDLE. Braking is the safe way out.

## Interventions during an episode

Yielding AVs brake to open a gap. The mask predicts that the HV behind reacts like a cautious
driver (`others="reactive"`: it keeps its speed for 0.5 s, then brakes at most 3.5 m/s²), so a
yielding AV may brake in front of a tailgater; the mask replaces SLOWER only when that follower
is too close or too fast to stop in comfort. Vehicles ahead and beside keep the plain TTC test.
With `others="constant"` (the paper's constant-speed prediction) the same tailgater would make
nearly every SLOWER unsafe, and the mask would forbid yielding.
"""),
    code("""
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive"})
mask = SafetyMask(threshold=THRESHOLD, target_speeds=(10.0, 15.0, 20.0, 25.0, 30.0))
rollout = run_rollout(env, Yielding(), seed=SEED, mask=mask, substeps=False)
for record in rollout.steps:
    for intervention in record.interventions:
        print(f"t = {record.time:4.1f} s  {intervention}")
"""),
    code("""
plots.safety_scores(rollout, agent=0);
"""),
    md("""
## Crashes with and without the mask

Random AVs are the hardest test: they change lanes into cars and brake in front of them.
"""),
    code("""
rows = []
for threshold in (0.0, THRESHOLD):
    rows += compare_policies({"random": RandomPolicy(SEED)}, behaviours=("conservative", "moderate", "aggressive"),
                             episodes=EPISODES, seed=SEED, threshold=threshold)
for row in rows:
    row["mask"] = f"TTC ≥ {row['threshold']} s" if row["threshold"] else "no mask"
plots.metric_bars(share_table(rows, "av_crash", series="mask"), ylabel="episodes with an AV crash [%]",
                  title=f"random AVs, {EPISODES} episodes per bar (95 % Wilson CI)");
"""),
    md("""
## The mask during training

At test time (above) the mask replaces an unsafe action by the safe one the policy prefers
most. During training (`mixedtraffic/learning/dqn.py`, Algorithm 3) it does two things more:

1. **Exploration stays among the safe actions.** The learner proposes an action: a random one
   with probability ε, otherwise its greedy one. If the proposal is unsafe, the executed action
   is drawn the same way among the safe actions only. So the AV never tries an unsafe action
   to find out what happens.
2. **The unsafe proposal is still learned from.** The pair (s, a_unsafe) goes into the replay
   buffer with the reward r_unsafe = −5 and a terminal next state, so its target is just −5:

   `y = r_unsafe`  (no bootstrapping from s')

   The network learns that the action is bad without the AV ever taking it.

`docs/method.md` (section 6) states both rules with the test-time one.
"""),
    md("""
## Try it

Move the threshold: 0 turns the mask off; a large threshold removes more actions.
"""),
    code("""
RolloutPanel(PanelSettings(threshold=THRESHOLD), controls=("policy", "behaviour", "threshold", "seed"))
"""),
    md("""
## Exercises

1. In the hand-built scene, move the slow car to 35 m ahead. Which actions become safe again? Why not FASTER?
2. Plot the crash rate of random AVs against the threshold (0, 0.5, 1, 1.5, 3 s). Where does it flatten?
3. A large threshold is safe but costly: measure the yielding AVs' mission failures at 1.5 s and at 3 s.
"""),
]

NOTEBOOKS["05-semi-sequential-training"] = [
    md("""
# 05 · Semi-sequential training: one network, a rotating learner

The method behind it: [docs/method.md](../docs/method.md), section 5 (double DQN, semi-sequential training).

All AVs share one Q-network. Training them all at once makes each AV's world move
under its feet. Semi-sequential training keeps it still: one AV, the **learner**, acts and
learns with the live weights w⁺; the other AVs, its **partners**, drive with a **frozen copy**
w⁻. Every `rotation_steps` env steps the copy catches up (w⁻ ← w⁺) and the learner role passes
to the next AV.

**Learning goals**
- run `mixedtraffic train`'s training loop from a notebook on a small budget, with live progress;
- see the learner rotation and the frozen copy in a real run;
- compare your network with the shipped checkpoint on the same seeded test episodes.
"""),
    parameters("""
EPISODES = 6 if SMOKE else 120  # training budget [episodes]
ROTATION_STEPS = 10 if SMOKE else 300  # [env steps] between syncs w⁻ ← w⁺ and learner rotations
DQN = {"prefill_episodes": 1, "batch_size": 8} if SMOKE else {"prefill_episodes": 10}  # SafeDQN overrides
HUMANS = 6 if SMOKE else 18  # HVs, the mission vehicle included
DURATION = 5.0 if SMOKE else 20.0  # [s] episode length
TEST_EPISODES = 2 if SMOKE else 20  # test episodes per policy
SEED = 0
OUT = os.path.join(os.environ.get("MIXEDTRAFFIC_OUT", "runs"), "05")  # the run folder
"""),
    code("""
import csv
import shutil
from pathlib import Path

import torch

from mixedtraffic import checkpoints
from mixedtraffic.learning.config import TrainingConfig
from mixedtraffic.learning.training import run_training
from mixedtraffic.metrics import evaluate
from mixedtraffic.viz import plots
from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel, register_policy
"""),
    md("""
## A small training run

`TrainingConfig` holds everything a run depends on; `mixedtraffic train` builds the same object
from its options. Here: social AVs (φ = 45°) with the safety mask, over mixed human drivers.
"""),
    code("""
config = TrainingConfig(scenario="merge", behaviour="mixed", phi_degrees=45, humans=HUMANS,
                        duration=DURATION, episodes=EPISODES, rotation_steps=ROTATION_STEPS,
                        checkpoint_every=max(1, EPISODES // 2), seed=SEED, dqn=DQN)
config
"""),
    md("""
The bar shows episodes, ε, the mean return of the last 20 episodes, the crash share of the
last 100 and env steps per second. The run folder gets `episodes.csv`, a resumable
`checkpoint/` and the `final/` checkpoint.
"""),
    code("""
shutil.rmtree(OUT, ignore_errors=True)  # a fresh run folder
trainer = run_training(config, OUT)
model = trainer.model
print(f"{model.completed_episodes} episodes, {model.num_timesteps} env steps, {trainer.syncs} syncs w⁻ ← w⁺")
"""),
    md("""
## The learner rotation

Each line of `episodes.csv` names the AV that learned in that episode. The role moves on after
each sync, at the next episode start, so that one episode's transitions belong to one AV.
"""),
    code("""
with open(Path(OUT) / "episodes.csv") as handle:
    log = list(csv.DictReader(handle))
episode = [int(row["episode"]) for row in log]
plots.learning_curves({"learner AV": (episode, [int(row["learner"]) for row in log])}, ylabel="learner AV index");
"""),
    code("""
plots.learning_curves({"training return": (episode, [float(row["return"]) for row in log])},
                      smooth=min(10, len(log)), ylabel="return of the learner AV");
"""),
    md("""
## The frozen copy

The partners' network w⁻ is a copy of w⁺ taken at the last sync; w⁺ has moved on since.
`trainer.sync()` is what the rotation callback calls.
"""),
    code("""
def distance(a, b):
    return float((torch.nn.utils.parameters_to_vector(a.parameters())
                  - torch.nn.utils.parameters_to_vector(b.parameters())).norm())

print(f"|w⁺ − w⁻| = {distance(model.q_net, trainer.frozen_network):.4f} (learner AV now: {trainer.learner})")
trainer.sync()
print(f"after sync: |w⁺ − w⁻| = {distance(model.q_net, trainer.frozen_network):.4f}")
"""),
    md("""
## Compare with the shipped checkpoints

The package ships social and egoistic checkpoints trained by `mixedtraffic train`; each folder
records the command that made it.
"""),
    code("""
print((checkpoints.pretrained_path("merge-social") / "COMMAND.txt").read_text())
"""),
    code("""
test = {"behaviour": "aggressive", "humans_count": HUMANS, "duration": DURATION, "safety": {"threshold": 1.5}}
policies = {"yours (social)": model, "shipped social": checkpoints.pretrained("merge-social"),
            "shipped egoistic": checkpoints.pretrained("merge-egoistic")}
reports = {name: evaluate(policy, "mixedtraffic/merge-v0", test, TEST_EPISODES, seed=100_000)
           for name, policy in policies.items()}
for name, report in reports.items():
    print(f"{name:17} {report}")
"""),
    code("""
table = {metric: {name: (e.value, e.low, e.high) for name, e in
                  ((name, getattr(report, attribute)) for name, report in reports.items())}
         for metric, attribute in (("C: crash", "crash"), ("MF: mission failed", "mission_failure"))}
plots.metric_bars(table, ylabel="% of test episodes",
                  title=f"aggressive HVs, {TEST_EPISODES} test episodes per bar (95 % Wilson CI)");
"""),
    md("""
With few test episodes the whiskers are wide: overlapping bars mean "not shown yet", not
"equal". Your run and the shipped one differ in budget (see `checkpoints/README.md`).

## Try it

Your network joins the policy chooser under its own name.
"""),
    code("""
register_policy("yours (notebook 05)", lambda: model)
RolloutPanel(PanelSettings(policy="yours (notebook 05)", behaviour="aggressive",
                           config={"humans_count": HUMANS, "duration": DURATION}),
             controls=("policy", "behaviour", "seed"))
"""),
    md("""
## Exercises

1. Train again with `share_experience=True` in the `TrainingConfig`: the partners' transitions
   go into the buffer too. Does the return curve rise sooner on the same budget?
2. Set `ROTATION_STEPS` to 50, then to 5000. What does the learner plot show, and which run
   is steadier?
3. Continue this run for more episodes: raise `episodes` in the config and call
   `run_training(config, OUT, resume=True)`. Where does it restart from?
4. Train an egoistic run (`phi_degrees=0`) and compare its MF with your social one. How many
   test episodes separate them?
"""),
]

NOTEBOOKS["06-replay-with-rerun"] = [
    md("""
# 06 · Replay a rollout with rerun

[rerun](https://rerun.io) records a rollout to a `.rrd` file that you can scrub through frame by
frame: the road, every vehicle with its velocity, each AV's speed, reward terms and safety
scores, and a log of actions, mask interventions, crashes and the mission.

**Learning goals**
- record a rollout to a file and know what it holds;
- replay it in the notebook, and in the native viewer;
- find the moment the mask intervened and read why.
"""),
    parameters("""
SEED = 0
OUT_DIR = os.environ.get("MIXEDTRAFFIC_OUT", "rollouts")  # where the .rrd files go
"""),
    code("""
from pathlib import Path

import gymnasium as gym

from mixedtraffic.cli import main as mixedtraffic_cli
from mixedtraffic.policies import Yielding
from mixedtraffic.safety import SafetyMask
from mixedtraffic.viz.rerun import entity_rows, event_log, record_rollout, show
"""),
    code("""
env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive"})
path = Path(OUT_DIR) / f"merge-yielding-seed{SEED}.rrd"
mask = SafetyMask(threshold=1.5, target_speeds=(10.0, 15.0, 20.0, 25.0, 30.0))
rollout = record_rollout(env, Yielding(), path, seed=SEED, mask=mask)
print(path, f"{path.stat().st_size / 1e6:.1f} MB", rollout.metrics())
"""),
    md("""
## What is in the file

Entities are paths: `world/...` for the 2D view, `speed/<av>`, `reward/<av>/<term>` and
`safety/<av>/<action>` for the time series, `events` for the log. Each row is one logged instant.
"""),
    code("""
rows = entity_rows(path)
for entity in sorted(rows):
    if entity.startswith(("/world", "/events", "/speed", "/reward/av_0", "/safety/av_0")):
        print(f"{entity:32} {rows[entity]:4d} rows")
"""),
    code("""
for time, level, text in event_log(path):
    if level != "INFO" or text.startswith("mission"):
        print(f"{time:5.1f} s {level:5} {text}")
"""),
    md("""
## Replay in the notebook

The viewer opens with the road on the left and the time series on the right. Drag the time
cursor, click a vehicle, pick another AV's tab.

*No internet in the room?* The viewer's web assets come from `app.rerun.io` by default. Set
`RERUN_NOTEBOOK_ASSET=inline` (assets embedded in the notebook) or `RERUN_NOTEBOOK_ASSET=serve-local`
(a local asset server) in the environment before starting Jupyter.
"""),
    code("""
show(path)
"""),
    md("""
## Replay in the native viewer

From a terminal: `mixedtraffic replay rollouts/merge-yielding-seed0.rrd`. Here we only print the
command it runs (`--dry-run`).
"""),
    code("""
mixedtraffic_cli(["replay", str(path), "--dry-run"])
"""),
    md("""
## Exercises

1. Record the `Blocking` policy on the same seed and open both files: where does the mission fail?
2. Find the first intervention in the event log, then the `safety/av_*` plots at that time:
   which action's TTC fell below the threshold?
3. Record with `substeps=False`. How much smaller is the file, and what do you lose when scrubbing?
"""),
]


NOTEBOOKS["07-adaptation-and-transfer"] = [
    md("""
# 07 · Adaptation and transfer: running the studies of paper §9

The paper's claims are statistical: a policy trained in one situation is tested in many, and
many training runs are compared. `mixedtraffic.experiments` writes each study as a list of
independent *jobs* (train, then test), runs them on a process pool or a Ray cluster, and turns
the finished ones into tables, figures and a markdown report.

**Learning goals**
- see how a study becomes a list of jobs, and what a budget (`smoke`, `course`, `paper`) changes;
- read the committed results of the comparison (H3), sensitivity (H1) and adaptation (H2)
  studies, and judge what a small budget can and cannot show;
- rerun a small piece of the adaptation matrix (H2) and of the transfer study live, and resume it.
"""),
    parameters("""
RESULTS = "../results"  # the committed reports (course budget, see results/README.md)
OUT = os.path.join(os.environ.get("MIXEDTRAFFIC_OUT", "runs"), "07")  # where the live sweeps write
BUDGET = "smoke"  # live sweeps: "smoke" (seconds), "course" (about an hour per study)
WORKERS = 2  # local processes
"""),
    code("""
import csv
import json
from pathlib import Path

from IPython.display import Image, display

from mixedtraffic.experiments import adaptation, transfer
from mixedtraffic.experiments.commands import study_budget
from mixedtraffic.experiments.sweep import run_jobs
from mixedtraffic.viz import plots
"""),
    md("""
## A study is a list of jobs

The adaptation study (H2) trains one agent in each of the 8 (scenario, behaviour) pairs and
tests each agent in all 8. A budget is a frozen dataclass: print it to see what it spends.
"""),
    code("""
budget = study_budget("adaptation", BUDGET)
jobs = adaptation.jobs(budget)
RESULTS, OUT = Path(RESULTS), Path(OUT)
print(budget)
print(len(jobs), "jobs:", [job.name for job in jobs])
print("each tests in:", [s["name"] for s in jobs[0].kwargs["situations"]])
"""),
    md("""
## The committed results

`results/` holds the reports of the comparison, sensitivity and adaptation studies, run at the
`course` budget on a 2-core machine. Look at the episode counts and the widths of the intervals
before you read anything into a difference.
"""),
    code("""
table = RESULTS / "comparison" / "comparison.csv"
if table.exists():
    for row in csv.DictReader(table.open()):
        print(f"{row['approach']:>19} {row['behaviour']:>12}  C {float(row['C']):5.1f} %"
              f"  MF {float(row['MF']):5.1f} %  DT {float(row['DT']):5.0f} m")
    display(Image(str(RESULTS / "comparison" / "comparison_C.png")))
else:
    print("no committed comparison results in", RESULTS)
"""),
    code("""
figure = RESULTS / "sensitivity" / "sensitivity_1d_PG_safety.png"
if figure.exists():
    display(Image(str(figure)))
"""),
    md("""
The committed adaptation study (H2), if it is there: A_error of each training pair (rows)
tested in each pair (columns), on a log colour scale. The diagonal is training = test.
"""),
    code("""
figure = RESULTS / "adaptation" / "adaptation_A_error.png"
if figure.exists():
    display(Image(str(figure)))
else:
    print("no committed adaptation results in", RESULTS)
"""),
    md("""
## A piece of the adaptation matrix, live

Run two of the eight training pairs now. The matrix has blank rows for the pairs that have not
run yet; a later sweep into the same folder fills them in.
"""),
    code("""
folder = OUT / "adaptation"
run_jobs(jobs[:2], folder, workers=WORKERS, progress=False)
found = adaptation.matrices(folder, budget)
plots.adaptation_matrix(found["A_error"], adaptation.PAIRS, metric="A_error [%]", log=True);
"""),
    md("""
Run the same jobs again: the sweep finds their `result.json` and skips them. That is how an
interrupted study resumes.
"""),
    code("""
again = run_jobs(jobs[:2], folder, workers=WORKERS, progress=False)
print("skipped:", again.skipped)
"""),
    md("""
## Transfer to the merge, live

T1 learns the merge from scratch, T2 after plain highway driving (egoistic reward, no mission
term), T3 after the exit scenario. At the smoke budget the curves are a few points long: the
point is the mechanics, not the result.
"""),
    code("""
transfer_budget = study_budget("transfer", BUDGET)
merge_tasks = [job for job in transfer.jobs(transfer_budget) if job.name.split("_")[0] in ("T1", "T2", "T3")]
folder = OUT / "transfer"
run_jobs(merge_tasks, folder, workers=WORKERS, progress=False)
print(transfer.aggregate(folder, transfer_budget).split("![")[0])
"""),
    code("""
curves = json.loads((folder / "transfer.json").read_text())["curves"]
plots.learning_curves({task: (runs[0]["episode"], runs[0]["return"]) for task, runs in curves.items()},
                      xlabel="target-phase episode", ylabel="training return");
"""),
    md("""
## Exercises

1. Print `study_budget("adaptation", "course")`. How many env steps does the whole course study
   take? At the training speed you saw in notebook 05, how long is that on your machine?
2. Run the remaining six adaptation jobs into the same folder and redraw the matrix. Is the
   diagonal darker than the rest? With how many test episodes per cell?
3. In the committed comparison table, find a pair of approaches whose C intervals do not
   overlap. If there is none, how many test episodes would you need to separate 10 % from 20 %?
"""),
]


def build(name: str, cells: list[tuple[str, str]]) -> nbformat.NotebookNode:
    notebook = new_notebook()
    for kind, source in cells:
        if kind == "md":
            notebook.cells.append(new_markdown_cell(source))
        else:
            cell = new_code_cell(source)
            if kind == "parameters":
                cell.metadata["tags"] = ["parameters"]
            notebook.cells.append(cell)
    notebook.metadata["kernelspec"] = {
        "display_name": "Python 3",
        "language": "python",
        "name": "python3",
    }
    notebook.metadata["language_info"] = {"name": "python"}
    for k, cell in enumerate(notebook.cells):
        cell["id"] = f"{name[:2]}-{k:02d}"  # stable ids: regenerating gives the same file
    return notebook


def main() -> None:
    for name, cells in NOTEBOOKS.items():
        nbformat.write(build(name, cells), HERE / f"{name}.ipynb")
        print(f"wrote notebooks/{name}.ipynb")


if __name__ == "__main__":
    main()
