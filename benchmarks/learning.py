"""Learning benchmark (paper §6, §8): training throughput and learning quality on the CPU.

``throughput``: env steps/s, for the kinematics + MLP and the VelocityMap + Conv3D pipelines
(and VelocityMaps at other resolutions with ``--resolutions``), of

- the env alone through the learner view (random learner, IDLE partners, mask computed), and
- the full pipeline: SemiSequentialTrainer (env, safety mask, frozen partners' batched forward,
  SafeDQN acting, a gradient step every ``train_freq`` env steps) at each ``--train-freq``,

measured in the same process, one after the other, with the machine's load before and after.
Agent-steps/s counts every AV's decision (N per env step). It projects the paper's
10,000-episode schedule from the measured mean episode length.

``cpu-defaults``: trains the full method at several ``train_freq`` (or resolutions) on the same
seeds and compares their learning curves and test results (results/cpu-defaults).

``curves``: the windowed learning curves of training runs, printed and plotted.

``quality``: trains social (φ = 45° or ``--phi``, mask on) and egoistic (φ = 0°, mask on) AVs, and a
social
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

``seeds``: reads the test summaries that ``mixedtraffic evaluate --out <run>/test-<behaviour>``
(``-nomask`` with ``--no-mask``) wrote into training run folders, several training seeds per
arm, and prints per behaviour each seed's C %, MF %, DT with 95 % intervals, their mean over
seeds with a 95 % t interval and the paired per-seed gaps social − egoistic (results/full-method).

``snapshots``: for training runs made with ``mixedtraffic train --keep-snapshots``, tests every
snapshot (``<run>/snapshots/episode-N``) and the final policy on the same validation episodes
(``--seed``, 200000 by default: not the test seeds) under each ``--behaviours``, mask on, and
prints MF % and C % with 95 % Wilson intervals per snapshot and the snapshot with the lowest
score (mean MF + mean C over the behaviours). Each result is written next to its snapshot as
``val-<behaviour>-<seed>x<episodes>.json`` as soon as it is done, and reused by a rerun.

``levels``: H1 (paper §9) on trained checkpoints: tests each run's final policy, mask on, at
graded HV aggressiveness levels (0 conservative, 1 aggressive; lateral = longitudinal) and,
with ``--grid``, at lateral × longitudinal pairs, on the same seeded episodes, and prints per
level the mean over training seeds of C %, MF %, DT of each arm, and the gains of social over
egoistic AVs paired by training seed: PG_safety = C(egoistic) − C(social) [pp], PG_efficiency =
(DT(social) − DT(egoistic)) / DT(egoistic) [%] and the mission gain MF(egoistic) − MF(social)
[pp], each with a 95 % t interval, and each gain's least-squares slope over the levels (per seed,
then its mean and t interval). Each result is written to ``<run>/levels/`` as soon as it is done,
and reused by a rerun.

Run::

    python benchmarks/learning.py levels social=runs/merge-social-vm-s0 \
        egoistic=runs/merge-egoistic-vm-s0 ... [--levels 0 0.25 0.5 0.75 1] [--grid 0 0.5 1] \
        [--episodes 300] [--json levels.json] [--png levels.png]
    python benchmarks/learning.py snapshots runs/merge-social-vm-s3 [--behaviours aggressive] \
        [--episodes 60]
    python benchmarks/learning.py seeds social=runs/merge-social-vm-s0 \
        egoistic=runs/merge-egoistic-vm-s0 social=runs/merge-social-vm-s1 \
        egoistic=runs/merge-egoistic-vm-s1 [--json seeds.json]

    python benchmarks/learning.py throughput [--steps 400]
    python benchmarks/learning.py summary runs/q_s0 runs/q_s1 runs/q_s2 [--json runs/summary.json]
    python benchmarks/learning.py curves social=runs/social egoistic=runs/egoistic [--window 500] \
        [--png curves.png]
    python benchmarks/learning.py cpu-defaults --episodes 600 --seeds 0 1 2 --train-freqs 4 1 \
        --out runs/cpu
    python benchmarks/learning.py quality --episodes 800 --test-episodes 200 --out runs/bench \
        [--runs social_mask egoistic_mask social_nomask] [--scripted yielding blocking] \
        [--share-experience] [--reward-scale 0.1] \
        [--social '{"average": true, "distance_exponent": 0, "mission_weight": 20,
                    "mission_exponent": 0, "mission_range": 1000}']
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th

import mixedtraffic  # noqa: F401
from mixedtraffic.cli.learning import json_object
from mixedtraffic.evaluation.metrics import EvaluationReport, evaluate, mean_interval
from mixedtraffic.experiments.runs import situation_config
from mixedtraffic.learning import SemiSequentialTrainer
from mixedtraffic.learning.checkpoint_io import load_policy, read_card
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.learning.training_run import run_training
from mixedtraffic.policies import Blocking, KeepHeadway, Yielding
from mixedtraffic.views import LearnerView

ENV_ID = "mixedtraffic/merge-v0"
PAPER_EPISODES = 10_000


PIPELINES = {  # name -> env config overrides (observation) and the extractor the learner uses
    "kinematics + MLP": {"observation": {"type": "kinematics"}},
    "VelocityMap + Conv3D": {"observation": {"type": "velocity_map"}},
}


def env_only(
    config: dict[str, Any], steps: int, random: bool, seed: int = 0
) -> tuple[float, float]:
    """Env steps/s and mean episode length [steps] with a random (or IDLE) learner, IDLE
    partners."""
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


def pipeline(
    config: dict[str, Any], steps: int, share: bool, seed: int = 0, train_freq: int = 1
) -> tuple[float, float]:
    """Env steps/s of semi-sequential SafeDQN training after a short prefill, mean episode
    length."""
    agent = {"prefill_episodes": 2, "buffer_size": 8_000, "train_freq": train_freq}
    trainer = SemiSequentialTrainer(
        ENV_ID, config, agent, rotation_steps=100, share_experience=share, seed=seed
    )
    trainer.train(steps=60)  # prefill and warm up
    model = trainer.model
    before_steps, before_episodes = model.num_timesteps, model.completed_episodes
    start = time.perf_counter()
    trainer.train(steps=steps)
    elapsed = time.perf_counter() - start
    episodes = max(model.completed_episodes - before_episodes, 1)
    return (model.num_timesteps - before_steps) / elapsed, (
        model.num_timesteps - before_steps
    ) / episodes


def _load() -> str:
    return "load average (1, 5, 15 min): " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def throughput(args: argparse.Namespace) -> None:
    th.set_num_threads(1)
    agents = 4
    print(
        f"merge, aggressive HVs, 4 AVs, 18 HVs, 20 s episodes; {args.steps} steps each, one "
        "process, 1 torch thread"
    )
    print(_load())
    pipelines = dict(PIPELINES)
    for resolution in args.resolutions:
        pipelines[f"VelocityMap {resolution:g} m/px + Conv3D"] = {
            "observation": {"type": "velocity_map", "resolution": resolution}
        }
    for name, overrides in pipelines.items():
        if args.pipelines and name.split()[0].lower() not in args.pipelines:
            continue
        config = {"behaviour": "aggressive", **overrides}
        rows = [("env alone (random learner, mask computed)", *env_only(config, args.steps, True))]
        for k in args.train_freq:
            rows.append(
                (
                    f"full pipeline, train_freq {k}",
                    *pipeline(config, args.steps, False, train_freq=k),
                )
            )
        base = rows[0][1]
        print(f"\n{name}")
        for label, sps, length in rows:
            minutes = PAPER_EPISODES * length / sps / 60
            print(
                f"  {label:44s} {sps:6.1f} env steps/s  {agents * sps:6.1f} agent-steps/s  "
                f"({sps / base:.2f}x env)  mean episode {length:4.1f} steps  "
                f"-> 10,000 episodes in {minutes:.0f} min"
            )
    print(_load())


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
    results: dict[str, Any] = (
        json.loads(path.read_text()) if path.exists() else {"train": {}, "test": {}}
    )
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
        if isinstance(policy, Path):
            policy, _ = load_policy(policy)
        report = evaluate(policy, ENV_ID, env_config, args.test_episodes, args.test_seed, safe=mask)
        results["test"][label] = {
            **report.summary(),
            "mask": mask,
            "minutes": (time.perf_counter() - start) / 60,
        }
        print(f"{label:32s} {_line(report)}", flush=True)
        path.write_text(json.dumps(results, indent=2, default=str))
    print(f"results: {path}")


def cpu_defaults(args: argparse.Namespace) -> None:
    """Train the full method at each setting on the same seeds and compare the learning curves.

    Every run: merge, mixed HVs, VelocityMap + Conv3D, mask on, φ = 45°, the paper's
    hyper-parameters, ``--episodes`` each; only ``train_freq`` and the VelocityMap
    ``resolution`` differ. Each run's training log gives the learning curve (mean learner
    return, crash % and mission-failure % per window of episodes); each final policy is tested
    on the same seeded episodes (merge, aggressive HVs, mask on). Runs resume, and
    ``<out>/cpu_defaults.json`` grows as they finish; ``--print-only`` prints the runs of several
    output folders together.
    """
    results: dict[str, Any] = {"runs": {}}
    for folder in args.also:
        other = Path(folder) / "cpu_defaults.json"
        if not other.exists():
            raise SystemExit(
                f"cpu-defaults: {other} does not exist (no run of that folder has finished)"
            )
        results["runs"].update(json.loads(other.read_text())["runs"])
    out = Path(args.out)
    path = out / "cpu_defaults.json"
    if path.exists():
        results["runs"].update(json.loads(path.read_text())["runs"])
    for k in [] if args.print_only else args.train_freqs:
        for seed in args.seeds:
            setting = _setting(k, args.resolution)
            key = f"{setting} seed={seed}"
            if key in results["runs"] and results["runs"][key].get("episodes") == args.episodes:
                continue
            out.mkdir(parents=True, exist_ok=True)
            config = TrainingConfig(
                scenario="merge",
                behaviour="mixed",
                observation="velocity_map",
                observation_params={}
                if args.resolution == 1.0
                else {"resolution": args.resolution},
                train_freq=k,
                episodes=args.episodes,
                seed=seed,
                checkpoint_every=max(args.episodes // 4, 1),
            )
            folder = out / setting.replace(" ", "_").replace("=", "") / f"s{seed}"
            load_before = os.getloadavg()[0]
            start = time.perf_counter()
            trainer = run_training(config, folder, resume=True, progress=not args.no_progress)
            minutes = (time.perf_counter() - start) / 60
            log = _training_log(folder / "episodes.csv")
            curve = []
            for window in np.array_split(np.arange(len(log["return"])), args.windows):
                curve.append({name: float(np.mean(values[window])) for name, values in log.items()})
            test_config = config.env_config()
            test_config.update(behaviour="aggressive")
            test_config.pop("reward")  # C, MF and DT do not depend on the reward
            model, _ = load_policy(folder / "final")
            report = evaluate(
                model, ENV_ID, test_config, args.test_episodes, args.test_seed, safe=True
            )
            results["runs"][key] = {
                "setting": setting,
                "seed": seed,
                "episodes": trainer.model.completed_episodes,
                "env_steps": trainer.model.num_timesteps,
                "minutes": minutes,
                "load_at_start": load_before,
                "curve": curve,
                "test": report.summary(),
            }
            print(f"{key}: {minutes:.1f} min, {_line(report)}", flush=True)
            own = json.loads(path.read_text())["runs"] if path.exists() else {}
            own[key] = results["runs"][key]
            path.write_text(json.dumps({"command": vars(args), "runs": own}, indent=2, default=str))
    _print_cpu_defaults(results)


def _setting(train_freq: int, resolution: float) -> str:
    return f"train_freq={train_freq} resolution={resolution:g}"


def _training_log(path: Path) -> dict[str, np.ndarray]:
    import csv

    with path.open() as file:
        rows = list(csv.DictReader(file))
    return {
        "return": np.array([float(r["return"]) for r in rows]),
        "crash %": np.array([100.0 * int(r["crashed"]) for r in rows]),
        "MF %": np.array([100.0 * (r["mission"] != "accomplished") for r in rows]),
    }


def _print_cpu_defaults(results: dict[str, Any]) -> None:
    groups: dict[str, list[dict[str, Any]]] = {}
    for run in results["runs"].values():
        # runs logged before resolution
        setting = run.get("setting") or _setting(run["train_freq"], 1.0)
        groups.setdefault(setting, []).append(run)
    if not groups:
        return
    windows = min(len(run["curve"]) for group in groups.values() for run in group)
    print(
        f"\nlearning curves: mean over seeds [95% t interval], {windows} windows of the training "
        "episodes"
    )
    for name in ("return", "crash %", "MF %"):
        print(f"  {name}")
        for setting, group in sorted(groups.items()):
            cells = []
            for w in range(windows):
                e = mean_interval(r["curve"][w][name] for r in group)
                cells.append(f"{e.value:6.1f} [{e.low:6.1f}, {e.high:6.1f}]")
            print(f"    {setting:30s} (n={len(group)}): " + "  ".join(cells))
    print(
        "  test, merge, aggressive HVs, mask on: mean over seeds [95% t interval]; wall time per "
        "run"
    )
    for setting, group in sorted(groups.items()):
        c = mean_interval(r["test"]["C"] for r in group)
        mf = mean_interval(r["test"]["MF"] for r in group)
        minutes = np.mean([r["minutes"] for r in group])
        steps = np.mean([r["env_steps"] / (60 * r["minutes"]) for r in group])
        load = np.mean([r["load_at_start"] for r in group])
        print(
            f"    {setting:30s} (n={len(group)}): C {c.value:5.1f} [{c.low:5.1f}, {c.high:5.1f}]  "
            f"MF {mf.value:5.1f} [{mf.low:5.1f}, {mf.high:5.1f}]  {minutes:5.1f} min/run  "
            f"{steps:5.1f} env steps/s (load {load:.1f})"
        )


def _csv_columns(path: Path) -> dict[str, np.ndarray] | None:
    """A CSV log's numeric columns (None if the run has no such log)."""
    if not path.is_file() or path.stat().st_size == 0:
        return None
    with path.open(newline="") as file:
        rows = list(csv.DictReader(file))
    columns: dict[str, np.ndarray] = {}
    for key in rows[0] if rows else ():
        try:
            columns[key] = np.array([float(row[key]) for row in rows])
        except ValueError:
            columns[key] = np.array([row[key] for row in rows])
    return columns


