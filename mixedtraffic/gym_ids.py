"""The gymnasium ids of the two scenarios, registered when ``mixedtraffic`` is imported.

Registration names the env's class by its path (``mixedtraffic.env:MixedTrafficEnv``), so that
importing the package (and parsing the command line) does not import highway-env; ``gym.make``
does.
"""

from __future__ import annotations

__all__ = ["SCENARIO_IDS", "register_envs"]

SCENARIO_IDS = {"merge": "mixedtraffic/merge-v0", "exit": "mixedtraffic/exit-v0"}
"""The gymnasium id of each scenario."""


def register_envs() -> None:
    """Register ``mixedtraffic/merge-v0`` and ``mixedtraffic/exit-v0`` (once)."""
    from gymnasium.envs.registration import register, registry

    for scenario, env_id in SCENARIO_IDS.items():
        if env_id not in registry:
            register(
                id=env_id,
                entry_point="mixedtraffic.env:MixedTrafficEnv",
                kwargs={"scenario": scenario},
            )
