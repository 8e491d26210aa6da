"""Learning, paper §6: SafeDQN (double DQN with the safety prioritizer of §7) and
semi-sequential multi-agent training on stable-baselines3.

- :class:`SafeDQN` (``dqn.py``): double-Q target, Algorithm 3 masked exploration and
  prediction, unsafe pairs ``(s, a_unsafe, r_unsafe, done)`` in replay, balanced replay,
  buffer pre-filling;
- :class:`SemiSequentialTrainer` (``semi_sequential.py``): one network shared by all AVs, the
  learner rotating, the partners driven by a frozen copy;
- ``extractors.py``: Conv3D (VelocityMap history), Conv2D (stacked frames), MLP (kinematics);
- ``training_config.py``, ``checkpoint_io.py``, ``training_run.py``: the run configuration,
  writing and reading checkpoints, and the training run behind ``mixedtraffic train``
  (:mod:`mixedtraffic.cli.learning`).

The learner's env view (:class:`~mixedtraffic.views.TrainingView`) lives in
:mod:`mixedtraffic.views`; it is named here too, since training is what it serves.

Names are imported on first use, so that ``import mixedtraffic.learning`` does not load torch.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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
    from mixedtraffic.learning.training_config import TrainingConfig
    from mixedtraffic.views.training import PartnerTransition, TrainingView

_HOMES = {  # name -> submodule; imported on first use (torch and SB3 are slow to import)
    "PAPER_HYPERPARAMETERS": "dqn",
    "SafeDQN": "dqn",
    "KinematicsMLP": "extractors",
    "StackedConv2D": "extractors",
    "VelocityMapConv3D": "extractors",
    "extractor_for": "extractors",
    "BalancedReplayBuffer": "replay",
    "FrozenPartners": "semi_sequential",
    "RotationCallback": "semi_sequential",
    "SemiSequentialTrainer": "semi_sequential",
    "PartnerTransition": "mixedtraffic.views.training",
    "TrainingView": "mixedtraffic.views.training",
    "TrainingConfig": "training_config",
}


def __getattr__(name: str) -> Any:
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    home = _HOMES[name]
    return getattr(import_module(home if "." in home else f"{__name__}.{home}"), name)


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
    "TrainingConfig",
    "TrainingView",
    "VelocityMapConv3D",
    "extractor_for",
]
