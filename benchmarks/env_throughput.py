"""Environment throughput: stock highway-v0 vs MixedTrafficEnv with ``fast`` off and on.

All run in this one process, on the same seeds and the same random actions, at the env's default
configuration (4 controlled vehicles, 18 others, 2 lanes, 15 Hz simulation, 1 Hz policy). It
prints the fast path's one-off cost (compiling its numba kernels, or loading them from numba's
cache, on the first step of a fresh process), steps/s and the ratios, the fast env with its
default safety mask on (a separate cost), the same comparison on 3 lanes, a per-phase breakdown
(simulation, observation, reward) of the fast path, the fast path's cost per step and per
vehicle-frame at 22, 44, 88 and 176 vehicles and at 1, 4, 8 and 16 AVs (at a fixed density: 6
lanes, 13 m spawn spacing), and whether the fast path was bit-identical to the reference on this
machine for a few seeded episodes (printed, not asserted: the contract is events identical and
states within 1e-6, see ``tests/test_sim.py``).

Each configuration runs three interleaved rounds and keeps its best, so that other load on the
machine hurts all alike; compare the ratios rather than the absolute figures. Our env runs
without its safety mask in the comparison (stock has none).

Run: ``python benchmarks/env_throughput.py [--steps 200]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers highway-v0)
import numpy as np

import mixedtraffic  # noqa: F401  (registers mixedtraffic/merge-v0)

_DEFAULTS = mixedtraffic.MixedTrafficEnv.default_config()
CONTROLLED, OTHERS, LANES = (
    _DEFAULTS["controlled_vehicles"],
    _DEFAULTS["humans_count"],
    _DEFAULTS["lanes_count"],
)
FREQUENCIES = {"simulation_frequency": 15, "policy_frequency": 1}


def stock_env(lanes: int = LANES) -> gym.Env:
    """highway-v0, multi-agent, with full nested config dicts (gym.make replaces nested dicts)."""
    config = {
        "controlled_vehicles": CONTROLLED,
        "vehicles_count": OTHERS,
        "lanes_count": lanes,
        "duration": 20,
        **FREQUENCIES,
        "observation": {
            "type": "MultiAgentObservation",
            "observation_config": {"type": "Kinematics", "vehicles_count": 10},
        },
        "action": {
            "type": "MultiAgentAction",
            "action_config": {"type": "DiscreteMetaAction"},
        },
    }
    return gym.make("highway-v0", config=config)


def our_env(
    fast: bool,
    humans: int = OTHERS,
    dense: bool = False,
    lanes: int = LANES,
    safety: bool = False,
    agents: int = CONTROLLED,
) -> gym.Env:
    """Our merge env; ``dense``: 6 lanes and 13 m spawn spacing, so that 176 vehicles fit;
    ``safety``: keep the default safety mask (else off, as stock highway-v0 has none)."""
    config = {
        "controlled_vehicles": agents,
        "humans_count": humans,
        "lanes_count": 6 if dense else lanes,
        "spawn_spacing": 13.0 if dense else 25.0,
        "duration": 20,
        **FREQUENCIES,
        "fast": fast,
    }
    if not safety:
        config["safety"] = None
    return gym.make("mixedtraffic/merge-v0", config=config)


def run(env: gym.Env, steps: int, seed: int = 0, agents: int = CONTROLLED) -> float:
    """Steps per second over ``steps`` random multi-agent steps (resets included)."""
    rng = np.random.default_rng(seed)
    episode = 0
    env.reset(seed=seed)
    start = time.perf_counter()
    for _ in range(steps):
        action = tuple(int(a) for a in rng.integers(5, size=agents))
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            episode += 1
            env.reset(seed=seed + episode)
    return steps / (time.perf_counter() - start)


def timed(totals: dict[str, float], name: str, function: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        start = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            totals[name] += time.perf_counter() - start

    return wrapper


def phases(steps: int) -> None:
    """Per-phase cost of one fast step [ms]."""
    env = our_env(fast=True)
    inner: Any = env.unwrapped
    totals: dict[str, float] = defaultdict(float)
    inner._simulate = timed(totals, "simulation (15 frames)", inner._simulate)
    inner.scene = timed(totals, "scene snapshot", inner.scene)
    define_spaces, reset = inner.define_spaces, inner._reset

    def define_spaces_timed() -> None:  # reset() builds a new observation model
        define_spaces()
        model = inner._observation_model
        model.observe = timed(totals, "observation", model.observe)

    def reset_timed() -> None:  # _reset() picks the reward function
        reset()
        inner.reward_function = timed(totals, "reward", inner.reward_function)

    inner.define_spaces, inner._reset = define_spaces_timed, reset_timed
    totals.clear()
    rate = run(env, steps)
    total = 1000 / rate
    print(f"\nfast path, per step ({total:.2f} ms in all):")
    accounted = 0.0
    for name, seconds in totals.items():
        ms = 1000 * seconds / steps
        accounted += ms
        print(f"  {name:<24s} {ms:7.3f} ms  {100 * ms / total:5.1f} %")
    rest = total - accounted
    print(f"  {'other (info, events, resets)':<24s} {rest:7.3f} ms  {100 * rest / total:5.1f} %")
    env.close()


def scaling(steps: int) -> None:
    """Fast-path cost per step and per vehicle-frame as the traffic and the number of AVs grow."""
    frames = FREQUENCIES["simulation_frequency"]
    print(
        "\nfast path vs vehicle count and AV count (6 lanes, 13 m spawn spacing: a fixed density);"
    )
    print("µs per vehicle-frame of the whole step, and of its simulation alone:")
    print(
        f"  {'vehicles':>8s} {'AVs':>4s} {'steps/s':>9s} {'ms/step':>9s} {'µs/vehicle-frame':>17s} "
        f"{'simulation':>11s}"
    )
    cases = [(total, CONTROLLED) for total in (22, 44, 88, 176)] + [
        (22, agents) for agents in (1, 8, 16)
    ]
    for total, agents in cases:
        env = our_env(fast=True, humans=total - agents, dense=True, agents=agents)
        inner: Any = env.unwrapped
        totals: dict[str, float] = defaultdict(float)
        inner._simulate = timed(totals, "simulation", inner._simulate)
        rate = run(env, steps, agents=agents)
        ms = 1000 / rate
        simulation = 1e6 * totals["simulation"] / steps / total / frames
        print(
            f"  {total:8d} {agents:4d} {rate:9.1f} {ms:9.2f} {1000 * ms / total / frames:17.1f} "
            f"{simulation:11.1f}"
        )
        env.close()


_FIRST_STEP = """
import time
start = time.perf_counter()
import gymnasium as gym
import mixedtraffic
imported = time.perf_counter()
env = gym.make("mixedtraffic/merge-v0", config={"fast": True, "safety": None})
env.reset(seed=0)
made = time.perf_counter()
env.step((1,) * env.unwrapped.config["controlled_vehicles"])
first = time.perf_counter()
env.step((1,) * env.unwrapped.config["controlled_vehicles"])
print(first - made - (time.perf_counter() - first), made - imported)
"""


def first_call() -> None:
    """The fast path's one-off cost: the first step of a fresh process, less a later step's cost.

    Once with an empty numba cache (the kernels compile), then from the cache it filled (they load).
    """
    with tempfile.TemporaryDirectory() as cache:
        environment = {**os.environ, "NUMBA_CACHE_DIR": cache}
        costs = []
        for _ in range(2):
            result = subprocess.run(
                [sys.executable, "-c", _FIRST_STEP],
                env=environment,
                capture_output=True,
                text=True,
                check=True,
            )
            costs.append(float(result.stdout.split()[0]))
    print(
        f"compile, first call: {costs[0]:.2f} s (numba compiles the kernels), {costs[1]:.2f} s "
        "from numba's cache"
    )


def _states(env: gym.Env) -> tuple[np.ndarray, list[Any]]:
    """The vehicles' positions, speeds and headings, and their discrete state."""
    vehicles = env.unwrapped.road.vehicles
    floats = np.array([[*v.position, v.speed, v.heading] for v in vehicles], dtype=float)
    events = [(v.lane_index, v.target_lane_index, bool(v.crashed)) for v in vehicles]
    return floats, events


