"""The learner's ablation at a course budget: which change makes learning work on every seed.

Each *arm* is a set of SafeDQN overrides against the paper's hyper-parameters (``paper``). Every
arm trains the same seeds at the same budget (kinematics + MLP, merge, mixed HV behaviours, mask
on), validates every ``--every`` episodes, and is measured the same way:

- validation: ``mixedtraffic train``'s own, every ``--every`` episodes, ``--val-episodes``
  aggressive merges from seed 300000 (disjoint from the test seeds); the *chosen* policy is the
  run's ``best/`` (lowest MF + C there), and the *swing* is the mean absolute change of
  validation MF between consecutive validations from ε's floor on;
- test: the final and the chosen policy on ``--test-episodes`` aggressive merges from seed
  100000, mask on; the final policy also with the mask off;
- what the learner saw (``learning.csv``): median gradient norm, mean Q of the sampled pairs
  and the TD loss over the last 100 episodes, unsafe pairs stored, and the training wall time.

Run the jobs with two workers (one per core), then print the table::

    python benchmarks/ablation.py run --root benchmark-output/ablation --worker 0/2 &
    python benchmarks/ablation.py run --root benchmark-output/ablation --worker 1/2 &
    python benchmarks/ablation.py report --root benchmark-output/ablation

Every job writes ``<root>/<arm>-phi<φ>-s<seed>/result.json`` when it is done, and a killed
worker resumes its training from the run's checkpoint.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from mixedtraffic.evaluation.metrics import evaluate, mean_interval
from mixedtraffic.experiments.runs import situation_config
from mixedtraffic.learning.checkpoint_io import load_policy, read_card
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.learning.training_run import run_training, validation_rows

VALIDATION_SEED = 300_000
TEST_SEED = 100_000

ARMS: dict[str, dict[str, Any]] = {
    "paper": {},  # PAPER_HYPERPARAMETERS: Huber, scale 1, buffer 8,000, hard target every 300 steps
    "mean": {"loss": "mse", "reward_scale": 0.01},  # Q estimates the mean; the mission step ≈ 1.4
    "kept": {"unsafe_buffer_size": 20_000},  # unsafe pairs never overwritten (paper §7)
    # Polyak, lower lr
    "soft": {"tau": 0.005, "target_update_interval": 1, "learning_rate": 2.5e-4},
    "buffer": {"buffer_size": 50_000},
    "combined": {
        "loss": "mse",
        "reward_scale": 0.01,
        "unsafe_buffer_size": 20_000,
        "tau": 0.005,
        "target_update_interval": 1,
        "learning_rate": 2.5e-4,
        "buffer_size": 50_000,
    },
}
EGOISTIC_ARMS = ("paper", "mean", "combined")  # the arms also trained at φ = 0, for the paired gap


def jobs(arms: list[str], seeds: list[int]) -> list[tuple[str, float, int]]:
    out = [(arm, 45.0, seed) for seed in seeds for arm in arms]
    out += [(arm, 0.0, seed) for seed in seeds for arm in arms if arm in EGOISTIC_ARMS]
    return out


def job_folder(root: Path, arm: str, phi: float, seed: int) -> Path:
    return root / f"{arm}-phi{phi:g}-s{seed}"


def _test(
    folder: Path, card: dict[str, Any], episodes: int, seed: int, safe: bool, cache: Path
) -> dict[str, Any]:
    """The test summary of a checkpoint on aggressive merges (cached in ``cache``)."""
    if cache.exists():
        return json.loads(cache.read_text())
    policy = load_policy(folder)[0]
    config = situation_config(card["config"], {"behaviour": "aggressive"})
    result = evaluate(
        policy, config.env_id, config.env_config(), episodes, seed, safe=safe
    ).summary()
    cache.write_text(json.dumps(result, indent=2))
    return result


def run_job(root: Path, arm: str, phi: float, seed: int, args: argparse.Namespace) -> None:
    folder = job_folder(root, arm, phi, seed)
    if (folder / "result.json").exists():
        return
    config = TrainingConfig(
        scenario="merge",
        phi_degrees=phi,
        seed=seed,
        episodes=args.episodes,
        checkpoint_every=args.every,
        validation_episodes=args.val_episodes,
        validation_seed=VALIDATION_SEED,
        validation_behaviours=["aggressive"],
        preset="paper",  # each arm's overrides are against the paper's table
        dqn=dict(ARMS[arm]),
    )
    started = time.perf_counter()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="resume: no checkpoint", category=UserWarning)
        run_training(config, folder, resume=True, progress=False)
    train_s = time.perf_counter() - started
    # the first (uninterrupted) training's wall time, validation included
    timing = folder / "train-seconds.json"
    if not timing.exists():
        timing.write_text(json.dumps({"seconds": train_s}))
    floor = args.episodes // 2  # exploration_fraction 0.5: ε reaches its floor half-way
    validation = {int(row["episode"]): {"MF": float(row["MF"]), "C": float(row["C"])}
                  for row in validation_rows(folder)}
    chosen = int(json.loads((folder / "best" / "validation.json").read_text())["episode"])
    final_card = read_card(folder / "final")
    final = _test(folder / "final", final_card, args.test_episodes, TEST_SEED, True,
                  folder / f"test-final-{TEST_SEED}x{args.test_episodes}.json")
    best = final if chosen == args.episodes else _test(
        folder / "best", read_card(folder / "best"), args.test_episodes, TEST_SEED, True,
        folder / f"test-best-{TEST_SEED}x{args.test_episodes}.json")
    unmasked = _test(folder / "final", final_card, args.off_episodes, TEST_SEED, False,
                     folder / f"test-final-off-{TEST_SEED}x{args.off_episodes}.json")
    with (folder / "learning.csv").open(newline="") as file:
        rows = [row for row in csv.DictReader(file) if row["updates"] != "0"][-100:]

    def median(key: str) -> float:
        values = [float(row[key]) for row in rows if row[key] not in ("nan", "")]
        return float(np.median(values)) if values else math.nan

    last = rows[-1] if rows else {}
    mf_series = [validation[n]["MF"] for n in sorted(validation) if n >= floor]
    result = {
        "arm": arm,
        "phi": phi,
        "seed": seed,
        "dqn": ARMS[arm],
        "episodes": args.episodes,
        "train_seconds": json.loads(timing.read_text())["seconds"],
        "validation": validation,
        "swing": float(np.mean(np.abs(np.diff(mf_series)))) if len(mf_series) > 1 else math.nan,
        "chosen": chosen,
        "final": final,
        "best": best,
        "mask_off": unmasked,
        "grad_norm_median": median("grad_norm"),
        "q_mean": median("q_mean"),
        "loss": median("loss"),
        "unsafe_stored": int(last.get("unsafe_stored", 0)),
        "kept_rows": int(last.get("kept_rows", 0)),
    }
    (folder / "result.json").write_text(json.dumps(result, indent=2))
    print(
        f"{folder.name}: final MF {final['MF']:.1f} C {final['C']:.1f} | chosen at {chosen} MF "
        f"{best['MF']:.1f} "
        f"C {best['C']:.1f} | mask off C {unmasked['C']:.1f} | {result['train_seconds']:.0f} s",
        flush=True,
    )


def run(args: argparse.Namespace) -> None:
    th.set_num_threads(1)
    index, count = (int(part) for part in args.worker.split("/"))
    root = Path(args.root)
    root.mkdir(parents=True, exist_ok=True)
    for position, (arm, phi, seed) in enumerate(jobs(args.arms, args.seeds)):
        if position % count == index:
            run_job(root, arm, phi, seed, args)


def _over(values: list[float]) -> str:
    if not values:
        return "—"
    mean, low, high = (
        mean_interval(values).interval() if len(values) > 1 else (values[0], math.nan, math.nan)
    )
    sd = float(np.std(values, ddof=1)) if len(values) > 1 else math.nan
    return f"{mean:5.1f} [{low:5.1f}, {high:5.1f}] sd {sd:4.1f}"


def report(args: argparse.Namespace) -> None:
    root = Path(args.root)
    results = [json.loads(p.read_text()) for p in sorted(root.glob("*/result.json"))]
    if not results:
        raise SystemExit(f"report: no {root}/*/result.json yet (run the workers first)")
    by: dict[tuple[str, float], dict[int, dict[str, Any]]] = {}
    for r in results:
        by.setdefault((r["arm"], r["phi"]), {})[r["seed"]] = r
    print(
        f"aggressive merges, mask on, test seeds {TEST_SEED}+; per seed MF % (final | chosen on "
        "validation)"
    )
    for (arm, phi), runs in sorted(
        by.items(), key=lambda item: (-item[0][1], list(ARMS).index(item[0][0]))
    ):
        seeds = sorted(runs)
        per_seed = "  ".join(
            f"s{s}: {runs[s]['final']['MF']:5.1f} | {runs[s]['best']['MF']:5.1f}" for s in seeds
        )
        print(
            f"\n{arm} φ={phi:g}  ({len(seeds)} seeds, {results[0]['episodes']} episodes)  "
            f"{per_seed}"
        )
        for label, key in (("final MF", ("final", "MF")), ("chosen MF", ("best", "MF")),
                           ("final C", ("final", "C")), ("chosen C", ("best", "C")),
                           ("mask-off C", ("mask_off", "C"))):
            print(f"  {label:11s} {_over([runs[s][key[0]][key[1]] for s in seeds])}")
        for label, key in (
            ("swing pp", "swing"),
            ("grad norm", "grad_norm_median"),
            ("mean Q", "q_mean"),
            ("train s", "train_seconds"),
            ("unsafe", "unsafe_stored"),
        ):
            values = [float(runs[s][key]) for s in seeds]
            print(f"  {label:11s} " + "  ".join(f"{v:8.3g}" for v in values))
    for arm in EGOISTIC_ARMS:
        social, egoistic = by.get((arm, 45.0), {}), by.get((arm, 0.0), {})
        paired = sorted(set(social) & set(egoistic))
        if paired:
            for which in ("final", "best"):
                gaps = [egoistic[s][which]["MF"] - social[s][which]["MF"] for s in paired]
                shown = sum(g >= 30 for g in gaps)
                print(
                    f"\n{arm}: egoistic − social MF ({which}), paired over seeds {paired}: "
                    f"{_over(gaps)}; "
                    f"{shown} of {len(paired)} seeds ≥ 30 pp"
                )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    sub = parser.add_subparsers(dest="what", required=True)
    r = sub.add_parser("run")
    r.add_argument("--root", default="benchmark-output/ablation")
    r.add_argument("--worker", default="0/1", help="I/N: run every N-th job from the I-th")
    r.add_argument("--arms", nargs="+", default=list(ARMS), choices=list(ARMS))
    r.add_argument("--seeds", nargs="+", type=int, default=[7, 8, 9])
    r.add_argument("--episodes", type=int, default=1_000)
    r.add_argument("--every", type=int, default=125)
    r.add_argument("--val-episodes", type=int, default=60)
    r.add_argument("--test-episodes", type=int, default=300)
    r.add_argument("--off-episodes", type=int, default=100)
    r.set_defaults(func=run)
    p = sub.add_parser("report")
    p.add_argument("--root", default="benchmark-output/ablation")
    p.set_defaults(func=report)
    args = parser.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
