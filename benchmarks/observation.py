"""Benchmark: cost of the VelocityMap observation (paper §4) per agent per step.

Builds random highway scenes with 4 AVs and 22 vehicles in all (the paper's |I| = 4, |H| = 18),
times ``observe`` of :class:`~mixedtraffic.observations.velocity_map.VelocityMap` and of the
kinematics
vector observation on the same scenes, and prints milliseconds per agent per step and their
ratio. Target (issue 4): VelocityMap under 0.5 ms per agent per step.

Run: ``python benchmarks/observation.py [--steps 2000]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from mixedtraffic.observations import KinematicsObservation, ObservationModel
from mixedtraffic.observations.velocity_map import VelocityMap
from mixedtraffic.scene import AV, HV, MISSION, Scene, make_scene


def random_scenes(count: int, agents: int = 4, vehicles: int = 22, seed: int = 0) -> list[Scene]:
    """Scenes with ``vehicles`` cars over 3 lanes of a 600 m stretch, ``agents`` of them AVs.

    :param count: number of scenes
    :param agents: AVs per scene
    :param vehicles: vehicles per scene, AVs and the mission vehicle included
    :param seed: random seed
    """
    rng = np.random.default_rng(seed)
    kinds = np.full(vehicles, HV)
    kinds[:agents] = AV
    kinds[agents] = MISSION
    scenes = []
    for _ in range(count):
        x = np.sort(rng.uniform(0.0, 600.0, vehicles))
        y = 4.0 * rng.integers(0, 3, vehicles) + rng.normal(0.0, 0.3, vehicles)
        speed = rng.uniform(18.0, 30.0, vehicles)
        scenes.append(make_scene(np.stack([x, y], axis=1), speed, rng.permutation(kinds)))
    return scenes


def ms_per_agent_step(model: ObservationModel, scenes: list[Scene]) -> float:
    """Mean wall time of ``observe`` per agent per step [ms]."""
    model.reset(scenes[0])
    for scene in scenes[:50]:  # warm-up
        model.observe(scene)
    model.reset(scenes[0])
    start = time.perf_counter()
    for scene in scenes:
        model.observe(scene)
    elapsed = time.perf_counter() - start
    return 1e3 * elapsed / (len(scenes) * scenes[0].agents.size)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="scenes (steps) to time")
    args = parser.parse_args()
    scenes = random_scenes(args.steps)
    velocity_map = VelocityMap()
    kinematics = KinematicsObservation()
    vm_ms = ms_per_agent_step(velocity_map, scenes)
    kin_ms = ms_per_agent_step(kinematics, scenes)
    print(
        f"scenes: {len(scenes)} steps, 4 AVs, 22 vehicles; VelocityMap shape {velocity_map.shape}"
    )
    print(f"VelocityMap            {vm_ms:.4f} ms per agent per step (target < 0.5)")
    print(f"KinematicsObservation  {kin_ms:.4f} ms per agent per step")
    print(f"ratio VelocityMap / Kinematics: {vm_ms / kin_ms:.1f}x")


if __name__ == "__main__":
    main()
