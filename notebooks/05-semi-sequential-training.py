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
# # 05 · Semi-sequential training: one network, a rotating learner
#
# The method behind it: [docs/method.md](../docs/method.md), section 5 (double DQN, semi-sequential
# training).
#
# All AVs share one Q-network. Training them all at once makes each AV's world move
# under its feet. Semi-sequential training keeps it still: one AV, the **learner**, acts and
# learns with the live weights w⁺; the other AVs, its **partners**, drive with a **frozen copy**
# w⁻. Every `rotation_steps` env steps the copy catches up (w⁻ ← w⁺) and the learner role passes
# to the next AV.
#
# **Learning goals**
# - run `mixedtraffic train`'s training loop from a notebook on a small budget, with live progress;
# - see the learner rotation and the frozen copy in a real run;
# - compare your network with the shipped checkpoint on the same seeded test episodes.

# %% tags=["parameters"]
import os

SMOKE = os.environ.get("MIXEDTRAFFIC_SMOKE") == "1"  # the test suite sets it: tiny budgets
EPISODES = 6 if SMOKE else 120  # training budget [episodes]
ROTATION_STEPS = 10 if SMOKE else 300  # [env steps] between syncs w⁻ ← w⁺ and learner rotations
# SafeDQN overrides
DQN = {"prefill_episodes": 1, "batch_size": 8} if SMOKE else {"prefill_episodes": 10}
HUMANS = 6 if SMOKE else 18  # HVs, the mission vehicle included
DURATION = 5.0 if SMOKE else 20.0  # [s] episode length
TEST_EPISODES = 2 if SMOKE else 20  # test episodes per policy
SEED = 0
OUT = os.path.join(os.environ.get("MIXEDTRAFFIC_OUT", "runs"), "05")  # the run folder

# %%
import csv
import shutil
from pathlib import Path

import torch

from mixedtraffic import checkpoints
from mixedtraffic.evaluation.metrics import evaluate
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.learning.training_run import run_training
from mixedtraffic.viz import plots
from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel, register_policy

# %% [markdown]
# ## A small training run
#
# `TrainingConfig` holds everything a run depends on; `mixedtraffic train` builds the same object
# from its options. Here: social AVs (φ = 45°) with the safety mask, over mixed human drivers.

# %%
config = TrainingConfig(scenario="merge", behaviour="mixed", phi_degrees=45, humans=HUMANS,
                        duration=DURATION, episodes=EPISODES, rotation_steps=ROTATION_STEPS,
                        checkpoint_every=max(1, EPISODES // 2), seed=SEED, dqn=DQN)
config

# %% [markdown]
# The bar shows episodes, ε, the mean return of the last 20 episodes, the crash share of the
# last 100 and env steps per second. The run folder gets `episodes.csv`, a resumable
# `checkpoint/` and the `final/` checkpoint.

# %%
shutil.rmtree(OUT, ignore_errors=True)  # a fresh run folder
trainer = run_training(config, OUT)
model = trainer.model
print(
    f"{model.completed_episodes} episodes, {model.num_timesteps} env steps, {trainer.syncs} syncs "
    "w⁻ ← w⁺"
)

# %% [markdown]
# ## The learner rotation
#
# Each line of `episodes.csv` names the AV that learned in that episode. The role moves on after
# each sync, at the next episode start, so that one episode's transitions belong to one AV.

# %%
with open(Path(OUT) / "episodes.csv") as handle:
    log = list(csv.DictReader(handle))
episode = [int(row["episode"]) for row in log]
plots.learning_curves(
    {"learner AV": (episode, [int(row["learner"]) for row in log])}, ylabel="learner AV index"
);

# %%
plots.learning_curves({"training return": (episode, [float(row["return"]) for row in log])},
                      smooth=min(10, len(log)), ylabel="return of the learner AV");


# %% [markdown]
# ## The frozen copy
#
# The partners' network w⁻ is a copy of w⁺ taken at the last sync; w⁺ has moved on since.
# `trainer.sync()` is what the rotation callback calls.

# %%
def distance(a, b):
    return float((torch.nn.utils.parameters_to_vector(a.parameters())
                  - torch.nn.utils.parameters_to_vector(b.parameters())).norm())

print(
    f"|w⁺ − w⁻| = {distance(model.q_net, trainer.frozen_network):.4f} (learner AV now: "
    f"{trainer.learner})"
)
trainer.sync()
print(f"after sync: |w⁺ − w⁻| = {distance(model.q_net, trainer.frozen_network):.4f}")

# %% [markdown]
# ## Compare with the shipped checkpoints
#
# The package ships social and egoistic checkpoints trained by `mixedtraffic train`; each folder
# records the command that made it.

# %%
print((checkpoints.pretrained_path("merge-social") / "COMMAND.txt").read_text())

# %%
test = {
    "behaviour": "aggressive",
    "humans_count": HUMANS,
    "duration": DURATION,
    "safety": {"threshold": 1.5},
}
policies = {"yours (social)": model, "shipped social": checkpoints.pretrained("merge-social"),
            "shipped egoistic": checkpoints.pretrained("merge-egoistic")}
reports = {
    name: evaluate(
        policy, "mixedtraffic/merge-v0", test, TEST_EPISODES, seed=100_000, progress=True
    )
    for name, policy in policies.items()
}
for name, report in reports.items():
    print(f"{name:17} {report}")

# %%
table = {
    metric: {
        name: (e.value, e.low, e.high)
        for name, e in ((name, getattr(report, attribute)) for name, report in reports.items())
    }
    for metric, attribute in (("C: crash", "crash"), ("MF: mission failed", "mission_failure"))
}
plots.metric_bars(table, ylabel="% of test episodes",
                  title=f"aggressive HVs, {TEST_EPISODES} test episodes per bar (95 % Wilson CI)");

# %% [markdown]
# On these 20 aggressive merges (seeds 100000–100019, mask on) the shipped social AVs fail 35 %
# [18.1, 56.7] of the missions and the shipped egoistic ones 95 % [76.4, 99.1], with no crash:
# their whiskers do not overlap, the social network learned to make room. The shipped pair is
# the paper's full method (VelocityMap + Conv3D, 10,000 episodes, about an hour each on 2 cores);
# yours is a kinematics network after 120 episodes, so expect its bar nearer the egoistic one.
# With few test episodes the whiskers are wide: overlapping bars mean "not shown yet", not
# "equal" (`checkpoints/README.md` has the 300-episode tables).
#
# ## Try it
#
# Your network joins the policy chooser under its own name.

# %%
register_policy("yours (notebook 05)", lambda: model)
RolloutPanel(PanelSettings(policy="yours (notebook 05)", behaviour="aggressive",
                           config={"humans_count": HUMANS, "duration": DURATION}),
             controls=("policy", "behaviour", "seed"))

# %% [markdown]
# ## Exercises
#
# 1. Train again with `share_experience=True` in the `TrainingConfig`: the partners' transitions
#    go into the buffer too. Does the return curve rise sooner on the same budget?
# 2. Set `ROTATION_STEPS` to 50, then to 5000. What does the learner plot show, and which run
#    is steadier?
# 3. Continue this run for more episodes: raise `episodes` in the config and call
#    `run_training(config, OUT, resume=True)`. Where does it restart from?
# 4. Train an egoistic run (`phi_degrees=0`) and compare its MF with your social one. How many
#    test episodes separate them?
