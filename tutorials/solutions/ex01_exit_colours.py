"""Notebook 01, exercise 3: how does ``"mixed"`` traffic colour the vehicles in exit?

With ``behaviour="mixed"`` every HV draws one of the three presets uniformly; the scenario paints
each vehicle by what it is (``mixedtraffic.traffic.scenarios.BEHAVIOUR_COLOURS``): aggressive HVs
red,
moderate ones amber, conservative ones blue, the AVs green and the mission HV magenta. Read the
colours from the env's own vehicles and count the presets after one reset (vehicles neither
enter nor leave during an episode).

Exit, seed 0, default traffic (18 HVs, the mission HV included): 5 aggressive, 7 moderate and
5 conservative HVs, 4 AVs and the mission HV.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.evaluation.rollout import vehicle_class

ORDER = ("aggressive", "moderate", "conservative", "av", "mission")


def colour_counts(
    seed: int = 0, config: dict[str, Any] | None = None, scenario: str = "exit"
) -> dict[str, tuple[int, tuple[int, int, int]]]:
    """``{vehicle class: (count, RGB colour)}`` of one episode's vehicles, as the env paints them.

    :raises ValueError: if two vehicles of one class have different colours
    """
    env = gym.make(f"mixedtraffic/{scenario}-v0", config={"behaviour": "mixed", **(config or {})})
    try:
        env.reset(seed=seed)
        unwrapped: Any = env.unwrapped
        found: dict[str, tuple[int, tuple[int, int, int]]] = {}
        for vehicle in unwrapped.road.vehicles:
            name = vehicle_class(vehicle, unwrapped)
            colour = tuple(int(c) for c in vehicle.color)
            count, seen = found.get(name, (0, colour))
            if seen != colour:
                raise ValueError(f"class {name!r} has two colours: {seen} and {colour}")
            found[name] = (count + 1, colour)  # type: ignore[assignment]
    finally:
        env.close()
    return dict(
        sorted(
            found.items(), key=lambda item: ORDER.index(item[0]) if item[0] in ORDER else len(ORDER)
        )
    )


def main() -> None:
    counts = colour_counts(seed=0)
    for name, (count, colour) in counts.items():
        print(f"{name:13} {count:2d} vehicles, colour RGB {colour}")
    presets = sum(count for name, (count, _) in counts.items() if name not in ("av", "mission"))
    print(f"{presets} HVs drawn from the presets, plus the mission HV")


if __name__ == "__main__":
    main()
