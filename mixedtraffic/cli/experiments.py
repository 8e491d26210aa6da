"""The ``mixedtraffic sweep`` and ``mixedtraffic report`` commands (the studies of paper §9).

``sweep STUDY --budget {smoke,course,paper} --out DIR`` builds the study's jobs, runs them
(locally on a process pool, or as Ray tasks with ``--backend ray``), skipping the ones already
finished in ``DIR``, then aggregates what has finished into JSON/CSV and figures in ``DIR``.
``report DIR`` re-aggregates and writes ``DIR/report.md`` with the tables and figures.

Examples::

    mixedtraffic sweep comparison --budget course --out results/comparison
    mixedtraffic sweep adaptation --budget paper --out runs/h2 --backend ray --address auto
    mixedtraffic report results/comparison
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

from mixedtraffic.cli.learning import non_negative_int, positive_int
from mixedtraffic.experiments.studies import (
    BUDGET_NAMES,
    STUDIES,
    run_study,
    study_budget,
    write_report,
)

__all__ = ["add_report_parser", "add_sweep_parser"]


def add_sweep_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``sweep`` to an argparse sub-parser collection; sets ``func``."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "sweep", help="run a study of paper §9 as a job sweep"
    )
    parser.add_argument("study", choices=STUDIES)
    parser.add_argument("--budget", choices=BUDGET_NAMES, default="course")
    parser.add_argument(
        "--out", type=Path, required=True, help="study folder (resumed if it exists)"
    )
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument(
        "--address", default=None, help="Ray cluster address (e.g. auto); default: a local instance"
    )
    parser.add_argument(
        "--workers", type=positive_int, default=None, help="local processes (default: CPU count)"
    )
    parser.add_argument(
        "--train-episodes",
        type=positive_int,
        default=None,
        help="override the budget's episodes per training",
    )
    parser.add_argument(
        "--test-episodes",
        type=positive_int,
        default=None,
        help="override the budget's test episodes",
    )
    parser.add_argument(
        "--seeds",
        type=non_negative_int,
        nargs="+",
        default=None,
        metavar="SEED",
        help="override the budget's training seeds",
    )
    parser.add_argument(
        "--set", dest="settings", type=setting, action="append", default=[], metavar="FIELD=VALUE",
        help="override another field of the study's budget (e.g. source_episodes=500 for "
        "transfer); repeatable",
    )  # fmt: skip
    parser.add_argument("--no-progress", action="store_true")
    parser.set_defaults(func=sweep_command)
    return parser


def sweep_command(args: argparse.Namespace) -> int:
    """Run ``mixedtraffic sweep``."""
    if args.seeds is not None and len(set(args.seeds)) < len(args.seeds):
        raise ValueError(f"--seeds {' '.join(map(str, args.seeds))}: a seed is repeated")
    changes: dict[str, Any] = {}
    for name, value in (
        ("train_episodes", args.train_episodes),
        ("test_episodes", args.test_episodes),
        ("seeds", None if args.seeds is None else tuple(args.seeds)),
    ):
        if value is not None:
            changes[name] = value
    changes.update(parse_settings(args.study, args.budget, args.settings))
    budget = study_budget(args.study, args.budget, **changes)
    from mixedtraffic.learning.training_run import run_lock

    created = not args.out.exists()
    args.out.mkdir(parents=True, exist_ok=True)
    try:
        with run_lock(args.out):  # a second sweep on the same folder gets a named error at once
            outcome = run_study(
                args.study,
                budget,
                args.out,
                args.budget,
                args.backend,
                args.workers,
                args.address,
                progress=not args.no_progress,
            )
    finally:
        if created and not any(args.out.iterdir()):  # a study refused before it wrote anything
            args.out.rmdir()
    print(f"{args.study}: {len(outcome['ran'])} jobs ran, {len(outcome['skipped'])} already done, "
          f"{len(outcome['failures'])} failed; results in {args.out}")  # fmt: skip
    for name, error in outcome["failures"].items():
        print(f"  failed {name}: {error}")
    return 1 if outcome["failures"] else 0


def setting(text: str) -> tuple[str, str]:
    """An argparse ``type``: ``FIELD=VALUE``."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"{text!r} is not FIELD=VALUE")
    return name.strip(), value.strip()


_KIND_NAMES = {int: "an integer", float: "a number", str: "a string"}
_OWN_OPTIONS = {
    "train_episodes": "--train-episodes",
    "test_episodes": "--test-episodes",
    "seeds": "--seeds",
}


def parse_settings(study: str, budget: str, settings: Sequence[tuple[str, str]]) -> dict[str, Any]:
    """``--set FIELD=VALUE`` pairs as budget changes, each value parsed to its field's type.

    Only the budget's scalar fields (int, float, str) can be set; integers must be >= 1.

    :raise ValueError: a field the budget does not have, one with its own option, or a value
        of the wrong type (the message names the field and what is allowed)
    """
    base = study_budget(study, budget)
    kinds = {f.name: type(getattr(base, f.name)) for f in fields(base)}
    settable = sorted(
        n for n, k in kinds.items() if k in (int, float, str) and n not in _OWN_OPTIONS
    )
    parsed: dict[str, Any] = {}
    for name, value in settings:
        if name in _OWN_OPTIONS:
            raise ValueError(f"--set {name}: use {_OWN_OPTIONS[name]} instead")
        if name not in settable:
            raise ValueError(
                f"--set {name}: not a setting of the {study} budget; choose one of {settable}"
            )
        kind = kinds[name]
        try:
            parsed[name] = kind(value)
        except ValueError:
            raise ValueError(f"--set {name}={value}: {name} takes {_KIND_NAMES[kind]}") from None
        if kind is int and parsed[name] < 1:
            raise ValueError(f"--set {name}={value}: {name} must be >= 1")
    return parsed


def add_report_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``report`` to an argparse sub-parser collection; sets ``func``."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "report", help="markdown report of a study folder"
    )
    parser.add_argument("folder", type=Path, help="a folder written by `mixedtraffic sweep`")
    parser.set_defaults(
        func=lambda args: print(f"report written to {write_report(args.folder)}") or 0
    )
    return parser
