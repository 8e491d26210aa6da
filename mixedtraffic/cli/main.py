"""Command line: ``mixedtraffic demo | replay | train | evaluate | sweep | report``.

``mixedtraffic demo`` is the README's main job. It evaluates the shipped social (φ = 45°) and
egoistic (φ = 0°) SafeDQN policies (:mod:`mixedtraffic.checkpoints`) on the same seeded merge
episodes with aggressive human drivers, behind the TTC safety mask, next to two scripted
references on the same episodes (:class:`~mixedtraffic.policies.GapOpening`, what good
cooperation looks like, and :class:`~mixedtraffic.policies.Blocking`), prints C %, MF % and DT
with 95 % intervals, and writes one recorded rollout of each learned policy to a ``.rrd`` for
``mixedtraffic replay``.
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

from mixedtraffic._version import __version__
from mixedtraffic.cli.learning import positive_int
from mixedtraffic.gym_ids import SCENARIO_IDS

__all__ = ["build_parser", "main"]


def scripted_references() -> dict[str, Callable[..., Sequence[int]]]:
    """The scripted AVs the demo shows next to the learned ones, by name (imported on use)."""
    from mixedtraffic.policies import BY_NAME

    return {name: cls() for name, cls in BY_NAME.items()}


def _print_table(rows: list[dict[str, Any]], columns: Sequence[str]) -> None:
    widths = [max(len(c), *(len(_fmt(r[c])) for r in rows)) for c in columns]
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)))
    for row in rows:
        print("  ".join(_fmt(row[c]).ljust(w) for c, w in zip(columns, widths, strict=True)))


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.2f}"
    return "-" if value is None else str(value)


def _demo_row(name: str, report: Any) -> dict[str, Any]:
    """One row of the demo's table, from an EvaluationReport."""
    return {
        "AV policy": name,
        "episodes": report.episodes,
        "C %": str(report.crash),
        "MF %": str(report.mission_failure),
        "DT m": str(report.distance),
        "AV crash %": f"{report.av_crash.value:.1f}",
        "interventions/ep": report.interventions,
    }


def demo(args: argparse.Namespace) -> int:
    """The shipped social and egoistic AVs against aggressive HVs: metrics table and two .rrd."""
    from dataclasses import replace

    import gymnasium as gym

    from mixedtraffic import checkpoints
    from mixedtraffic.env.config import safety_mask
    from mixedtraffic.env.core import multi_agent_env
    from mixedtraffic.evaluation.metrics import evaluate
    from mixedtraffic.viz.rerun import record_rollout

    scripted = scripted_references()

    out = Path(args.out)
    started = time.perf_counter()
    rows: list[dict[str, Any]] = []
    summaries: list[dict[str, Any]] = []  # the same figures as numbers, for demo_summary.json
    recordings: list[Path] = []
    for label in ("social", "egoistic"):
        name = f"{args.scenario}-{label}"
        trained = checkpoints.training_config(name)
        config = replace(trained, behaviour=args.behaviour, safety_threshold=args.threshold)
        env_config = config.env_config()
        model = checkpoints.pretrained(name)
        print(f"{name}: φ = {trained.phi_degrees:g}°, trained on {trained.behaviour} HVs, "
              f"{checkpoints.card(name)['progress']['episodes']} episodes")  # fmt: skip
        report = evaluate(
            model,
            config.env_id,
            env_config,
            args.episodes,
            args.seed,
            progress=not args.no_progress,
        )
        rows.append(_demo_row(name, report))
        summaries.append({"policy": name, **report.summary()})
        env = gym.make(config.env_id, config=env_config)
        mask = safety_mask(multi_agent_env(env).config, args.threshold)
        path = out / f"{name}-seed{args.seed}.rrd"
        rollout = record_rollout(env, model, path, seed=args.seed, mask=mask)
        env.close()
        recordings.append(path)
        print(f"  recorded seed {args.seed}: mission {rollout.mission['status']} -> {path}")
    for name in ("gap-opening", "blocking"):  # the scripted references, on the same episodes
        report = evaluate(
            scripted[name],
            config.env_id,
            env_config,
            args.episodes,
            args.seed,
            safe=args.threshold > 0,
            progress=not args.no_progress,
        )
        rows.append(_demo_row(f"{name} (scripted)", report))
        summaries.append({"policy": f"{name} (scripted)", **report.summary()})
    mask_text = f"TTC mask {args.threshold:g} s" if args.threshold > 0 else "no safety mask"
    print(f"\n{args.scenario}, {args.behaviour} human drivers, {mask_text}, test seeds "
          f"{args.seed}..{args.seed + args.episodes - 1} (95 % intervals)")  # fmt: skip
    _print_table(rows, list(rows[0]))
    situation = {
        "scenario": args.scenario,
        "behaviour": args.behaviour,
        "threshold": args.threshold,
        "seeds": [args.seed, args.seed + args.episodes - 1],
    }
    (out / "demo_summary.json").write_text(
        json.dumps({**situation, "policies": summaries}, indent=2)
    )
    print(f"\n{len(rows) * args.episodes} test episodes and {len(recordings)} recordings in "
          f"{time.perf_counter() - started:.0f} s; table in "
          f"{out / 'demo_summary.json'}")  # fmt: skip
    print("replay a recording in rerun's viewer:")
    for path in recordings:
        print(f"  mixedtraffic replay {path}")
    return 0


