"""Benchmark of the paper §7 safety prioritizer (the TTC action mask).

1. Micro-benchmark (no env needed): cost of ``SafetyMask.evaluate`` per policy step for 4 AVs
   among 22 vehicles, constant-speed and IDM prediction.
2. Under aggressive HVs, in the merge and exit scenarios, AVs choose uniformly random
   meta-actions, once without and once with the mask (same seeds). Printed per scenario:
   the share of episodes in which an AV crashed, with a 95% Wilson interval; the reduction
   (target: at least 80% fewer); the mask's cost per step relative to an env step (target:
   under 25%); and the share of AV decisions the mask replaced.

Run: ``python benchmarks/safety.py`` (``--episodes 200`` by default; ``--micro-only`` skips 2).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from mixedtraffic.safety import SafetyMask, apply_safety
from mixedtraffic.scene import AV, HV, MISSION, Scene, make_scene


def random_scene(rng: np.random.Generator, agents: int = 4, vehicles: int = 22) -> Scene:
    """A dense 3-lane highway: ``vehicles`` cars (``agents`` of them AVs) over about 300 m."""
    lanes = rng.integers(0, 3, size=vehicles)
    x = np.sort(rng.uniform(0.0, 300.0, size=vehicles))
    kind = np.full(vehicles, HV)
    kind[rng.choice(vehicles, size=agents, replace=False)] = AV
    kind[np.flatnonzero(kind == HV)[0]] = MISSION
    return make_scene(np.stack([x, 4.0 * lanes], axis=1), rng.uniform(18, 32, vehicles), kind)


def time_per_call(mask: SafetyMask, scenes: list[Scene], repeats: int = 5) -> float:
    """Median over ``repeats`` of the mean time of one ``evaluate`` call [s]."""
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        for scene in scenes:
            mask.evaluate(scene)
        runs.append((time.perf_counter() - start) / len(scenes))
    return float(np.median(runs))


def micro_benchmark() -> None:
    rng = np.random.default_rng(0)
    scenes = [random_scene(rng) for _ in range(200)]
    for others in ("constant", "idm"):
        cost = time_per_call(SafetyMask(others=others), scenes)
        print(f"evaluate, 4 AVs / 22 vehicles, others={others:8s}: {1e3 * cost:.3f} ms per step")


def wilson(successes: int, trials: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a proportion."""
    if trials == 0:
        return (0.0, 1.0)
    p = successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * np.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass
class RunStats:
    """Tallies of one (scenario, with/without mask) run."""

    episodes: int = 0
    crash_episodes: int = 0
    steps: int = 0
    decisions: int = 0
    interventions: int = 0
    env_seconds: float = 0.0
    mask_seconds: float = 0.0


def make_env(scenario: str) -> Any:
    import gymnasium as gym

    import mixedtraffic  # noqa: F401  (registers the ids)

    env_id = f"mixedtraffic/{scenario}-v0"
    defaults = gym.make(env_id).unwrapped.default_config()  # type: ignore[attr-defined]
    config: dict[str, Any] = {"behaviour": "aggressive"}
    if "fast" in defaults:
        config["fast"] = True
    if "safety" in defaults:  # the env's own mask off: this benchmark applies it
        config["safety"] = (
            {**defaults["safety"], "threshold": 0.0}
            if isinstance(defaults["safety"], dict)
            else None
        )
    return gym.make(env_id, config=config)


def run(scenario: str, masked: bool, episodes: int, seed: int, mask: SafetyMask) -> RunStats:
    env = make_env(scenario)
    speeds = env.unwrapped.config.get("av_target_speeds")
    if speeds is not None:
        mask = SafetyMask(
            threshold=mask.threshold,
            horizon=mask.horizon,
            step=mask.step,
            others=mask.others,
            target_speeds=tuple(float(s) for s in speeds),
        )
    stats = RunStats()
    for episode in range(episodes):
        rng = np.random.default_rng(seed + episode)
        env.reset(seed=seed + episode)
        agents = len(env.unwrapped.scene().agents)
        done, crashed = False, False
        while not done:
            actions = rng.integers(0, 5, size=agents)
            if masked:
                start = time.perf_counter()
                verdict = mask.evaluate(env.unwrapped.scene())
                actions, records = apply_safety(actions, verdict)
                stats.mask_seconds += time.perf_counter() - start
                stats.interventions += len(records)
            start = time.perf_counter()
            _, _, terminated, truncated, info = env.step(tuple(int(a) for a in actions))
            stats.env_seconds += time.perf_counter() - start
            stats.steps += 1
            stats.decisions += agents
            crashed = crashed or any(info["agents_crashed"])
            done = terminated or truncated
        stats.episodes += 1
        stats.crash_episodes += int(crashed)
    env.close()
    return stats


def percent(stats: RunStats) -> str:
    low, high = wilson(stats.crash_episodes, stats.episodes)
    share = stats.crash_episodes / max(stats.episodes, 1)
    return f"{100 * share:5.1f}% [{100 * low:4.1f}, {100 * high:4.1f}]"


def env_benchmark(episodes: int, seed: int, mask: SafetyMask) -> None:
    print(
        f"\nrandom AVs, aggressive HVs, {episodes} seeded episodes per row; mask threshold"
        f" {mask.threshold} s, horizon {mask.horizon} s, step {mask.step} s, others={mask.others}"
        " (target speeds from the env's av_target_speeds)\n"
        "AV-crash episodes, % [95% CI]"
    )
    for scenario in ("merge", "exit"):
        plain = run(scenario, False, episodes, seed, mask)
        safe = run(scenario, True, episodes, seed, mask)
        p_plain = plain.crash_episodes / plain.episodes
        p_safe = safe.crash_episodes / safe.episodes
        reduction = 1 - p_safe / p_plain if p_plain > 0 else float("nan")
        env_step = safe.env_seconds / safe.steps
        mask_step = safe.mask_seconds / safe.steps
        print(f"{scenario:5s} without mask: {percent(plain)}")
        print(
            f"{scenario:5s} with mask:    {percent(safe)}   reduction {100 * reduction:.0f}% (target >= 80%)"
        )
        print(
            f"{scenario:5s} mask cost {1e3 * mask_step:.2f} ms vs env step {1e3 * env_step:.2f} ms"
            f" = {100 * mask_step / env_step:.1f}% (target < 25%);"
            f" interventions {100 * safe.interventions / safe.decisions:.1f}% of AV decisions,"
            f" mean episode {safe.steps / safe.episodes:.1f} vs {plain.steps / plain.episodes:.1f} steps"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threshold", type=float, default=SafetyMask.threshold, help="[s]")
    parser.add_argument("--horizon", type=float, default=SafetyMask.horizon, help="[s]")
    parser.add_argument("--others", choices=("constant", "idm"), default="constant")
    parser.add_argument("--micro-only", action="store_true")
    args = parser.parse_args()
    sys.stdout.reconfigure(line_buffering=True)  # type: ignore[union-attr]  # rows appear as done
    micro_benchmark()
    if not args.micro_only:
        mask = SafetyMask(threshold=args.threshold, horizon=args.horizon, others=args.others)
        env_benchmark(args.episodes, args.seed, mask)


if __name__ == "__main__":
    main()
