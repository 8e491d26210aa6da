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
import importlib
import json
from dataclasses import fields
from pathlib import Path
from types import ModuleType
from typing import Any

from mixedtraffic.experiments.runs import Budget
from mixedtraffic.experiments.sweep import run_jobs
from mixedtraffic.learning.commands import positive_int

__all__ = ["STUDIES", "add_report_parser", "add_sweep_parser", "study_budget", "write_report"]

STUDIES = ("sensitivity", "adaptation", "transfer", "comparison")
BUDGET_NAMES = ("smoke", "course", "paper")
STUDY_CARD = "study.json"


def study_module(study: str) -> ModuleType:
    """The module of a study (``mixedtraffic.experiments.<study>``)."""
    if study not in STUDIES:
        raise ValueError(f"study={study!r} is unknown; choose one of {list(STUDIES)}")
    return importlib.import_module(f"mixedtraffic.experiments.{study}")


def study_budget(study: str, budget: str, **changes: Any) -> Budget:
    """A study's named budget, with optional field changes (e.g. ``train_episodes=20``)."""
    budgets: dict[str, Budget] = study_module(study).BUDGETS
    if budget not in budgets:
        raise ValueError(f"budget={budget!r} is unknown; choose one of {sorted(budgets)}")
    return budgets[budget].scaled(**changes) if changes else budgets[budget]


def _budget_from_card(study: str, card: dict[str, Any]) -> Budget:
    base = study_budget(study, card["budget"])  # the named budget; the settings hold the changes
    known = {f.name for f in fields(base)}
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in card["settings"].items() if k in known}
    return base.scaled(**values)


def run_study(
    study: str,
    budget: Budget,
    out: str | Path,
    budget_name: str = "course",
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) a study at ``budget`` into ``out``, then aggregate it.

    :param budget_name: the named budget ``budget`` derives from (recorded in ``study.json``)
    :return: ``{"ran", "skipped", "failures"}`` job names
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    named = study_budget(study, budget_name).to_json() if budget_name in BUDGET_NAMES else {}
    settings = budget.to_json()
    changed = sorted(k for k, v in settings.items() if named.get(k) != v)
    card = {"study": study, "budget": budget_name, "changed": changed, "settings": settings}
    (out / STUDY_CARD).write_text(json.dumps(card, indent=2))
    module = study_module(study)
    jobs = module.jobs(budget)
    report = run_jobs(jobs, out, backend=backend, workers=workers, address=address, progress=progress)  # type: ignore[arg-type]
    module.aggregate(out, budget)
    ran = [j.name for j in jobs if j.name not in report.skipped and j.name not in report.failures]
    return {"ran": ran, "skipped": list(report.skipped), "failures": dict(report.failures)}


def write_report(out: str | Path) -> Path:
    """Aggregate a study folder and write ``report.md`` (tables + figures); returns its path."""
    out = Path(out)
    card_path = out / STUDY_CARD
    if not card_path.exists():
        raise FileNotFoundError(f"{str(out)!r} is not a study folder: no {STUDY_CARD} (run `mixedtraffic sweep` first)")
    try:
        card = json.loads(card_path.read_text())
        study = card["study"]
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(f"{str(card_path)!r} is not a readable study card: {type(error).__name__}: {error}") from None
    budget = _budget_from_card(study, card)
    section = study_module(study).aggregate(out, budget)
    finished = len(list(out.glob("jobs/*/result.json")))
    failed = sorted(p.parent.name for p in out.glob("jobs/*/error.json"))
    settings = ", ".join(f"{k}={v}" for k, v in card["settings"].items())
    lines = [
        f"# {study} study",
        "",
        f"Budget **{card['budget']}**"
        + (f" (changed: {', '.join(card['changed'])})" if card.get("changed") else "")
        + f": {settings}.",
        "",
        f"{finished} jobs finished" + (f"; failed: {', '.join(failed)}" if failed else "") + ".",
        "",
        section,
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path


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
