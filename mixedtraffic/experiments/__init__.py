"""Experiments of paper §9 as sweeps of independent jobs (see :mod:`.sweep`); the studies by
name, their budgets and reports (:mod:`.studies`)."""

from mixedtraffic.experiments.studies import STUDIES, run_study, study_budget, write_report
from mixedtraffic.experiments.sweep import Job, SweepReport, load_result, run_jobs

__all__ = ["STUDIES", "Job", "SweepReport", "load_result", "run_jobs", "run_study", "study_budget", "write_report"]
