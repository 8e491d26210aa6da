"""Experiments of paper §9 as sweeps of independent jobs (see :mod:`.sweep`)."""

from mixedtraffic.experiments.sweep import Job, SweepReport, load_result, run_jobs

__all__ = ["Job", "SweepReport", "load_result", "run_jobs"]