def curves(args: argparse.Namespace) -> None:
    """Print (and plot) the learning curves of training runs: per window of episodes, the share of
    mission failures and crashes and the mean learner return (``episodes.csv``); the validation
    curve (``validation.csv``: MF and C per behaviour at each validation, the kept best marked);
    and what the learner saw (``learning.csv``: TD loss, mean Q, gradient norm per window)."""
    runs, validations, learnings = {}, {}, {}
    for folder in args.folders:
        name, _, path = folder.rpartition("=") if "=" in folder else (Path(folder).name, "", folder)
        runs[name] = _training_log(Path(path) / "episodes.csv")
        validations[name] = _csv_columns(Path(path) / "validation.csv")
        learnings[name] = _csv_columns(Path(path) / "learning.csv")
    window = args.window
    print(f"per {window} training episodes: MF % / crash % / mean learner return")
    for name, log in runs.items():
        cells = []
        for start in range(0, len(log["return"]), window):
            part = slice(start, start + window)
            mission_failure, crash = log["MF %"][part].mean(), log["crash %"][part].mean()
            cells.append(f"{mission_failure:.0f}/{crash:.0f}/{log['return'][part].mean():.1f}")
        print(f"  {name}: " + "  ".join(cells))
    for name, learning in learnings.items():
        if learning is None:
            continue
        print(
            f"  {name}, per {window} episodes: TD loss / mean Q / gradient norm (before clipping)"
        )
        cells = []
        for start in range(0, len(learning["episode"]), window):
            part = slice(start, start + window)
            stepped = learning["updates"][part] > 0
            if stepped.any():
                values = [
                    float(np.nanmean(learning[key][part][stepped]))
                    for key in ("loss", "q_mean", "grad_norm")
                ]
                cells.append("/".join(f"{v:.3g}" for v in values))
        print("    " + "  ".join(cells))
    for name, validation in validations.items():
        if validation is None:
            continue
        print(f"  {name}, validation (MF % / C %, * = kept in best/):")
        for behaviour in dict.fromkeys(validation["behaviour"]):
            rows = validation["behaviour"] == behaviour
            cells = [
                f"{int(e)}: {mf:.0f}/{c:.0f}{'*' if b else ''}"
                for e, mf, c, b in zip(
                    validation["episode"][rows],
                    validation["MF"][rows],
                    validation["C"][rows],
                    validation["best"][rows],
                    strict=True,
                )
            ]
            print(f"    {behaviour:12s} " + "  ".join(cells))
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        panels = (
            2
            + any(v is not None for v in validations.values())
            + any(v is not None for v in learnings.values())
        )
        fig, axes = plt.subplots(1, panels, figsize=(5 * panels, 3.5), sharex=True)
        for name, log in runs.items():
            episodes = np.arange(1, len(log["return"]) + 1)
            for ax, key in zip(axes, ("MF %", "crash %"), strict=False):
                smooth = np.convolve(log[key], np.ones(window) / window, mode="valid")
                ax.plot(episodes[window - 1 :], smooth, label=name)
        for ax, title in zip(
            axes,
            ("mission failed [% of training episodes]", "crash [% of training episodes]"),
            strict=False,
        ):
            ax.set_title(f"{title}, mean of {window}", fontsize=9)
        index = 2
        if any(v is not None for v in validations.values()):
            ax = axes[index]
            for name, validation in validations.items():
                if validation is None:
                    continue
                for behaviour in dict.fromkeys(validation["behaviour"]):
                    rows = validation["behaviour"] == behaviour
                    ax.plot(
                        validation["episode"][rows],
                        validation["MF"][rows],
                        marker="o",
                        label=f"{name}, {behaviour}",
                    )
                    kept = rows & (validation["best"] == 1)
                    ax.plot(validation["episode"][kept], validation["MF"][kept], "k*", markersize=9)
            ax.set_title("validation MF [%] (★: kept in best/)", fontsize=9)
            ax.legend(fontsize=7)
            index += 1
        if any(v is not None for v in learnings.values()):
            ax = axes[index]
            for name, learning in learnings.items():
                if learning is None:
                    continue
                stepped = learning["updates"] > 0
                q = np.convolve(
                    np.nan_to_num(learning["q_mean"]), np.ones(window) / window, mode="valid"
                )
                ax.plot(learning["episode"][window - 1 :], q, label=f"{name}: mean Q")
                ax.plot(
                    learning["episode"][stepped],
                    learning["grad_norm"][stepped],
                    alpha=0.3,
                    label=f"{name}: gradient norm",
                )
            ax.set_yscale("symlog")
            ax.set_title("what the learner saw", fontsize=9)
            ax.legend(fontsize=7)
        for ax in axes:
            ax.set_xlabel("training episode")
            ax.grid(alpha=0.3)
        axes[0].legend()
        fig.tight_layout()
        fig.savefig(args.png, dpi=120)
        print(f"figure: {args.png}")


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
            raise SystemExit(
                f"summary: {path} mixes training seeds {sorted(seeds)}; give one folder per seed"
            )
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
            **{key: _over_seeds(t[key] for t in tests.values()) for key in ("C", "MF", "DT")},
        }
    print("\nmean over training seeds, 95% t interval")
    for label, row in report.items():
        c, mf, dt = row["C"], row["MF"], row["DT"]
        print(
            f"{label:32s} n={len(row['seeds'])}  C {c[0]:.1f}{_bounds(c)}  MF "
            f"{mf[0]:.1f}{_bounds(mf)}  "
            f"DT {dt[0]:.1f}{_bounds(dt)}"
        )
    # the criterion: social+mask fails fewer missions than egoistic+mask, and crashes less with the
    # mask
    for first, second, keys in (
        ("social_mask", "egoistic_mask", ("MF", "C")),
        ("social_mask", "social_mask, mask off at test", ("C",)),
    ):
        a, b = by_label.get(first, {}), by_label.get(second, {})
        paired = sorted(set(a) & set(b))
        for key in keys if paired else ():
            gap = _over_seeds(a[s][key] - b[s][key] for s in paired)
            report[f"{first} - {second} {key}"] = {"seeds": paired, key: gap}
            print(
                f"{first} − {second}, {key}, paired over {len(paired)} seeds: {gap[0]:+.1f} "
                f"pp{_bounds(gap, '+')}"
            )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))


