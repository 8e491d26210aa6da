"""The ``mixedtraffic train`` and ``mixedtraffic evaluate`` commands (paper §6 and §8).

``mixedtraffic/cli/main.py`` registers them with ``add_train_parser(subparsers)`` and
``add_evaluate_parser(subparsers)``; each sets ``func(args) -> int`` on its sub-parser.

Examples::

    mixedtraffic train --scenario merge --behaviour aggressive --phi 45 --episodes 2000 \
        --out runs/social
    mixedtraffic train --out runs/social --resume          # after an interruption
    mixedtraffic evaluate runs/social --episodes 200 --out runs/social/test   # its best/
    mixedtraffic evaluate --scripted yielding --behaviour aggressive --episodes 200
"""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from pathlib import Path
from typing import Any

from mixedtraffic.learning.training_config import PRESETS, SMOKE, TrainingConfig

__all__ = ["add_evaluate_parser", "add_train_parser", "json_object", "positive_int"]

# policies.BY_NAME (not imported here)
SCRIPTED = ("gap-opening", "yielding", "keep-headway", "blocking")


BEHAVIOURS = ("aggressive", "moderate", "conservative", "mixed")
"""The HV behaviours the commands offer (``--behaviour``, ``--validation-behaviours``)."""


def _environment_options(parser: argparse.ArgumentParser, defaults: bool = True) -> None:
    """Options shared by train and evaluate (evaluate: None = take them from the checkpoint)."""
    d = TrainingConfig(episodes=1)

    def default(value: Any) -> Any:
        return value if defaults else None

    parser.add_argument(
        "--scenario",
        choices=("merge", "exit"),
        default=default(d.scenario),
        help="the human driver's mission",
    )
    parser.add_argument(
        "--behaviour",
        choices=BEHAVIOURS,
        default=default(d.behaviour),
        help="HV behaviour",
    )
    parser.add_argument(
        "--phi", type=float, default=default(d.phi_degrees), help="SVO angle φ [°], 0 = egoistic"
    )
    parser.add_argument(
        "--safety-threshold",
        type=float,
        default=default(d.safety_threshold),
        help="TTC threshold [s], 0 = no mask",
    )
    parser.add_argument(
        "--observation",
        choices=("kinematics", "velocity_map"),
        default=default(d.observation),
        help="what each AV sees: the kinematics vector or the VelocityMap image (paper §4)",
    )
    parser.add_argument("--agents", type=int, default=default(d.agents), help="number of AVs")
    parser.add_argument(
        "--humans", type=int, default=default(d.humans), help="number of HVs, mission HV included"
    )
    parser.add_argument(
        "--duration", type=float, default=default(d.duration), help="episode length [s]"
    )


