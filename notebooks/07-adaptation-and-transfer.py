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
# # 07 · Adaptation and transfer: running the studies of paper §9
#
# The paper's claims are statistical: a policy trained in one situation is tested in many, and
# many training runs are compared. `mixedtraffic.experiments` writes each study as a list of
# independent *jobs* (train, then test), runs them on a process pool or a Ray cluster, and turns
# the finished ones into tables, figures and a markdown report.
#
# **Learning goals**
# - see how a study becomes a list of jobs, and what a budget (`smoke`, `course`, `paper`) changes;
# - read the committed results of the comparison (H3), sensitivity (H1) and adaptation (H2)
#   studies, and judge what a small budget can and cannot show;
# - rerun a small piece of the adaptation matrix (H2) and of the transfer study live, and resume it.

# %% tags=["parameters"]
import os

SMOKE = os.environ.get("MIXEDTRAFFIC_SMOKE") == "1"  # the test suite sets it: tiny budgets
RESULTS = "../results"  # the committed reports (see results/README.md)
OUT = os.path.join(os.environ.get("MIXEDTRAFFIC_OUT", "runs"), "07")  # where the live sweeps write
BUDGET = "smoke"  # live sweeps: "smoke" (seconds), "course" (about an hour per study)
WORKERS = 2  # local processes

# %%
import csv
import json
from pathlib import Path

from IPython.display import Image, display

from mixedtraffic.experiments import adaptation, study_budget, transfer
from mixedtraffic.experiments.sweep import run_jobs
from mixedtraffic.viz import plots

# %% [markdown]
# ## A study is a list of jobs
#
# The adaptation study (H2) trains one agent in each of the 8 (scenario, behaviour) pairs and
# tests each agent in all 8. A budget is a frozen dataclass: print it to see what it spends.

# %%
budget = study_budget("adaptation", BUDGET)
jobs = adaptation.jobs(budget)
RESULTS, OUT = Path(RESULTS), Path(OUT)
print(budget)
print(len(jobs), "jobs:", [job.name for job in jobs])
print("each tests in:", [s["name"] for s in jobs[0].kwargs["situations"]])

# %% [markdown]
# ## The committed results
#
# `results/` holds the reports of the comparison and sensitivity studies at the `course` budget
# (the first two figures; `results/full-method/` has them again at the paper's 10,000 episodes),
# and the adaptation study with the paper's network (below). Look at the episode counts and the
# widths of the intervals before you read anything into a difference.

# %%
table = RESULTS / "comparison" / "comparison.csv"
if table.exists():
    for row in csv.DictReader(table.open()):
        print(f"{row['approach']:>19} {row['behaviour']:>12}  C {float(row['C']):5.1f} %"
              f"  MF {float(row['MF']):5.1f} %  DT {float(row['DT']):5.0f} m")
    display(Image(str(RESULTS / "comparison" / "comparison_C.png")))
else:
    print("no committed comparison results in", RESULTS)

# %%
figure = RESULTS / "sensitivity" / "sensitivity_1d_PG_safety.png"
if figure.exists():
    display(Image(str(figure)))

# %% [markdown]
# The committed adaptation study (H2): each training pair (rows) tested in each pair (columns);
# the diagonal is training = test. It was re-run with the paper's network (VelocityMap + Conv3D,
# double DQN with the prioritizer, 18 HVs) at 1,000 episodes per training, two seeds, 50 test
# episodes per cell (`results/velocity-map-1000/`); the figures are the means over the seeds.
#
# **A_error** (paper §8) scores a policy in one test situation by its crashes and by the
# distance it did not travel: A_error = 2/3 · C + 1/3 · 100 · (1 − DT / DT_max), in %, with C the
# crash rate [%], DT the mean distance travelled and DT_max = speed limit × episode duration.
# 0 is a policy that never crashes and always drives at the limit; lower is better. It leaves the
# mission out, so the second figure shows MF, the share of episodes whose human did not merge or
# exit.
#
# What the figures show: crashes stay at 0–7 % in every cell (the mask), so A_error is set by the
# distance, which depends on the test pair more than on the training; the diagonal is the best
# row in none of the 8 columns, and mixed training is not the best-adapting: **H2 is not shown at
# this budget**. The mission tells more: agents trained in the exit fail the merge more often and
# the other way round (same-scenario minus cross-scenario MF −29.3 and −18.9 pp for the two seeds,
# an interval over two seeds that still includes zero).

# %%
study = RESULTS / "velocity-map-1000" / "adaptation"
for name in ("adaptation_A_error.png", "adaptation_MF.png"):
    if (study / name).exists():
        display(Image(str(study / name)))
    else:
        print("no committed adaptation results in", study)

# %% [markdown]
# ## A piece of the adaptation matrix, live
#
# Run two of the eight training pairs now. The matrix has blank rows for the pairs that have not
# run yet; a later sweep into the same folder fills them in.
#
# What to expect at the `smoke` budget: each agent trains 2 episodes and is tested on 1 episode
# per cell. Both agents start from the same initial network (seed 0) and have barely moved from
# it, so the two rows come out the same: this run shows the mechanics (jobs, result files,
# resume), not H2. With longer training the rows differ: the committed figures above come from
# 1,000 episodes per pair.

# %%
folder = OUT / "adaptation"
run_jobs(jobs[:2], folder, workers=WORKERS, progress=True)
found = adaptation.matrices(folder, budget)
plots.adaptation_matrix(found["A_error"], adaptation.PAIRS, metric="A_error [%]", log=True);

# %% [markdown]
# Run the same jobs again: the sweep finds their `result.json` and skips them. That is how an
# interrupted study resumes.

# %%
again = run_jobs(jobs[:2], folder, workers=WORKERS, progress=False)
print("skipped:", again.skipped)

# %% [markdown]
# ## Transfer to the merge, live
#
# T1 learns the merge from scratch, T2 after plain highway driving (egoistic reward, no mission
# term), T3 after the exit scenario. At the smoke budget each run has a couple of episodes, so
# the curves are a few points long and every merge fails: the point is the mechanics, not the
# result. In the table, T4–T6 (transfer to the exit) did not run here, so their cells are nan;
# "steps to target" is nan where a run never reached the from-scratch run's final return.

# %%
transfer_budget = study_budget("transfer", BUDGET)
merge_tasks = [
    job for job in transfer.jobs(transfer_budget) if job.name.split("_")[0] in ("T1", "T2", "T3")
]
folder = OUT / "transfer"
run_jobs(merge_tasks, folder, workers=WORKERS, progress=True)
print(transfer.aggregate(folder, transfer_budget).split("![")[0])

# %%
curves = json.loads((folder / "transfer.json").read_text())["curves"]
plots.learning_curves(
    {task: (runs[0]["episode"], runs[0]["return"]) for task, runs in curves.items()},
    xlabel="target-phase episode",
    ylabel="training return",
);

# %% [markdown]
# ## Exercises
#
# 1. Print `study_budget("adaptation", "course")`. How many env steps does the whole course study
#    take? At the training speed you saw in notebook 05, how long is that on your machine?
# 2. Run the remaining six adaptation jobs into the same folder and redraw the matrix. Is the
#    diagonal darker than the rest? With how many test episodes per cell?
# 3. In the committed comparison table, find a pair of approaches whose C intervals do not
#    overlap. If there is none, how many test episodes would you need to separate 10 % from 20 %?
