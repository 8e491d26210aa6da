"""Recorded rollouts, under the name the viewers use: see :mod:`mixedtraffic.evaluation.rollout`
(the loop and its records) and :mod:`mixedtraffic.policies` (the policy protocol)."""

from mixedtraffic.evaluation.rollout import (
    CLASS_COLOURS,
    Frame,
    Rollout,
    StepRecord,
    check_observation,
    run_rollout,
    vehicle_class,
)
from mixedtraffic.policies.protocol import (
    Policy,
    PolicyInput,
    PredictPolicy,
    ScenePolicy,
    as_policy,
)

__all__ = [
    "CLASS_COLOURS",
    "Frame",
    "Policy",
    "PolicyInput",
    "PredictPolicy",
    "Rollout",
    "ScenePolicy",
    "StepRecord",
    "as_policy",
    "check_observation",
    "run_rollout",
    "vehicle_class",
]
