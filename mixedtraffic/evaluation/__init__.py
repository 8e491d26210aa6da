"""Evaluation, paper §8: the one rollout loop, episode records, statistics and metrics.

- :mod:`~mixedtraffic.evaluation.rollout`: :func:`run_rollout` plays one seeded episode of a
  policy, applies the safety mask where asked and records it. Of Algorithm 3's two rules
  (:mod:`mixedtraffic.safety.selection`) a Q-network policy selects among the safe actions by Q
  (``select_action``) and any other policy's unsafe actions are replaced (``replace_unsafe``);
  outside the loop ``safety.SafeActions`` replaces them for any env user, and ``SafeDQN``
  selects by Q while it trains.
- :mod:`~mixedtraffic.evaluation.records`: the :class:`Rollout` it records and
  :func:`episode_record`, the §8 :class:`EpisodeRecord` of one episode (``Rollout.metrics()`` is a
  few of its fields).
- :mod:`~mixedtraffic.evaluation.metrics`: :func:`evaluate` runs seeded test episodes and
  reports C, MF and DT with 95 % intervals; PG_safety, PG_efficiency, A_error and the aggregates
  over training seeds.

Evaluation takes a policy (:mod:`mixedtraffic.policies`) and never imports
:mod:`mixedtraffic.learning`.
"""

from mixedtraffic.evaluation.metrics import (
    Estimate,
    EvaluationReport,
    across_seeds,
    adaptation_error,
    efficiency_gain,
    evaluate,
    max_distance,
    mean_interval,
    run_episode,
    safety_gain,
    wilson_interval,
)
from mixedtraffic.evaluation.records import (
    EpisodeRecord,
    Frame,
    Rollout,
    StepRecord,
    episode_record,
)
from mixedtraffic.evaluation.rollout import run_rollout

__all__ = [
    "EpisodeRecord",
    "Estimate",
    "EvaluationReport",
    "Frame",
    "Rollout",
    "StepRecord",
    "across_seeds",
    "adaptation_error",
    "efficiency_gain",
    "episode_record",
    "evaluate",
    "max_distance",
    "mean_interval",
    "run_episode",
    "run_rollout",
    "safety_gain",
    "wilson_interval",
]
