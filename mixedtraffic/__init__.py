"""mixedtraffic: multi-agent RL for cooperative autonomous driving in mixed-autonomy traffic.

Importing the package registers the gymnasium ids ``mixedtraffic/merge-v0`` and
``mixedtraffic/exit-v0``. The names below are imported on first use, so that ``import
mixedtraffic`` (and ``mixedtraffic --help``) stays light.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

from mixedtraffic._version import __version__
from mixedtraffic.gym_ids import SCENARIO_IDS, register_envs

if TYPE_CHECKING:
    from mixedtraffic.env.config import paper_setup
    from mixedtraffic.env.core import ACTIONS, MixedTrafficEnv
    from mixedtraffic.scene import Scene, make_scene
    from mixedtraffic.traffic.behaviours import (
        AGGRESSIVE,
        CONSERVATIVE,
        MODERATE,
        PAPER_AGGRESSIVE,
        DriverBehaviour,
        HumanDriver,
        graded,
        preset,
    )
    from mixedtraffic.views.parallel import MixedTrafficParallelEnv

register_envs()

_LAZY = {
    **dict.fromkeys(
        ("AGGRESSIVE", "CONSERVATIVE", "MODERATE", "PAPER_AGGRESSIVE", "DriverBehaviour",
         "HumanDriver", "graded", "preset"),
        "mixedtraffic.traffic.behaviours",
    ),
    **dict.fromkeys(("ACTIONS", "MixedTrafficEnv", "paper_setup"), "mixedtraffic.env"),
    **dict.fromkeys(("Scene", "make_scene"), "mixedtraffic.scene"),
}  # fmt: skip


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'mixedtraffic' has no attribute {name!r}")


def parallel_env(
    scenario: str = "merge", config: dict[str, Any] | None = None, **kwargs: Any
) -> MixedTrafficParallelEnv:
    """A PettingZoo ParallelEnv view of the scenario (see :mod:`mixedtraffic.views`)."""
    from mixedtraffic.views.parallel import MixedTrafficParallelEnv

    return MixedTrafficParallelEnv(scenario=scenario, config=config, **kwargs)


__all__ = [
    "ACTIONS",
    "AGGRESSIVE",
    "CONSERVATIVE",
    "MODERATE",
    "PAPER_AGGRESSIVE",
    "SCENARIO_IDS",
    "DriverBehaviour",
    "HumanDriver",
    "MixedTrafficEnv",
    "Scene",
    "__version__",
    "graded",
    "make_scene",
    "paper_setup",
    "parallel_env",
    "preset",
]
