"""mixedtraffic: multi-agent RL for cooperative autonomous driving in mixed-autonomy traffic.

Importing the package registers the gymnasium ids ``mixedtraffic/merge-v0`` and
``mixedtraffic/exit-v0``.
"""

from gymnasium.envs.registration import register, registry

from mixedtraffic._version import __version__
from mixedtraffic.behaviours import (
    AGGRESSIVE,
    CONSERVATIVE,
    MODERATE,
    PAPER_AGGRESSIVE,
    DriverBehaviour,
    HumanDriver,
    graded,
    preset,
)
from mixedtraffic.env import ACTIONS, SCENARIO_IDS, MixedTrafficEnv, paper_setup
from mixedtraffic.scene import Scene, make_scene

for _scenario, _env_id in SCENARIO_IDS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point="mixedtraffic.env:MixedTrafficEnv", kwargs={"scenario": _scenario})


def parallel_env(scenario: str = "merge", config: dict | None = None, **kwargs):
    """A PettingZoo ParallelEnv view of the scenario (see :mod:`mixedtraffic.views`)."""
    from mixedtraffic.views import MixedTrafficParallelEnv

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
