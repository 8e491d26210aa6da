"""AV policies: the one policy protocol and the scripted baselines.

- :mod:`~mixedtraffic.policies.protocol`: :class:`Policy` (``act(state: PolicyInput) -> actions``),
  :class:`PredictPolicy` for learned models and :func:`as_policy`, which turns a scripted
  callable, a model or a Policy into a Policy;
- :mod:`~mixedtraffic.policies.scripted`: scripted AVs (``policy(scene) -> actions``) a notebook
  compares learned ones with.
"""

from mixedtraffic.policies.protocol import (
    Policy,
    PolicyInput,
    PredictPolicy,
    ScenePolicy,
    as_policy,
    is_learned,
)
from mixedtraffic.policies.scripted import (
    BY_NAME,
    Blocking,
    DrivingFast,
    Escorting,
    GapOpening,
    KeepHeadway,
    Yielding,
    accepted_gap,
    leader_gaps,
)

__all__ = [
    "BY_NAME",
    "Blocking",
    "DrivingFast",
    "Escorting",
    "GapOpening",
    "KeepHeadway",
    "Policy",
    "PolicyInput",
    "PredictPolicy",
    "ScenePolicy",
    "Yielding",
    "accepted_gap",
    "as_policy",
    "is_learned",
    "leader_gaps",
]
