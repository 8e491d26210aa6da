"""Environment throughput: stock highway-v0 vs MixedTrafficEnv with ``fast`` off and on.

All run in this one process, on the same seeds and the same random actions, at the env's default
configuration (4 controlled vehicles, 18 others, 2 lanes, 15 Hz simulation, 1 Hz policy). It
prints steps/s and the ratios, the fast env with its default safety mask on (a separate cost),
the same comparison on 3 lanes, a per-phase breakdown (simulation, observation, reward) of the
fast path, and the fast path's cost per step and per vehicle at 10, 22, 44 and 88 vehicles.

Each configuration runs three interleaved rounds and keeps its best, so that other load on the
machine hurts all alike; compare the ratios rather than the absolute figures. Our env runs
without its safety mask in the comparison (stock has none).

Run: ``python benchmarks/env_throughput.py [--steps 200]``. The equivalence of the two paths is
checked by ``tests/test_fastsim.py``, not here.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import highway_env  # noqa: F401  (registers highway-v0)
import numpy as np

import mixedtraffic  # noqa: F401  (registers mixedtraffic/merge-v0)

_DEFAULTS = mixedtraffic.MixedTrafficEnv.default_config()
CONTROLLED, OTHERS, LANES = _DEFAULTS["controlled_vehicles"], _DEFAULTS["humans_count"], _DEFAULTS["lanes_count"]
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
    fast: bool, humans: int = OTHERS, dense: bool = False, lanes: int = LANES, safety: bool = False
) -> gym.Env:
    """Our merge env; ``dense``: 6 lanes and 13 m spawn spacing, so that 88 vehicles fit;
    ``safety``: keep the default safety mask (else off, as stock highway-v0 has none)."""
    config = {
        "controlled_vehicles": CONTROLLED,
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


def run(env: gym.Env, steps: int, seed: int = 0) -> float:
    """Steps per second over ``steps`` random multi-agent steps (resets included)."""
    rng = np.random.default_rng(seed)
    episode = 0
    env.reset(seed=seed)
    start = time.perf_counter()
    for _ in range(steps):
        action = tuple(int(a) for a in rng.integers(5, size=CONTROLLED))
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
    """Fast-path cost per step and per vehicle as the traffic grows."""
    print("\nfast path vs vehicle count (4 AVs, 6 lanes, 13 m spawn spacing, same road for all):")
    print(f"  {'vehicles':>8s} {'steps/s':>9s} {'ms/step':>9s} {'µs/vehicle/frame':>17s}")
    for total in (10, 22, 44, 88):
        env = our_env(fast=True, humans=total - CONTROLLED, dense=True)
        rate = run(env, steps)
        ms = 1000 / rate
        per_vehicle = 1000 * ms / total / FREQUENCIES["simulation_frequency"]
        print(f"  {total:8d} {rate:9.1f} {ms:9.2f} {per_vehicle:17.1f}")
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="steps per fast run")
    args = parser.parse_args()
    slow_steps = max(20, args.steps // 5)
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
            best[name] = max(best[name], run(env, args.steps if name.startswith("fast") else slow_steps))
    stock, plain, fast = best["stock"], best["plain"], best["fast"]
    print(f"{CONTROLLED} controlled + {OTHERS} others, {LANES} lanes, 15 Hz simulation, 1 Hz policy")
    print(f"  stock highway-v0        {stock:8.1f} steps/s")
    print(f"  mixedtraffic fast=False {plain:8.1f} steps/s")
    print(f"  mixedtraffic fast=True  {fast:8.1f} steps/s")
    print(f"  fast / stock            {fast / stock:8.1f} x")
    print(f"  fast / fast=False       {fast / plain:8.1f} x")
    print(f"  fast=True, default safety mask on {best['fast+safety']:8.1f} steps/s")
    stock3, fast3 = best["stock 3 lanes"], best["fast 3 lanes"]
    print(f"  3 lanes: stock {stock3:.1f}, fast {fast3:.1f} steps/s, fast / stock {fast3 / stock3:.1f} x")
    for env in envs.values():
        env.close()
    phases(args.steps)
    scaling(max(20, args.steps // 2))


if __name__ == "__main__":
    main()