def add_train_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``train`` to an argparse sub-parser collection; sets ``func``."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "train", help="train SafeDQN AVs with semi-sequential training (paper §6)"
    )
    _environment_options(parser)
    parser.add_argument(
        "--extractor",
        choices=("auto", "mlp", "conv3d", "conv2d"),
        default="auto",
        help="network reading the observation; auto: conv3d for the VelocityMap, mlp for "
        "kinematics",
    )
    parser.add_argument(
        "--channels",
        type=_channels,
        default=None,
        help="output channels of the two convolutions, e.g. 16,32 (default: the extractor's)",
    )
    parser.add_argument(
        "--resolution",
        type=float,
        default=None,
        help="VelocityMap pixel size [m/px] (default: the map's, 1.0)",
    )
    parser.add_argument(
        "--train-freq",
        type=int,
        default=TrainingConfig(episodes=1).train_freq,
        help="env steps between gradient steps",
    )
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=int, help="budget in episodes (default 10000)")
    budget.add_argument("--steps", type=int, help="budget in env steps")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the learner and the training episodes"
    )
    parser.add_argument(
        "--rotation-steps", type=int, default=1_000, help="env steps between learner rotations"
    )
    parser.add_argument(
        "--share-experience", action="store_true", help="store the partners' transitions too"
    )
    parser.add_argument(
        "--prefill-episodes", type=int, default=None, help="episodes before learning (default 50)"
    )
    parser.add_argument(
        "--unsafe-reward", type=float, default=None, help="r_unsafe of unsafe pairs (default -5)"
    )
    parser.add_argument(
        "--checkpoint-every", type=int, default=500, help="episodes between checkpoints"
    )
    parser.add_argument(
        "--keep-snapshots",
        action="store_true",
        help="also keep each checkpoint's policy in <out>/snapshots/episode-N (a few MB each), "
        "to choose one on validation episodes",
    )
    parser.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default=TrainingConfig(episodes=1).preset,
        help="SafeDQN hyper-parameters: default (chosen by measurement: today the paper's "
        "table), paper (the paper's table) or mean (squared error, rewards x 0.01)",
    )
    parser.add_argument(
        "--validation-episodes",
        type=non_negative_int,
        default=TrainingConfig(episodes=1).validation_episodes,
        help="validation episodes per HV behaviour at every checkpoint and at the end; the best "
        "policy is kept in <out>/best (0: no validation)",
    )
    parser.add_argument(
        "--validation-behaviours",
        nargs="+",
        choices=BEHAVIOURS,
        default=list(TrainingConfig(episodes=1).validation_behaviours),
        metavar="BEHAVIOUR",
        help="HV behaviours validated on, each --validation-episodes (aggressive, moderate, "
        "conservative, mixed)",
    )
    parser.add_argument(
        "--validation-seed",
        type=non_negative_int,
        default=TrainingConfig(episodes=1).validation_seed,
        help="seed of the first validation episode (disjoint from evaluate's test seeds)",
    )
    parser.add_argument(
        "--social",
        type=json_object,
        default={},
        help='social sum parameters (rewards.social_sum) as JSON, e.g. \'{"average": true}\'',
    )
    parser.add_argument("--out", type=Path, required=True, help="run folder")
    parser.add_argument("--resume", action="store_true", help="continue from <out>/checkpoint")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the run <out> holds (without it or --resume, refused)",
    )
    parser.add_argument("--smoke", action="store_true", help="a tiny budget (seconds), for tests")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=train_command)
    return parser


