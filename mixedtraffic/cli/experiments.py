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
from pathlib import Path
from typing import Any

from mixedtraffic.cli.learning import positive_int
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
    parser: argparse.ArgumentParser = subparsers.add_parser("sweep", help="run a study of paper §9 as a job sweep")
    parser.add_argument("study", choices=STUDIES)
    parser.add_argument("--budget", choices=BUDGET_NAMES, default="course")
    parser.add_argument("--out", type=Path, required=True, help="study folder (resumed if it exists)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--address", default=None, help="Ray cluster address (e.g. auto); default: a local instance")
    parser.add_argument("--workers", type=positive_int, default=None, help="local processes (default: CPU count)")
    parser.add_argument(
        "--train-episodes", type=positive_int, default=None, help="override the budget's episodes per training"
    )
    parser.add_argument("--test-episodes", type=positive_int, default=None, help="override the budget's test episodes")
    parser.add_argument("--no-progress", action="store_true")
    parser.set_defaults(func=sweep_command)
    return parser


def sweep_command(args: argparse.Namespace) -> int:
    """Run ``mixedtraffic sweep``."""
    changes = {k: v for k, v in (("train_episodes", args.train_episodes), ("test_episodes", args.test_episodes))
               if v is not None}  # fmt: skip
    budget = study_budget(args.study, args.budget, **changes)
    outcome = run_study(args.study, budget, args.out, args.budget, args.backend, args.workers, args.address,
                        progress=not args.no_progress)  # fmt: skip
    print(f"{args.study}: {len(outcome['ran'])} jobs ran, {len(outcome['skipped'])} already done, "
          f"{len(outcome['failures'])} failed; results in {args.out}")  # fmt: skip
    for name, error in outcome["failures"].items():
        print(f"  failed {name}: {error}")
    return 1 if outcome["failures"] else 0


def add_report_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``report`` to an argparse sub-parser collection; sets ``func``."""
    parser: argparse.ArgumentParser = subparsers.add_parser("report", help="markdown report of a study folder")
    parser.add_argument("folder", type=Path, help="a folder written by `mixedtraffic sweep`")
    parser.set_defaults(func=lambda args: print(f"report written to {write_report(args.folder)}") or 0)
    return parser
