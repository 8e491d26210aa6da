"""Command line: ``mixedtraffic demo | train | evaluate``.

``mixedtraffic demo`` is the README's main job. It runs seeded episodes of the merge scenario
with aggressive human drivers, once with cooperative AVs and once with AVs that only keep their
headway, all through the TTC safety mask, and prints a per-episode metrics table and a summary.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import mixedtraffic
from mixedtraffic.policies import Blocking, KeepHeadway, Yielding
from mixedtraffic.safety import SafetyMask, apply_safety
from mixedtraffic.scene import Scene

__all__ = ["main", "run_episode"]

SCRIPTED: dict[str, Callable[[Scene], tuple[int, ...]]] = {
    "yielding": Yielding(),
    "keep-headway": KeepHeadway(),
    "blocking": Blocking(),
}


def run_episode(
    env: gym.Env[Any, Any],
    policy: Callable[[Scene], Sequence[int]],
    seed: int,
    mask: SafetyMask | None = None,
) -> dict[str, Any]:
    """One seeded episode of a scripted policy; returns its metrics.

    :param env: a mixed-traffic env
    :param policy: ``policy(scene) -> actions``
    :param seed: episode seed
    :param mask: if given, unsafe actions are replaced (Algorithm 3, test rule)
    """
    env.reset(seed=seed)
    unwrapped = env.unwrapped
    start = unwrapped.scene().position[:, 0].copy()  # type: ignore[attr-defined]
    returns = np.zeros(len(env.action_space))  # type: ignore[arg-type]
    interventions = steps = 0
    done = False
    while not done:
        scene = unwrapped.scene()  # type: ignore[attr-defined]
        actions = tuple(int(a) for a in policy(scene))
        if mask is not None:
            executed, replaced = apply_safety(actions, mask.evaluate(scene))
            actions, interventions = tuple(int(a) for a in executed), interventions + len(replaced)
        _, _, terminated, truncated, info = env.step(actions)
        returns += info["agents_rewards"]
        steps += 1
        done = terminated or truncated
    end = unwrapped.scene()  # type: ignore[attr-defined]
    travelled = end.position[:, 0] - start
    return {
        "seed": seed,
        "mission": info["mission"]["status"],
        "mission_time_s": info["mission"]["time"],
        "crash": bool(info["crashed"]),
        "av_crash": any(info["agents_crashed"]),
        "distance_m": float(travelled.mean()),
        "av_return": float(returns.mean()),
        "interventions": interventions,
        "steps": steps,
    }


def _print_table(rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
    widths = [max(len(c), *(len(_fmt(r[c])) for r in rows)) for c in columns]
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)))
    for row in rows:
        print("  ".join(_fmt(row[c]).ljust(w) for c, w in zip(columns, widths, strict=True)))


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.2f}"
    return "-" if value is None else str(value)


def demo(args: argparse.Namespace) -> int:
    """Cooperative vs headway-keeping AVs in merge with aggressive HVs, safety mask on."""
    config = {"behaviour": args.behaviour, "safety": None}
    env = gym.make(mixedtraffic.SCENARIO_IDS[args.scenario], config=config)
    speeds = tuple(float(v) for v in env.unwrapped.config["av_target_speeds"])  # type: ignore[attr-defined]
    mask = SafetyMask(threshold=args.threshold, target_speeds=speeds) if args.threshold > 0 else None
    rows: list[dict[str, Any]] = []
    policies = ("yielding", "blocking")
    started = time.perf_counter()
    with tqdm(total=len(policies) * args.episodes, desc="demo episodes", unit="ep") as bar:
        for name in policies:
            for episode in range(args.episodes):
                row = {"policy": name, **run_episode(env, SCRIPTED[name], args.seed + episode, mask)}
                rows.append(row)
                bar.update()
    print(f"\n{args.scenario}, {args.behaviour} human drivers, TTC mask threshold {args.threshold} s")
    _print_table(
        rows,
        ["policy", "seed", "mission", "mission_time_s", "crash", "av_crash", "distance_m",
         "av_return", "interventions"],
    )  # fmt: skip
    print("\nsummary")
    summary = []
    for name in policies:
        mine = [r for r in rows if r["policy"] == name]
        summary.append(
            {
                "policy": name,
                "episodes": len(mine),
                "mission_failed_%": 100 * np.mean([r["mission"] != "accomplished" for r in mine]),
                "crash_%": 100 * np.mean([r["crash"] for r in mine]),
                "distance_m": float(np.mean([r["distance_m"] for r in mine])),
            }
        )
    _print_table(summary, ["policy", "episodes", "mission_failed_%", "crash_%", "distance_m"])
    print(f"\n{len(rows)} episodes in {time.perf_counter() - started:.1f} s")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "demo_episodes.json").write_text(json.dumps(rows, indent=2))
        print(f"episode records written to {out / 'demo_episodes.json'}")
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mixedtraffic", description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=mixedtraffic.__version__)
    commands = parser.add_subparsers(dest="command", required=True)
    demo_parser = commands.add_parser("demo", help="the main job: cooperative vs selfish AVs")
    demo_parser.add_argument("--scenario", choices=sorted(mixedtraffic.SCENARIO_IDS), default="merge")
    demo_parser.add_argument(
        "--behaviour",
        choices=["aggressive", "moderate", "conservative", "mixed"],
        default="aggressive",
    )
    demo_parser.add_argument("--episodes", type=_positive_int, default=5)
    demo_parser.add_argument("--seed", type=int, default=0)
    demo_parser.add_argument("--threshold", type=float, default=1.5, help="TTC threshold [s]; 0 = off")
    demo_parser.add_argument("--out", default=None, help="folder for the episode records (JSON)")
    demo_parser.set_defaults(func=demo)
    replay_parser = commands.add_parser("replay", help="open a recorded rollout (.rrd) in rerun's viewer")
    replay_parser.add_argument("file", help="a .rrd written by mixedtraffic.viz.rerun.record_rollout")
    replay_parser.add_argument("--dry-run", action="store_true", help="print the viewer command only")
    replay_parser.set_defaults(
        func=lambda args: importlib.import_module("mixedtraffic.viz.rerun").replay_main(args)
    )
    _register_learning(commands)
    return parser


def _register_learning(commands: Any) -> None:
    """The learning commands (``train``, ``evaluate``) live with the learner."""
    if importlib.util.find_spec("mixedtraffic.learning") is None:
        return  # the learner is not part of this version yet
    if importlib.util.find_spec("mixedtraffic.learning.commands") is None:
        return
    learning_commands = importlib.import_module("mixedtraffic.learning.commands")
    learning_commands.add_train_parser(commands)
    learning_commands.add_evaluate_parser(commands)
    experiment_commands = importlib.import_module("mixedtraffic.experiments.commands")
    experiment_commands.add_sweep_parser(commands)
    experiment_commands.add_report_parser(commands)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    result: int = args.func(args)
    return result


if __name__ == "__main__":
    sys.exit(main())