def identical(steps: int = 15) -> None:
    """Whether the fast path gave the reference's states bit for bit, on a few seeded episodes."""
    print(f"\nfast vs reference (fast=False) on this machine, {steps} policy steps per episode:")
    for scenario, behaviour, seed in (
        ("merge", "mixed", 0),
        ("merge", "aggressive", 1),
        ("exit", "mixed", 2),
    ):
        envs = [
            gym.make(
                f"mixedtraffic/{scenario}-v0",
                config={
                    "fast": fast,
                    "behaviour": behaviour,
                    "terminate_on": "never",
                    "duration": 1000,
                },
            )
            for fast in (False, True)
        ]
        rng = np.random.default_rng(seed)
        for env in envs:
            env.reset(seed=seed)
        worst, same_events = 0.0, True
        for _ in range(steps):
            action = tuple(int(a) for a in rng.integers(5, size=CONTROLLED))
            for env in envs:
                env.step(action)
            (plain, plain_events), (fast, fast_events) = (_states(env) for env in envs)
            same_events &= plain_events == fast_events
            if plain.shape == fast.shape:
                worst = max(worst, float(np.abs(plain - fast).max(initial=0.0)))
        verdict = "bit-identical" if worst == 0 and same_events else f"max |difference| {worst:.1e}"
        print(
            f"  {scenario:5s} {behaviour:10s} seed {seed}: {verdict}, events "
            f"{'same' if same_events else 'DIFFER'}"
        )
        for env in envs:
            env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="steps per fast run")
    args = parser.parse_args()
    slow_steps = max(20, args.steps // 5)
    first_call()
    envs = {
        "stock": stock_env(),
        "plain": our_env(fast=False),
        "fast": our_env(fast=True),
        "fast+safety": our_env(fast=True, safety=True),
        "stock 3 lanes": stock_env(lanes=3),
        "fast 3 lanes": our_env(fast=True, lanes=3),
    }
    best = dict.fromkeys(envs, 0.0)
    for _ in range(3):  # interleaved rounds, best of each: robust to other load on the machine
        for name, env in envs.items():
            best[name] = max(
                best[name], run(env, args.steps if name.startswith("fast") else slow_steps)
            )
    stock, plain, fast = best["stock"], best["plain"], best["fast"]
    print(
        f"{CONTROLLED} controlled + {OTHERS} others, {LANES} lanes, 15 Hz simulation, 1 Hz policy"
    )
    print(f"  stock highway-v0        {stock:8.1f} steps/s")
    print(f"  mixedtraffic fast=False {plain:8.1f} steps/s")
    print(f"  mixedtraffic fast=True  {fast:8.1f} steps/s")
    print(f"  fast / stock            {fast / stock:8.1f} x")
    print(f"  fast / fast=False       {fast / plain:8.1f} x")
    print(f"  fast=True, default safety mask on {best['fast+safety']:8.1f} steps/s")
    stock3, fast3 = best["stock 3 lanes"], best["fast 3 lanes"]
    print(
        f"  3 lanes: stock {stock3:.1f}, fast {fast3:.1f} steps/s, fast / stock "
        f"{fast3 / stock3:.1f} x"
    )
    for env in envs.values():
        env.close()
    phases(args.steps)
    scaling(max(20, args.steps // 2))
    identical()


if __name__ == "__main__":
    main()