def _test_summaries(folder: Path, prefix: str = "") -> dict[tuple[str, bool], dict[str, Any]]:
    """(behaviour, mask) -> the summary.json of ``mixedtraffic evaluate --out
    <folder>/<prefix>test-<behaviour>[-nomask]``."""
    found = {}
    for path in sorted(folder.glob(f"{prefix}test-*/summary.json")):
        summary = json.loads(path.read_text())
        found[(summary["situation"]["behaviour"], bool(summary["mask"]))] = summary
    return found


def _chosen_prefix(folder: Path) -> str:
    """The test folders' prefix of the run's snapshot chosen on validation (``snapshots --json``
    written to ``<folder>/snapshots-validation.json``): ``snapshot-N-`` for ``episode-N``, none
    when the final policy scored best."""
    path = folder / "snapshots-validation.json"
    if not path.is_file():
        raise SystemExit(f"seeds --chosen: {folder} has no snapshots-validation.json "
                         f"(run `benchmarks/learning.py snapshots {folder} --json {path}` first)")
    (result,) = json.loads(path.read_text()).values()
    best = result["best"]
    return "" if best == "final" else f"snapshot-{best.removeprefix('episode-')}-"


def seeds(args: argparse.Namespace) -> None:
    # arm -> training seed -> (behaviour, mask) -> test summary
    arms: dict[str, dict[int, dict[tuple[str, bool], dict[str, Any]]]] = {}
    for spec in args.runs:
        arm, _, folder = spec.partition("=")
        if not folder:
            raise SystemExit(
                f"seeds: {spec!r} must be ARM=FOLDER (e.g. social=runs/merge-social-vm-s0)"
            )
        prefix = _chosen_prefix(Path(folder)) if args.chosen else ""
        tests = _test_summaries(Path(folder), prefix)
        if not tests:
            raise SystemExit(
                f"seeds: {folder} has no {prefix}test-*/summary.json (run `mixedtraffic evaluate "
                "--out` first)"
            )
        seed = int(json.loads((Path(folder) / "config.json").read_text())["seed"])
        if seed in arms.setdefault(arm, {}):
            raise SystemExit(f"seeds: arm {arm!r} has training seed {seed} twice")
        arms[arm][seed] = tests
    behaviours = [
        b
        for b in ("aggressive", "moderate", "conservative")
        if any((b, m) in t for runs in arms.values() for t in runs.values() for m in (True, False))
    ]
    report: dict[str, Any] = {}
    for behaviour in behaviours:
        print(f"\n{behaviour} HVs: per training seed, 95 % Wilson intervals (DT: t interval)")
        print(f"{'arm':22s} {'seed':>4s} {'n':>4s}  {'C %':18s} {'MF %':18s} {'DT m':20s}")
        for arm, runs in arms.items():
            for mask in (True, False):
                label = arm if mask else f"{arm}, mask off"
                cells = {
                    seed: tests[(behaviour, mask)]
                    for seed, tests in sorted(runs.items())
                    if (behaviour, mask) in tests
                }
                for seed, t in cells.items():
                    print(f"{label:22s} {seed:4d} {t['episodes']:4d}  "
                          f"{t['C']:5.1f} [{t['C_low']:4.1f}, {t['C_high']:4.1f}]  "
                          f"{t['MF']:5.1f} [{t['MF_low']:4.1f}, {t['MF_high']:5.1f}] "
                          f"{t['DT']:6.1f} [{t['DT_low']:5.1f}, {t['DT_high']:5.1f}]")
                if cells:
                    report.setdefault(behaviour, {})[label] = {
                        "seeds": list(cells),
                        **{
                            key: _over_seeds(t[key] for t in cells.values())
                            for key in ("C", "MF", "DT")
                        },
                    }
        print(f"mean over training seeds, 95 % t interval ({behaviour} HVs)")
        for label, row in report.get(behaviour, {}).items():
            c, mf, dt = row["C"], row["MF"], row["DT"]
            print(
                f"  {label:22s} n={len(row['seeds'])}  C {c[0]:.1f}{_bounds(c)}  MF "
                f"{mf[0]:.1f}{_bounds(mf)}  "
                f"DT {dt[0]:.1f}{_bounds(dt)}"
            )
        if args.social in arms and args.egoistic in arms:
            a, b = arms[args.social], arms[args.egoistic]
            paired = sorted(
                s
                for s in set(a) & set(b)
                if (behaviour, True) in a[s] and (behaviour, True) in b[s]
            )
            for key in ("MF", "C", "DT") if paired else ():
                gap = _over_seeds(
                    a[s][(behaviour, True)][key] - b[s][(behaviour, True)][key] for s in paired
                )
                report[behaviour][f"{args.social} - {args.egoistic} {key}"] = {
                    "seeds": paired,
                    key: gap,
                }
                print(f"  {args.social} − {args.egoistic}, {key}, paired over {len(paired)} seeds: "
                      f"{gap[0]:+.1f}{_bounds(gap, '+')}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))


def snapshots(args: argparse.Namespace) -> None:
    th.set_num_threads(1)
    report: dict[str, Any] = {}
    for run in map(Path, args.runs):
        folders = sorted((run / "snapshots").glob("episode-*"))
        if not folders:
            raise SystemExit(
                f"snapshots: {run} has no snapshots/episode-* (train it with --keep-snapshots)"
            )
        cards = {folder: read_card(folder) for folder in folders}
        final = run / "final"
        final_card = read_card(final) if final.is_dir() else None
        if (
            final_card
            and final_card["progress"]["episodes"] != cards[folders[-1]]["progress"]["episodes"]
        ):
            cards[final] = final_card  # unless the last snapshot is the final policy
        rows: dict[str, dict[str, Any]] = {}
        for folder, card in cards.items():
            row: dict[str, Any] = {"episodes": int(card["progress"]["episodes"])}
            policy = None
            for behaviour in args.behaviours:
                path = folder / f"val-{behaviour}-{args.seed}x{args.episodes}.json"
                if not path.exists():
                    policy = policy or load_policy(folder)[0]
                    config = situation_config(card["config"], {"behaviour": behaviour})
                    result = evaluate(
                        policy, config.env_id, config.env_config(), args.episodes, args.seed
                    )
                    path.write_text(json.dumps(result.summary(), indent=2))
                row[behaviour] = json.loads(path.read_text())
            row["score"] = float(np.mean([row[b]["MF"] + row[b]["C"] for b in args.behaviours]))
            rows[folder.name] = row
            cells = "  ".join(
                f"{b}: MF {row[b]['MF']:5.1f} [{row[b]['MF_low']:4.1f}, {row[b]['MF_high']:5.1f}]  "
                f"C {row[b]['C']:4.1f}"
                for b in args.behaviours
            )
            print(
                f"{run.name} {folder.name:14s} ({row['episodes']:5d} episodes)  {cells}  score "
                f"{row['score']:5.1f}",
                flush=True,
            )
        best = min(rows, key=lambda name: rows[name]["score"])
        print(f"{run.name}: lowest score {rows[best]['score']:.1f} at {best} "
              f"({args.episodes} validation episodes from seed {args.seed}, "
              f"{', '.join(args.behaviours)} HVs)")
        report[str(run)] = {"best": best, "snapshots": rows}
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))