DESCRIPTION = (
    "Cooperative autonomous vehicles among human drivers: learn, evaluate and replay them. "
    "Start with `mixedtraffic demo`; `mixedtraffic COMMAND --help` describes each command."
)


class _HelpFormatter(argparse.HelpFormatter):
    """argparse's help with each option's default, where it has a meaningful one."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        default = action.default
        meaningless = default is None or default is False or default == argparse.SUPPRESS
        if not action.option_strings or meaningless or "%(default)" in text:
            return action.help
        shown = f"default: {default}"
        return f"{text} ({shown})" if text else shown


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mixedtraffic", description=DESCRIPTION, formatter_class=_HelpFormatter
    )
    parser.add_argument("--version", action="version", version=__version__)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    commands = parser.add_subparsers(dest="command", required=True)
    demo_parser = commands.add_parser(
        "demo", help="the main job: shipped social vs egoistic AVs, metrics and .rrd recordings"
    )
    demo_parser.add_argument(
        "--scenario",
        choices=sorted(SCENARIO_IDS),
        default="merge",
        help="the human driver's mission",
    )
    demo_parser.add_argument(
        "--behaviour",
        choices=["aggressive", "moderate", "conservative", "mixed"],
        default="aggressive",
        help="how the human drivers drive",
    )
    demo_parser.add_argument(
        "--episodes", type=positive_int, default=40, help="test episodes per policy"
    )
    demo_parser.add_argument(
        "--seed", type=int, default=100_000, help="seed of the first test episode"
    )
    demo_parser.add_argument(
        "--threshold", type=float, default=1.5, help="TTC threshold [s]; 0 = off"
    )
    demo_parser.add_argument(
        "--out", default="demo-output", help="folder for the .rrd recordings and the table"
    )
    demo_parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    demo_parser.set_defaults(func=demo)
    replay_parser = commands.add_parser(
        "replay", help="open a recorded rollout (.rrd) in rerun's viewer"
    )
    replay_parser.add_argument(
        "file", help="a .rrd written by mixedtraffic.viz.rerun.record_rollout"
    )
    replay_parser.add_argument(
        "--dry-run", action="store_true", help="print the viewer command only"
    )
    replay_parser.set_defaults(
        func=lambda args: importlib.import_module("mixedtraffic.viz.rerun").replay_main(args)
    )
    _register_learning(commands)
    for command in commands.choices.values():
        command.formatter_class = _HelpFormatter
    return parser


def _register_learning(commands: Any) -> None:
    """The learning commands (``train``, ``evaluate``) and the studies' (``sweep``, ``report``);
    both modules import torch only when run."""
    from mixedtraffic.cli import experiments as experiment_commands
    from mixedtraffic.cli import learning as learning_commands

    learning_commands.add_train_parser(commands)
    learning_commands.add_evaluate_parser(commands)
    experiment_commands.add_sweep_parser(commands)
    experiment_commands.add_report_parser(commands)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand. An error in the input is one line on stderr and exit status 2
    (``--debug`` shows the traceback instead); Ctrl-C exits with 130."""
    args = build_parser().parse_args(argv)
    try:
        result: int = args.func(args)
    except (ValueError, TypeError, OSError, ImportError) as error:
        if args.debug:
            raise
        print(f"mixedtraffic {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"mixedtraffic {args.command}: interrupted", file=sys.stderr)
        return 130
    return result


if __name__ == "__main__":
    sys.exit(main())
