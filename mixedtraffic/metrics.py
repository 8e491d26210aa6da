"""The evaluation metrics of paper §8, under their first name: see :mod:`mixedtraffic.evaluation.metrics`."""

from mixedtraffic.evaluation.metrics import (
    EpisodeRecord,
    Estimate,
    EvaluationReport,
    across_seeds,
    adaptation_error,
    efficiency_gain,
    episode_record,
    evaluate,
    max_distance,
    mean_interval,
    run_episode,
    safety_gain,
    wilson_interval,
)

__all__ = [
    "EpisodeRecord",
    "Estimate",
    "EvaluationReport",
    "across_seeds",
    "adaptation_error",
    "efficiency_gain",
    "episode_record",
    "evaluate",
    "max_distance",
    "mean_interval",
    "run_episode",
    "safety_gain",
    "wilson_interval",
]