GAINS = {  # gain -> (label, social-over-egoistic gain from the two arms' test summaries)
    "PG_safety": ("PG_safety pp", lambda s, e: e["C"] - s["C"]),
    "PG_efficiency": ("PG_efficiency %", lambda s, e: 100 * (s["DT"] - e["DT"]) / e["DT"]),
    "MF_gain": ("MF gain pp", lambda s, e: e["MF"] - s["MF"]),
}


def _level_result(
    run: Path,
    card: dict[str, Any],
    cell: tuple[float, float],
    episodes: int,
    seed: int,
    cache: dict[str, Any],
) -> dict[str, Any]:
    """The test summary of ``run``'s final policy at (lateral, longitudinal) = ``cell``, mask on:
    read from ``<run>/levels/``, or measured there (the policy loads once per run, in ``cache``)."""
    lateral, longitudinal = cell
    path = run / "levels" / f"lat{lateral:g}-lon{longitudinal:g}-{seed}x{episodes}.json"
    if not path.exists():
        if "policy" not in cache:
            cache["policy"] = load_policy(run / "final")[0]
        behaviour = {"lateral": lateral, "longitudinal": longitudinal}
        config = situation_config(card["config"], {"behaviour": behaviour})
        result = evaluate(cache["policy"], config.env_id, config.env_config(), episodes, seed)
        path.parent.mkdir(exist_ok=True)
        temporary = path.with_suffix(".tmp")
        temporary.write_text(json.dumps(result.summary(), indent=2))
        os.replace(temporary, path)
    summary: dict[str, Any] = json.loads(path.read_text())
    return summary


