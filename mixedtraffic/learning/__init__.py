"""Learning, paper §6: SafeDQN (double DQN with the safety prioritizer of §7) and
semi-sequential multi-agent training on stable-baselines3.

- :class:`SafeDQN` (``dqn.py``): double-Q target, Algorithm 3 masked exploration and
  prediction, unsafe pairs ``(s, a_unsafe, r_unsafe, done)`` in replay, balanced replay,
  buffer pre-filling;
- :class:`SemiSequentialTrainer` (``semi_sequential.py``): one network shared by all AVs, the
  learner rotating, the partners driven by a frozen copy;
- ``extractors.py``: Conv3D (VelocityMap history), Conv2D (stacked frames), MLP (kinematics);
- ``checkpoints.py``, ``training.py``, ``commands.py``: saving, the training run behind
  ``mixedtraffic train`` and ``mixedtraffic evaluate``.
"""

from mixedtraffic.learning.dqn import PAPER_HYPERPARAMETERS, SafeDQN
from mixedtraffic.learning.extractors import (
    KinematicsMLP,
    StackedConv2D,
    VelocityMapConv3D,
    extractor_for,
)
from mixedtraffic.learning.replay import BalancedReplayBuffer
from mixedtraffic.learning.semi_sequential import (
    FrozenPartners,
    RotationCallback,
    SemiSequentialTrainer,
)
from mixedtraffic.learning.training_view import PartnerTransition, TrainingView

__all__ = [
    "PAPER_HYPERPARAMETERS",
    "BalancedReplayBuffer",
    "FrozenPartners",
    "KinematicsMLP",
    "PartnerTransition",
    "RotationCallback",
    "SafeDQN",
    "SemiSequentialTrainer",
    "StackedConv2D",
    "TrainingView",
    "VelocityMapConv3D",
    "extractor_for",
]