def json_object(text: str) -> dict[str, Any]:
    """An argparse ``type``: a JSON object given on the command line (argparse names the option)."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"{text!r} is not JSON: {error}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"{text!r} must be a JSON object")
    return value


def _int_at_least(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
    return value


def positive_int(text: str) -> int:
    """An argparse ``type``: an integer >= 1."""
    return _int_at_least(text, 1)


def non_negative_int(text: str) -> int:
    """An argparse ``type``: an integer >= 0 (a seed)."""
    return _int_at_least(text, 0)


def _channels(text: str) -> list[int]:
    """An argparse ``type``: two positive channel counts, "16,32"."""
    try:
        values = [int(part) for part in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 2 or min(values) < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be two positive integers, e.g. 16,32")
    return values


def training_config(args: argparse.Namespace) -> TrainingConfig:
    """The :class:`TrainingConfig` of parsed ``train`` arguments."""
    dqn: dict[str, Any] = {}
    if args.prefill_episodes is not None:
        dqn["prefill_episodes"] = args.prefill_episodes
    if args.unsafe_reward is not None:
        dqn["unsafe_reward"] = args.unsafe_reward
    values: dict[str, Any] = {
        "scenario": args.scenario,
        "behaviour": args.behaviour,
        "phi_degrees": args.phi,
        "safety_threshold": args.safety_threshold,
        "observation": args.observation,
        "extractor": args.extractor,
        "extractor_params": {} if args.channels is None else {"channels": args.channels},
        "observation_params": {} if args.resolution is None else {"resolution": args.resolution},
        "train_freq": args.train_freq,
        "agents": args.agents,
        "humans": args.humans,
        "duration": args.duration,
        "episodes": 10_000 if args.episodes is None and args.steps is None else args.episodes,
        "steps": args.steps,
        "seed": args.seed,
        "rotation_steps": args.rotation_steps,
        "share_experience": args.share_experience,
        "checkpoint_every": args.checkpoint_every,
        "keep_snapshots": args.keep_snapshots,
        "validation_episodes": args.validation_episodes,
        "validation_seed": args.validation_seed,
        "validation_behaviours": list(args.validation_behaviours),
        "preset": args.preset,
        "dqn": dqn,
        "social": args.social,
    }
    if args.smoke:
        values.update({k: v for k, v in SMOKE.items() if k != "dqn"})
        values["dqn"] = {**SMOKE["dqn"], **dqn}
        values["rotation_steps"] = min(args.rotation_steps, 5)
    return TrainingConfig(**values)


def train_command(args: argparse.Namespace) -> int:
    """Run ``mixedtraffic train``."""
    from mixedtraffic.learning.training_run import run_training

    config = training_config(args)
    budget = (
        f"{config.episodes:,} episodes"
        if config.episodes is not None
        else f"{config.steps:,} env steps"
    )
    chosen = args.smoke or args.episodes is not None or args.steps is not None
    default = "" if chosen else " (the paper's budget; --episodes N for fewer)"
    print(f"training {budget}{default} into {args.out}", flush=True)
    if args.resume and args.overwrite:
        raise SystemExit("train: give --resume or --overwrite, not both")
    try:
        trainer = run_training(
            config,
            args.out,
            resume=args.resume,
            overwrite=args.overwrite,
            progress=not args.no_progress,
        )
    except FileExistsError as error:
        raise SystemExit(f"train: {error}") from None
    model = trainer.model
    print(
        f"trained {model.completed_episodes} episodes ({model.num_timesteps} env steps, "
        f"{model.interventions_count} mask interventions); final checkpoint: {args.out / 'final'}"
    )
    return 0


def add_evaluate_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``evaluate`` to an argparse sub-parser collection; sets ``func``."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "evaluate", help="test a checkpoint or a scripted policy: C %%, MF %%, DT (paper §8)"
    )
    parser.add_argument(
        "checkpoint",
        nargs="?",
        type=Path,
        help="checkpoint folder (a run folder stands for its best/, the policy chosen on "
        "validation, else its final/), or the name of a shipped one (merge-social, "
        "merge-egoistic, exit-social, exit-egoistic); or use --scripted",
    )
    parser.add_argument("--scripted", choices=SCRIPTED, help="evaluate a scripted policy instead")
    _environment_options(parser, defaults=False)
    parser.add_argument("--episodes", type=int, default=200, help="test episodes")
    parser.add_argument(
        "--seed", type=non_negative_int, default=100_000, help="seed of the first test episode"
    )
    parser.add_argument(
        "--no-mask", action="store_true", help="do not apply the safety mask at test time"
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="test a checkpoint in another scenario or with another number of AVs than it was "
        "trained for",
    )
    parser.add_argument(
        "--allow-pickle",
        action="store_true",
        help="load the whole SB3 model, unpickling its serialized fields (only for a checkpoint "
        "you trust); by default only the JSON card and the network weights are read",
    )
    parser.add_argument("--out", type=Path, help="folder for summary.json and episodes.csv")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the results --out holds (without it, refused)",
    )
    parser.add_argument("--smoke", action="store_true", help="3 short episodes, for tests")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=evaluate_command)
    return parser


def _evaluation_config(args: argparse.Namespace) -> tuple[TrainingConfig, Any]:
    """The test situation (checkpoint's, overridden by the options) and the policy."""
    from mixedtraffic import policies
    from mixedtraffic.learning.checkpoint_io import load_policy, read_card

    if (args.checkpoint is None) == (args.scripted is None):
        raise SystemExit("evaluate: give a checkpoint folder or --scripted, not both")
    folder = None if args.checkpoint is None else _checkpoint_folder(args.checkpoint)
    if folder is not None:
        saved = TrainingConfig.from_json(read_card(folder)["config"])
    else:
        saved = TrainingConfig(episodes=1)
    overrides = {
        "scenario": args.scenario,
        "behaviour": args.behaviour,
        "phi_degrees": args.phi,
        "safety_threshold": args.safety_threshold,
        "observation": args.observation,
        "agents": args.agents,
        "humans": args.humans,
        "duration": args.duration,
    }
    values = {f.name: getattr(saved, f.name) for f in fields(TrainingConfig)}
    values.update({k: v for k, v in overrides.items() if v is not None})
    if folder is not None and not args.force:
        for key, option in (("scenario", "--scenario"), ("agents", "--agents")):
            if values[key] != getattr(saved, key):
                raise ValueError(
                    f"{option} {values[key]} differs from the checkpoint's {key} "
                    f"({getattr(saved, key)}): a policy "
                    f"is tested where it was trained unless --force is given"
                )
    if args.smoke:
        values.update(duration=SMOKE["duration"], humans=SMOKE["humans"])
    config = TrainingConfig(**values)
    if args.scripted is not None:
        return config, policies.BY_NAME[args.scripted]()
    import gymnasium as gym

    env = gym.make(config.env_id, config=config.env_config())
    assert folder is not None  # a checkpoint, not --scripted
    # raises if the shapes do not fit
    model, _ = load_policy(folder, env, allow_pickle=args.allow_pickle)
    env.close()
    return config, model


def _checkpoint_folder(path: Path) -> Path:
    """``path``, or the shipped checkpoint of that name when no such folder exists."""
    from mixedtraffic import checkpoints

    if path.exists():
        return path
    shipped = checkpoints.list_pretrained()
    if str(path) in shipped:
        return checkpoints.pretrained_path(str(path))
    raise FileNotFoundError(
        f"checkpoint={str(path)!r} is neither a folder nor a shipped checkpoint; shipped: {shipped}"
    )


def evaluate_command(args: argparse.Namespace) -> int:
    """Run ``mixedtraffic evaluate`` (with one torch thread, as training: a batch of 4 AVs gains
    nothing from more, and extra threads fight the simulator and other runs for the cores)."""
    import torch as th

    th.set_num_threads(1)
    config, policy = _evaluation_config(args)
    if args.out is None:
        return _evaluate(args, config, policy)
    from mixedtraffic.learning.training_run import run_lock

    args.out.mkdir(parents=True, exist_ok=True)
    with run_lock(args.out):  # a second evaluate (or a training) on the same folder: a named error
        held = [name for name in REPORT_FILES if (args.out / name).is_file()]
        if held and not args.overwrite:
            raise FileExistsError(
                f"--out {str(args.out)!r} already holds results ({', '.join(held)}); pass "
                "--overwrite to replace them, or choose another folder"
            )
        return _evaluate(args, config, policy)


REPORT_FILES = ("summary.json", "episodes.csv")
"""What ``evaluate --out`` writes (and refuses to replace without ``--overwrite``)."""


def _evaluate(args: argparse.Namespace, config: TrainingConfig, policy: Any) -> int:
    """``evaluate_command``'s work, its --out folder (if any) checked and locked."""
    from mixedtraffic.evaluation.metrics import evaluate

    episodes = 3 if args.smoke else args.episodes
    env_config = config.env_config()
    if args.no_mask:
        env_config["safety"] = None
    safe = None if args.scripted is None else not args.no_mask
    report = evaluate(
        policy,
        config.env_id,
        env_config,
        episodes,
        args.seed,
        safe=safe,
        progress=not args.no_progress,
    )
    print(report)
    if args.out is not None:
        _write_report(report, args.out, config, args)
    return 0


def _write_report(report: Any, out: Path, config: TrainingConfig, args: argparse.Namespace) -> None:
    import csv

    out.mkdir(parents=True, exist_ok=True)
    summary = {
        **report.summary(),
        "seed": args.seed,
        "mask": not args.no_mask,
        "policy": str(args.checkpoint or args.scripted),
        "situation": config.to_json(),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    rows = report.to_frame()
    with (out / "episodes.csv").open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