def levels(args: argparse.Namespace) -> None:
    th.set_num_threads(1)
    for value in [*args.levels, *args.grid]:
        if not 0.0 <= value <= 1.0:
            raise SystemExit(f"levels: every level must lie in [0, 1], got {value:g}")
    diagonal = [(v, v) for v in args.levels]
    off = [(a, o) for a in args.grid for o in args.grid if (a, o) not in diagonal]
    cells = [(cell, args.episodes) for cell in diagonal] + [
        (cell, args.grid_episodes) for cell in off
    ]
    # arm -> training seed -> cell -> test summary
    arms: dict[str, dict[int, dict[tuple[float, float], dict[str, Any]]]] = {}
    for spec in args.runs:
        arm, _, folder = spec.partition("=")
        if not folder:
            raise SystemExit(
                f"levels: {spec!r} must be ARM=FOLDER (e.g. social=runs/merge-social-vm-s0)"
            )
        run = Path(folder)
        if not (run / "final").is_dir():
            raise SystemExit(
                f"levels: {run} has no final/ policy (a finished `mixedtraffic train` run)"
            )
        card = read_card(run / "final")
        seed = int(card["config"]["seed"])
        if seed in arms.setdefault(arm, {}):
            raise SystemExit(f"levels: arm {arm!r} has training seed {seed} twice")
        cache: dict[str, Any] = {}
        arms[arm][seed] = {}
        for cell, episodes in cells:
            arms[arm][seed][cell] = _level_result(run, card, cell, episodes, args.seed, cache)
            t = arms[arm][seed][cell]
            print(
                f"{arm:9s} seed {seed}  lateral {cell[0]:g} longitudinal {cell[1]:g}  "
                f"n={t['episodes']}  "
                f"C {t['C']:5.1f} [{t['C_low']:4.1f}, {t['C_high']:4.1f}]  "
                f"MF {t['MF']:5.1f} [{t['MF_low']:4.1f}, {t['MF_high']:5.1f}]  DT {t['DT']:6.1f}",
                flush=True,
            )
    for needed in (args.social, args.egoistic):
        if needed not in arms:
            raise SystemExit(f"levels: no run of arm {needed!r} (give {needed}=FOLDER)")
    social, egoistic = arms[args.social], arms[args.egoistic]
    paired = sorted(set(social) & set(egoistic))
    if not paired:
        raise SystemExit(
            f"levels: arms {args.social!r} and {args.egoistic!r} share no training seed"
        )
    print(
        f"\nmask on, {args.episodes} episodes per level from seed {args.seed}; mean over training "
        "seeds "
        f"{paired} with 95 % t intervals; gains paired by seed"
    )
    header = "".join(f"  {GAINS[g][0]:>26s}" for g in GAINS)
    print(
        f"{'level':>5s}  {'C % soc / ego':>13s}  {'MF % soc / ego':>14s}  "
        f"{'DT m soc / ego':>15s}{header}"
    )
    report: dict[str, Any] = {
        "seeds": paired,
        "episodes": args.episodes,
        "seed": args.seed,
        "levels": {},
        "grid": {},
    }

    def row(cell: tuple[float, float]) -> dict[str, Any]:
        means = {
            f"{key}_{arm}": _over_seeds(runs[s][cell][key] for s in paired)
            for arm, runs in ((args.social, social), (args.egoistic, egoistic))
            for key in ("C", "MF", "DT")
        }
        gains = {g: _over_seeds(gain(social[s][cell], egoistic[s][cell]) for s in paired)
                 for g, (_, gain) in GAINS.items()}
        return {**means, **gains}

    for cell, _ in cells[: len(diagonal)]:
        r = report["levels"][f"{cell[0]:g}"] = row(cell)
        soc, ego = args.social, args.egoistic
        gains = "".join(f"  {r[g][0]:+7.1f}{_bounds(r[g], '+'):>19s}" for g in GAINS)
        print(f"{cell[0]:5g}  {r['C_' + soc][0]:5.1f} / {r['C_' + ego][0]:5.1f}  "
              f"{r['MF_' + soc][0]:6.1f} / {r['MF_' + ego][0]:5.1f}  {r['DT_' + soc][0]:6.1f} / "
              f"{r['DT_' + ego][0]:6.1f}"
              f"{gains}")
    if len(diagonal) > 1:
        x = np.array(args.levels, dtype=float)
        for g, (label, gain) in GAINS.items():
            slopes = [
                float(
                    np.polyfit(
                        x,
                        [gain(social[s][c], egoistic[s][c]) for c, _ in cells[: len(diagonal)]],
                        1,
                    )[0]
                )
                for s in paired
            ]
            slope = report.setdefault("slopes", {})[g] = _over_seeds(slopes)
            print(
                f"slope of {label} over the levels (per unit level): "
                f"{slope[0]:+.1f}{_bounds(slope, '+')}  "
                f"per seed: {', '.join(f'{v:+.1f}' for v in slopes)}"
            )
    if args.grid:
        print(f"\nlateral x longitudinal grid ({args.grid_episodes} episodes off the diagonal): "
              "PG_safety pp and MF gain pp, mean over seeds [95 % t interval]")
        for lateral in args.grid:
            for longitudinal in args.grid:
                cell = (lateral, longitudinal)
                r = report["grid"][f"{lateral:g},{longitudinal:g}"] = row(cell)
                print(
                    f"  lateral {lateral:g} longitudinal {longitudinal:g}:  PG_safety "
                    f"{r['PG_safety'][0]:+5.1f}"
                    f"{_bounds(r['PG_safety'], '+')}  MF gain "
                    f"{r['MF_gain'][0]:+5.1f}{_bounds(r['MF_gain'], '+')}"
                )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2))
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        figure, axes = plt.subplots(1, len(GAINS), figsize=(4.2 * len(GAINS), 3.4))
        for axis, (g, (label, _)) in zip(axes, GAINS.items(), strict=True):
            values = [report["levels"][f"{v:g}"][g] for v in args.levels]
            mean = np.array([v[0] for v in values])
            axis.plot(args.levels, mean, "o-", color="C0")
            if len(paired) > 1:
                axis.fill_between(
                    args.levels,
                    [v[1] for v in values],
                    [v[2] for v in values],
                    color="C0",
                    alpha=0.2,
                    label=f"95 % t interval, {len(paired)} seeds",
                )
                axis.legend(fontsize=8)
            axis.axhline(0, color="grey", lw=0.8)
            axis.set_xlabel("HV aggressiveness level")
            axis.set_ylabel(label)
        figure.tight_layout()
        figure.savefig(args.png, dpi=120)
        print(f"figure: {args.png}")


