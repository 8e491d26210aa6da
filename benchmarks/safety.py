"""Benchmark of the paper §7 safety prioritizer (the TTC action mask).

1. Micro-benchmark (no env needed): cost of ``SafetyMask.evaluate`` per policy step for 4 AVs
   among 22 vehicles, constant-speed and IDM prediction.
2. Under aggressive HVs, in the merge and exit scenarios, AVs choose uniformly random
   meta-actions, once without and once with the mask (same seeds). Printed per scenario:
   the share of episodes in which an AV crashed, with a 95% Wilson interval; the reduction
   (target: at least 80% fewer); the mask's cost per step relative to an env step (target:
   under 25%); and the share of AV decisions the mask replaced.

3. ``--compare``: the predictions of the other vehicles side by side (``--others``, default all
   of ``reactive``, ``constant``, ``idm``), per scenario and HV behaviour (``--behaviours``,
   default aggressive). Each row plays the env's own mask (``config["safety"]``) through
   :func:`mixedtraffic.evaluation.rollout.run_rollout` with scripted
   :class:`~mixedtraffic.policies.Yielding`
   AVs, uniformly random AVs and, when present, :class:`~mixedtraffic.policies.GapOpening` AVs
   (same seeds in every row). Printed: the share of Yielding's SLOWER proposals the mask vetoes,
   the share of all AV decisions it replaces, crash episodes (any vehicle, AV-involved) and the
   mission failures, and for random AVs the crash reduction against random AVs without a mask
   in the same run (target: at least 80% fewer); the last column divides Yielding's SLOWER
   vetoes by the ``constant`` row's of the same run.

Run: ``python benchmarks/safety.py`` (``--episodes 200`` by default; ``--micro-only`` skips 2);
``python benchmarks/safety.py --compare --episodes 100 --behaviours aggressive mixed``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mixedtraffic.env import multi_agent_env
from mixedtraffic.safety import OTHERS, SLOWER, SafetyMask, replace_unsafe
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
    start = time.perf_counter()
    SafetyMask().evaluate(scenes[0])  # loads the compiled kernel (compiles it if not cached)
    print(
        "first compiled call (numba import, kernel compile or cache load): "
        f"{time.perf_counter() - start:.2f} s"
    )
    for others in OTHERS:
        cost = time_per_call(SafetyMask(others=others), scenes)
        line = f"evaluate, 4 AVs / 22 vehicles, others={others:8s}: {1e3 * cost:.3f} ms per step"
        if others != "idm":  # the compiled kernel against the numpy path, same scenes
            plain = time_per_call(SafetyMask(others=others, compiled=False), scenes)
            line += f" (numpy path {1e3 * plain:.3f} ms, {plain / cost:.1f}x)"
        print(line)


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
    defaults = multi_agent_env(gym.make(env_id)).default_config()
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
        mask = replace(mask, target_speeds=tuple(float(s) for s in speeds))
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
                actions, records = replace_unsafe(actions, verdict)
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
            f"{scenario:5s} with mask:    {percent(safe)}   reduction {100 * reduction:.0f}% "
            "(target >= 80%)"
        )
        print(
            f"{scenario:5s} mask cost {1e3 * mask_step:.2f} ms vs env step {1e3 * env_step:.2f} ms"
            f" = {100 * mask_step / env_step:.1f}% (target < 25%);"
            f" interventions {100 * safe.interventions / safe.decisions:.1f}% of AV decisions,"
            f" mean episode {safe.steps / safe.episodes:.1f} vs {plain.steps / plain.episodes:.1f} "
            "steps"
        )


# -- 3. comparison of the predictions ---------------------------------------------------------


class RandomAVs:
    """Uniformly random meta-actions for every AV; episode e draws from ``default_rng(seed +
    e)``."""

    def __init__(self, seed: int) -> None:
        self.seed, self.episode = seed, -1
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self.episode += 1
        self.rng = np.random.default_rng(self.seed + self.episode)

    def __call__(self, scene: Scene) -> tuple[int, ...]:
        return tuple(int(a) for a in self.rng.integers(0, 5, size=len(scene.agents)))


@dataclass
class Tally:
    """Decisions of one scripted policy under the env's mask: how often SLOWER was vetoed."""

    decisions: int = 0
    interventions: int = 0
    slower_proposed: int = 0
    slower_vetoed: int = 0


@dataclass
class Cell:
    """One (policy, mask) cell of the comparison: per-episode records and the veto tally."""

    records: list[Any]
    tally: Tally

    def share(self, attribute: str) -> float:
        return float(np.mean([bool(getattr(r, attribute)) for r in self.records]))


def play(
    policy: Callable[[Scene], Sequence[int]], config: dict[str, Any], scenario: str,
    episodes: int, seed: int,
) -> Cell:  # fmt: skip
    """``episodes`` seeded episodes of ``policy`` under the env's own mask (none when the env has
    none), each one :func:`mixedtraffic.evaluation.rollout.run_rollout`, with the veto tally."""
    import gymnasium as gym

    from mixedtraffic.evaluation.records import episode_record
    from mixedtraffic.evaluation.rollout import run_rollout

    env = gym.make(f"mixedtraffic/{scenario}-v0", config=config)
    tally, records = Tally(), []
    for e in range(episodes):
        rollout = run_rollout(env, policy, seed + e, mask=True, substeps=False)
        records.append(episode_record(rollout, episode=e))
        for step in rollout.steps:
            proposal, executed = np.asarray(step.chosen), np.asarray(step.executed)
            slower = proposal == SLOWER
            tally.decisions += proposal.size
            tally.interventions += len(step.interventions)
            tally.slower_proposed += int(slower.sum())
            tally.slower_vetoed += int((slower & (executed != SLOWER)).sum())
    env.close()
    return Cell(records, tally)


