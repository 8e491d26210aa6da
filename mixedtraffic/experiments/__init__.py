"""Experiments of paper §9 as sweeps of independent jobs (see :mod:`.sweep`); the studies by
name, their budgets and reports (:mod:`.studies`).

The studies import learning, evaluation and viz inside the functions that run them: the command
line's parser imports this package for the study names and budgets, and must not load torch,
highway-env or matplotlib.
"""

from mixedtraffic.experiments.studies import STUDIES, run_study, study_budget, write_report
from mixedtraffic.experiments.sweep import Job, SweepReport, load_result, run_jobs

__all__ = [
    "STUDIES",
    "Job",
    "SweepReport",
    "load_result",
    "run_jobs",
    "run_study",
    "study_budget",
    "write_report",
]
