"""Views of the multi-agent env, paper §6: one learner, training, PettingZoo.

- :mod:`~mixedtraffic.views.learner`: :class:`LearnerView`, one AV as a single-agent env;
- :mod:`~mixedtraffic.views.training`: :class:`TrainingView`, the learner view with what
  training needs (the training-time mask rule);
- :mod:`~mixedtraffic.views.parallel`: :class:`MixedTrafficParallelEnv`, the PettingZoo view.
"""

from __future__ import annotations

from mixedtraffic.views.learner import IDLE, LearnerView, PartnerPolicy, idle_partners, meta_action
from mixedtraffic.views.parallel import MixedTrafficParallelEnv
from mixedtraffic.views.training import PartnerTransition, TrainingView

__all__ = [
    "IDLE",
    "LearnerView",
    "MixedTrafficParallelEnv",
    "PartnerPolicy",
    "PartnerTransition",
    "TrainingView",
    "idle_partners",
    "meta_action",
]