def pct(x: float) -> str:
    return f"{100 * x:5.1f}"


def compare_predictions(
    episodes: int, seed: int, others: Sequence[str], behaviours: Sequence[str],
    scenarios: Sequence[str], mask: SafetyMask,
) -> None:  # fmt: skip
    """Print the comparison table of the predictions (section 3 of the module docstring)."""
    from mixedtraffic import policies

    scripted: dict[str, Callable[[Scene], Sequence[int]]] = {"Yielding": policies.Yielding()}
    if hasattr(policies, "GapOpening"):
        scripted["GapOpening"] = policies.GapOpening()
    params = {
        "threshold": mask.threshold, "horizon": mask.horizon, "step": mask.step,
        "follower_delay": mask.follower_delay, "follower_braking": mask.follower_braking,
    }  # fmt: skip
    print(
        f"\nprediction comparison, {episodes} seeded episodes per cell"
        f" (seeds {seed}..{seed + episodes - 1}); mask {params}\n"
        "Y = scripted Yielding, G = GapOpening, R = uniformly random AVs; % of episodes unless"
        " noted. veto = % of Yielding's SLOWER proposals the mask replaced; int = % of all AV"
        " decisions replaced; C = any-vehicle crash, Cav = AV-involved crash; MF = mission failed;"
        " red = 1 - C(R masked) / C(R unmasked) of the same run (target >= 80%);"
        " veto/const = Yielding's vetoes / the constant row's of the same run"
    )
    gap_cols = f" {'G C':>5s} {'G MF':>5s} |" if "GapOpening" in scripted else ""
    header = (
        f"{'scenario':8s} {'HVs':10s} {'others':9s} | {'veto':>5s} {'int':>5s} {'C':>5s} "
        f"{'Cav':>5s}"
        f" {'MF':>5s} |{gap_cols} {'R int':>5s} {'R C':>5s} {'R Cav':>5s} {'red C':>6s}"
        f" {'redCav':>6s} | {'veto/const':>10s}"
    )
    for scenario in scenarios:
        for behaviour in behaviours:
            base = {"behaviour": behaviour}
            plain = play(RandomAVs(seed), {**base, "safety": None}, scenario, episodes, seed)
            c0, cav0 = plain.share("crashed"), plain.share("av_crashed")
            print(header)
            print(
                f"{scenario:8s} {behaviour:10s} {'no mask':9s} | random AVs without the mask:"
                f" C {pct(c0)}  Cav {pct(cav0)}"
            )
            constant_veto = None
            for name in sorted(others, key=lambda o: o != "constant"):  # the baseline first
                config = {**base, "safety": {**params, "others": name}}
                cells = {
                    key: play(p, config, scenario, episodes, seed) for key, p in scripted.items()
                }
                rand = play(RandomAVs(seed), config, scenario, episodes, seed)
                y, g = cells["Yielding"], cells.get("GapOpening")
                veto = y.tally.slower_vetoed / max(y.tally.slower_proposed, 1)
                if name == "constant":
                    constant_veto = veto
                red = 1 - rand.share("crashed") / c0 if c0 > 0 else float("nan")
                red_av = 1 - rand.share("av_crashed") / cav0 if cav0 > 0 else float("nan")
                ratio = veto / constant_veto if constant_veto else float("nan")
                gap_cells = (
                    f" {pct(g.share('crashed'))} {pct(g.share('mission_failed'))} |" if g else ""
                )
                print(
                    f"{scenario:8s} {behaviour:10s} {name:9s} | {pct(veto)}"
                    f" {pct(y.tally.interventions / max(y.tally.decisions, 1))}"
                    f" {pct(y.share('crashed'))} {pct(y.share('av_crashed'))}"
                    f" {pct(y.share('mission_failed'))} |{gap_cells}"
                    f" {pct(rand.tally.interventions / max(rand.tally.decisions, 1))}"
                    f" {pct(rand.share('crashed'))} {pct(rand.share('av_crashed'))}"
                    f" {100 * red:5.0f}% {100 * red_av:5.0f}% | {ratio:10.2f}"
                )


def main() -> None:

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threshold", type=float, default=SafetyMask.threshold, help="[s]")
    parser.add_argument("--horizon", type=float, default=SafetyMask.horizon, help="[s]")
    parser.add_argument(
        "--others", nargs="+", choices=OTHERS, default=list(OTHERS),
        help="predictions of the other vehicles (the first one drives section 2)",
    )  # fmt: skip
    parser.add_argument(
        "--follower-delay", type=float, default=SafetyMask.follower_delay, help="[s]"
    )
    parser.add_argument(
        "--follower-braking", type=float, default=SafetyMask.follower_braking, help="[m/s²]"
    )
    parser.add_argument("--compare", action="store_true", help="section 3 only: compare --others")
    parser.add_argument("--behaviours", nargs="+", default=["aggressive"], help="HV behaviours (3)")
    parser.add_argument(
        "--scenarios", nargs="+", default=["merge", "exit"], choices=("merge", "exit")
    )
    parser.add_argument("--micro-only", action="store_true")
    args = parser.parse_args()
    sys.stdout.reconfigure(line_buffering=True)  # type: ignore[union-attr]  # rows appear as done
    mask = SafetyMask(
        threshold=args.threshold, horizon=args.horizon, others=args.others[0],
        follower_delay=args.follower_delay, follower_braking=args.follower_braking,
    )  # fmt: skip
    if args.compare:
        compare_predictions(
            args.episodes, args.seed, args.others, args.behaviours, args.scenarios, mask
        )
        return
    micro_benchmark()
    if not args.micro_only:
        env_benchmark(args.episodes, args.seed, mask)


if __name__ == "__main__":
    main()