def _over_seeds(values: Iterable[float]) -> tuple[float, float, float]:
    """Mean over training seeds with its 95 % t interval; the bounds are nan for one seed, which
    gives no interval (``mean_interval`` would give a zero-width one)."""
    data = list(values)
    estimate = mean_interval(data)
    if len(data) == 1:
        return estimate.value, math.nan, math.nan
    return estimate.value, estimate.low, estimate.high


def _bounds(estimate: tuple[float, float, float], sign: str = "") -> str:
    """`` [low, high]`` of an :func:`_over_seeds` triple, or a note that one seed gives none."""
    if math.isnan(estimate[1]):
        return " (one seed: no interval)"
    return f" [{estimate[1]:{sign}.1f}, {estimate[2]:{sign}.1f}]"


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
    t.add_argument(
        "--train-freq",
        type=int,
        nargs="+",
        default=[1, 2, 4],
        help="gradient steps every k env steps",
    )
    t.add_argument("--pipelines", nargs="*", choices=["kinematics", "velocitymap"], default=[])
    t.add_argument(
        "--resolutions",
        type=float,
        nargs="*",
        default=[],
        help="also VelocityMap at these pixel sizes [m/px]",
    )
    q = sub.add_parser("quality")
    q.add_argument("--episodes", type=int, default=600)
    q.add_argument("--prefill", type=int, default=50)
    q.add_argument("--rotation-steps", type=int, default=1_000)
    q.add_argument(
        "--reward-scale", type=float, default=1.0, help="SafeDQN reward_scale (stored rewards)"
    )
    q.add_argument(
        "--share-experience",
        action="store_true",
        help="partners' transitions go into the buffer too",
    )
    q.add_argument(
        "--social",
        type=json_object,
        default={},
        help="social_sum arguments as JSON, e.g. '{\"average\": true}'",
    )
    q.add_argument("--phi", type=float, default=45.0, help="φ of the social runs [°]")
    q.add_argument("--test-episodes", type=int, default=200)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--test-seed", type=int, default=100_000)
    q.add_argument("--runs", nargs="+", default=["social_mask", "egoistic_mask", "social_nomask"])
    q.add_argument(
        "--scripted", nargs="*", default=[], choices=["yielding", "blocking", "keep-headway"]
    )
    q.add_argument("--out", default="runs/bench_learning")
    q.add_argument("--no-progress", action="store_true")
    d = sub.add_parser("cpu-defaults")
    d.add_argument("--episodes", type=int, default=600)
    d.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    d.add_argument("--train-freqs", type=int, nargs="+", default=[4, 1])
    d.add_argument(
        "--resolution", type=float, default=1.0, help="VelocityMap pixel size [m/px] of these runs"
    )
    d.add_argument("--windows", type=int, default=5)
    d.add_argument("--test-episodes", type=int, default=100)
    d.add_argument("--test-seed", type=int, default=100_000)
    d.add_argument("--out", default="runs/cpu_defaults")
    d.add_argument(
        "--also", nargs="*", default=[], help="other cpu-defaults folders to print with these runs"
    )
    d.add_argument("--print-only", action="store_true", help="train nothing, print the runs found")
    d.add_argument("--no-progress", action="store_true")
    c = sub.add_parser("curves")
    c.add_argument("folders", nargs="+", help="training run folders (NAME=FOLDER to name a run)")
    c.add_argument("--window", type=int, default=500, help="episodes per window")
    c.add_argument("--png", help="also plot the curves to this file")
    m = sub.add_parser("summary")
    m.add_argument("folders", nargs="+", help="output folders of `quality` runs")
    m.add_argument("--json", help="also write the means and the paired gaps to this file")
    e = sub.add_parser("seeds")
    e.add_argument(
        "runs",
        nargs="+",
        help="ARM=FOLDER: training run folders with `evaluate --out FOLDER/test-*` results",
    )
    e.add_argument("--social", default="social", help="arm whose paired gaps are taken ...")
    e.add_argument("--egoistic", default="egoistic", help="... against this arm")
    e.add_argument("--json", help="also write the means and the paired gaps to this file")
    e.add_argument(
        "--chosen",
        action="store_true",
        help="use each run's snapshot chosen on validation (snapshots-validation.json), "
        "tested into FOLDER/snapshot-N-test-*, instead of its final checkpoint's FOLDER/test-*",
    )
    n = sub.add_parser("snapshots")
    n.add_argument(
        "runs",
        nargs="+",
        help="training run folders made with `mixedtraffic train --keep-snapshots`",
    )
    n.add_argument("--behaviours", nargs="+", default=["aggressive"],
                   choices=["aggressive", "moderate", "conservative", "mixed"])
    n.add_argument("--episodes", type=int, default=60, help="validation episodes per behaviour")
    n.add_argument("--seed", type=int, default=200_000, help="seed of the first validation episode")
    n.add_argument(
        "--json", help="also write every snapshot's results and the best one to this file"
    )
    v = sub.add_parser("levels")
    v.add_argument(
        "runs", nargs="+", help="ARM=FOLDER: finished training runs (one per arm and training seed)"
    )
    v.add_argument("--levels", type=float, nargs="+", default=[0.0, 0.25, 0.5, 0.75, 1.0],
                   help="aggressiveness levels in [0, 1] (lateral = longitudinal)")
    v.add_argument(
        "--grid",
        type=float,
        nargs="*",
        default=[],
        help="also the lateral x longitudinal grid of these levels",
    )
    v.add_argument("--episodes", type=int, default=300, help="test episodes per level")
    v.add_argument(
        "--grid-episodes",
        type=int,
        default=200,
        help="test episodes per grid cell off the diagonal",
    )
    v.add_argument("--seed", type=int, default=100_000, help="seed of the first test episode")
    v.add_argument("--social", default="social", help="arm whose gains are taken ...")
    v.add_argument("--egoistic", default="egoistic", help="... over this arm")
    v.add_argument("--json", help="also write the table, the slopes and the grid to this file")
    v.add_argument("--png", help="also plot each gain against the level to this file")
    args = parser.parse_args()
    {
        "throughput": throughput,
        "quality": quality,
        "summary": summary,
        "cpu-defaults": cpu_defaults,
        "curves": curves,
        "seeds": seeds,
        "snapshots": snapshots,
        "levels": levels,
    }[args.what](args)


if __name__ == "__main__":
    main()
