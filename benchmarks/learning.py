"""Learning benchmark (paper §6, §8): training throughput and learning quality on the CPU.

``throughput``: env steps/s of

- the env alone through the learner view (random learner, IDLE partners, mask computed), and
- the full pipeline: SemiSequentialTrainer (env, safety mask, frozen partners' batched forward,
  SafeDQN acting and one gradient step per env step), without and with shared experience,

measured in the same process, one after the other. Agent-steps/s counts every AV's decision
(N per env step). It projects the paper's 10,000-episode schedule from the measured mean
episode length.

``quality``: trains social (φ = 45° or ``--phi``, mask on) and egoistic (φ = 0°, mask on) AVs, and a social
one without the mask, in merge with aggressive HVs on the same episode budget, then evaluates
each on the same 200 seeded test episodes (merge, aggressive HVs) with the mask it was trained
with, then swaps the mask (social+mask tested without it, social-without-mask tested with it),
optionally also scripted baselines, and prints C %, MF %, DT with 95% CIs. Trained runs are
reused (resume), results accumulate in ``<out>/quality.json``.

``summary``: reads the ``quality.json`` of several ``quality`` runs (one per training seed, or
one per arm and seed when the arms train side by side into separate folders), prints each
seed's C %, MF % and DT per policy, their mean over seeds with a 95% t interval, and the paired
per-seed differences of the learning-quality criterion: social_mask − egoistic_mask (MF, C) and
social_mask − the same policy tested without the mask (C).

Run::

    python benchmarks/learning.py throughput [--steps 400]
    python benchmarks/learning.py summary runs/q_s0 runs/q_s1 runs/q_s2 [--json runs/summary.json]
    python benchmarks/learning.py quality --episodes 800 --test-episodes 200 --out runs/bench \
        [--runs social_mask egoistic_mask social_nomask] [--scripted yielding blocking] \
        [--share-experience] [--reward-scale 0.1] \
        [--social '{"average": true, "distance_exponent": 0, "mission_weight": 20,
                    "mission_exponent": 0, "mission_range": 1000}']
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

import mixedtraffic  # noqa: F401
from mixedtraffic.learning import SemiSequentialTrainer
from mixedtraffic.learning.commands import json_object
from mixedtraffic.learning.config import TrainingConfig
from mixedtraffic.learning.training import run_training
from mixedtraffic.metrics import Estimate, EvaluationReport, evaluate, mean_interval
from mixedtraffic.policies import Blocking, KeepHeadway, Yielding
from mixedtraffic.views import LearnerView

ENV_ID = "mixedtraffic/merge-v0"
PAPER_EPISODES = 10_000


def env_only(config: dict[str, Any], steps: int, random: bool, seed: int = 0) -> tuple[float, float]:
    """Env steps/s and mean episode length [steps] with a random (or IDLE) learner, IDLE partners."""
    view = LearnerView(gym.make(ENV_ID, config=config))
    rng = np.random.default_rng(seed)
    view.reset(seed=seed)
    lengths, length = [], 0
    start = time.perf_counter()
    for i in range(steps):
        view.action_masks()
        _, _, terminated, truncated, _ = view.step(int(rng.integers(5)) if random else 1)
        length += 1
        if terminated or truncated:
            lengths.append(length)
            length = 0
            view.reset(seed=seed + i + 1)
    return steps / (time.perf_counter() - start), float(np.mean(lengths or [length]))


def pipeline(config: dict[str, Any], steps: int, share: bool, seed: int = 0) -> tuple[float, float]:
    """Env steps/s of semi-sequential SafeDQN training after a short prefill, mean episode length."""
    agent = {"prefill_episodes": 2, "buffer_size": 8_000}
    trainer = SemiSequentialTrainer(ENV_ID, config, agent, rotation_steps=100, share_experience=share, seed=seed)
    trainer.train(steps=60)  # prefill and warm up
    model = trainer.model
    before_steps, before_episodes = model.num_timesteps, model.completed_episodes
    start = time.perf_counter()
    trainer.train(steps=steps)
    elapsed = time.perf_counter() - start
    episodes = max(model.completed_episodes - before_episodes, 1)
    return (model.num_timesteps - before_steps) / elapsed, (model.num_timesteps - before_steps) / episodes


def throughput(args: argparse.Namespace) -> None:
    th.set_num_threads(1)
    config = {"behaviour": "aggressive"}  # defaults: 4 AVs, 18 HVs, 20 s, 15 Hz / 1 Hz
    agents = 4
    print(f"merge, aggressive HVs, 4 AVs, 18 HVs, 20 s episodes; {args.steps} steps each (noisy, shared CPU)")
    rows = [("env alone (IDLE learner, mask computed)", *env_only(config, args.steps, False))]
    rows.append(("env alone (random learner, mask computed)", *env_only(config, args.steps, True)))
    rows.append(("full pipeline (env + mask + partners + SafeDQN)", *pipeline(config, args.steps, False)))
    rows.append(("full pipeline, share_experience", *pipeline(config, args.steps, True)))
    base = rows[0][1]
    for name, sps, length in rows:
        hours = PAPER_EPISODES * length / sps / 3600
        print(
            f"{name:50s} {sps:6.1f} env steps/s  {agents * sps:6.1f} agent-steps/s  "
            f"({sps / base:.2f}x env)  mean episode {length:4.1f} steps  "
            f"-> 10,000 episodes in {hours:.2f} h"
        )
    worst = PAPER_EPISODES * 20 / rows[2][1] / 3600
    print(f"worst case (every episode runs its 20 steps): {worst:.2f} h for the paper schedule")


def quality(args: argparse.Namespace) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    common = {
        "scenario": "merge",
        "behaviour": "aggressive",
        "episodes": args.episodes,
        "seed": args.seed,
        "checkpoint_every": max(args.episodes // 4, 1),
        "rotation_steps": args.rotation_steps,
        "share_experience": args.share_experience,
        "dqn": {"prefill_episodes": args.prefill, "reward_scale": args.reward_scale},
        "social": args.social,
    }
    runs = {  # all three: same HVs, seeds, budget and hyper-parameters; only φ and the mask differ
        "social_mask": TrainingConfig(phi_degrees=args.phi, safety_threshold=1.5, **common),
        "egoistic_mask": TrainingConfig(phi_degrees=0.0, safety_threshold=1.5, **common),
        "social_nomask": TrainingConfig(phi_degrees=args.phi, safety_threshold=0.0, **common),
    }
    path = out / "quality.json"
    results: dict[str, Any] = json.loads(path.read_text()) if path.exists() else {"train": {}, "test": {}}
    results.setdefault("commands", []).append(vars(args))
    for name in args.runs:
        config = runs[name]
        start = time.perf_counter()
        trainer = run_training(config, out / name, resume=True, progress=not args.no_progress)
        results["train"][name] = {
            "minutes": (time.perf_counter() - start) / 60,
            "episodes": trainer.model.completed_episodes,
            "env_steps": trainer.model.num_timesteps,
            "interventions": trainer.model.interventions_count,
        }
        print(name, results["train"][name], flush=True)
        path.write_text(json.dumps(results, indent=2, default=str))
    # every policy meets the same test situation: merge, aggressive HVs, the same seeds
    test_situation = TrainingConfig(phi_degrees=45.0, safety_threshold=1.5, **common).env_config()
    # C, MF and DT do not depend on the reward; the test env keeps the default one
    test_situation.pop("reward")
    tests: list[tuple[str, Any, bool]] = [
        (name, out / name / "final", runs[name].safety_threshold > 0) for name in args.runs
    ]
    if "social_mask" in args.runs:
        tests.append(("social_mask, mask off at test", out / "social_mask" / "final", False))
    if "social_nomask" in args.runs:
        tests.append(("social_nomask, mask on at test", out / "social_nomask" / "final", True))
    scripted = {"yielding": Yielding(), "blocking": Blocking(), "keep-headway": KeepHeadway()}
    for name in args.scripted:
        tests.append((f"scripted {name}, mask on", scripted[name], True))
    for label, policy, mask in tests:
        env_config = dict(test_situation)
        if not mask:
            env_config["safety"] = None
        start = time.perf_counter()
        report = evaluate(policy, ENV_ID, env_config, args.test_episodes, args.test_seed, safe=mask)
        results["test"][label] = {**report.summary(), "mask": mask, "minutes": (time.perf_counter() - start) / 60}
        print(f"{label:32s} {_line(report)}", flush=True)
        path.write_text(json.dumps(results, indent=2, default=str))
    print(f"results: {path}")


def summary(args: argparse.Namespace) -> None:
    # policy label -> training seed -> test summary; a (label, seed) met twice is an error
    by_label: dict[str, dict[int, dict[str, Any]]] = {}
    for folder in args.folders:
        path = Path(folder) / "quality.json"
        if not path.exists():
            raise SystemExit(f"summary: {path} does not exist (run `quality --out {folder}` first)")
        results = json.loads(path.read_text())
        seeds = {int(command["seed"]) for command in results.get("commands", [])}
        if len(seeds) != 1:
            raise SystemExit(f"summary: {path} mixes training seeds {sorted(seeds)}; give one folder per seed")
        seed = seeds.pop()
        for label, test in results["test"].items():
            if seed in by_label.setdefault(label, {}):
                raise SystemExit(f"summary: {label!r} at seed {seed} appears in two folders")
            by_label[label][seed] = test
    report: dict[str, Any] = {}
    print(f"{'policy':32s} {'seed':>4s} {'C %':>6s} {'MF %':>6s} {'DT m':>7s}")
    for label, tests in by_label.items():
        for seed, test in sorted(tests.items()):
            print(f"{label:32s} {seed:4d} {test['C']:6.1f} {test['MF']:6.1f} {test['DT']:7.1f}")
        report[label] = {
            "seeds": sorted(tests),
            **{key: _triple(mean_interval(t[key] for t in tests.values())) for key in ("C", "MF", "DT")},
        }
    print("\nmean over training seeds, 95% t interval")
    for label, row in report.items():
        c, mf, dt = row["C"], row["MF"], row["DT"]
        print(
            f"{label:32s} n={len(row['seeds'])}  C {c[0]:.1f} [{c[1]:.1f}, {c[2]:.1f}]  "
            f"MF {mf[0]:.1f} [{mf[1]:.1f}, {mf[2]:.1f}]  DT {dt[0]:.1f} [{dt[1]:.1f}, {dt[2]:.1f}]"
        )
    # the criterion: social+mask fails fewer missions than egoistic+mask, and crashes less with the mask
    for first, second, keys in (
        ("social_mask", "egoistic_mask", ("MF", "C")),
        ("social_mask", "social_mask, mask off at test", ("C",)),
    ):
        a, b = by_label.get(first, {}), by_label.get(second, {})
        paired = sorted(set(a) & set(b))
        for key in keys if paired else ():
            gap = mean_interval(a[s][key] - b[s][key] for s in paired)
            report[f"{first} - {second} {key}"] = {"seeds": paired, key: _triple(gap)}
            print(
                f"{first} − {second}, {key}, paired over {len(paired)} seeds: "
                f"{gap.value:+.1f} pp [{gap.low:+.1f}, {gap.high:+.1f}]"
            )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))


def _triple(estimate: Estimate) -> tuple[float, float, float]:
    return estimate.value, estimate.low, estimate.high


def _line(report: EvaluationReport) -> str:
    return (
        f"C {report.crash}  MF {report.mission_failure}  DT {report.distance}  "
        f"AV crashes {report.av_crash}  interventions/ep {report.interventions:.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="what", required=True)
    t = sub.add_parser("throughput")
    t.add_argument("--steps", type=int, default=400)
    q = sub.add_parser("quality")
    q.add_argument("--episodes", type=int, default=600)
    q.add_argument("--prefill", type=int, default=50)
    q.add_argument("--rotation-steps", type=int, default=1_000)
    q.add_argument("--reward-scale", type=float, default=1.0, help="SafeDQN reward_scale (stored rewards)")
    q.add_argument(
        "--share-experience", action="store_true", help="partners' transitions go into the buffer too"
    )
    q.add_argument(
        "--social", type=json_object, default={}, help='social_sum arguments as JSON, e.g. \'{"average": true}\''
    )
    q.add_argument("--phi", type=float, default=45.0, help="φ of the social runs [°]")
    q.add_argument("--test-episodes", type=int, default=200)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--test-seed", type=int, default=100_000)
    q.add_argument("--runs", nargs="+", default=["social_mask", "egoistic_mask", "social_nomask"])
    q.add_argument("--scripted", nargs="*", default=[], choices=["yielding", "blocking", "keep-headway"])
    q.add_argument("--out", default="runs/bench_learning")
    q.add_argument("--no-progress", action="store_true")
    m = sub.add_parser("summary")
    m.add_argument("folders", nargs="+", help="output folders of `quality` runs")
    m.add_argument("--json", help="also write the means and the paired gaps to this file")
    args = parser.parse_args()
    {"throughput": throughput, "quality": quality, "summary": summary}[args.what](args)


if __name__ == "__main__":
    main()
