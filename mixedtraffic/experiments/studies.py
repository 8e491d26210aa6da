"""The studies of paper §9 by name: their budgets, running one into a folder, its report.

A study is a module of :mod:`mixedtraffic.experiments` with ``BUDGETS`` (named budgets),
``jobs(budget)`` and ``aggregate(folder, budget)``. :func:`run_study` runs (or resumes) its jobs
into a folder and writes ``study.json``; :func:`write_report` re-aggregates a folder into
``report.md``. ``mixedtraffic sweep`` and ``mixedtraffic report`` call them.
"""

from __future__ import annotations

import importlib
import json
from dataclasses import fields
from pathlib import Path
from types import ModuleType
from typing import Any

from mixedtraffic.experiments.runs import Budget
from mixedtraffic.experiments.sweep import run_jobs

__all__ = [
    "BUDGET_NAMES",
    "STUDIES",
    "STUDY_CARD",
    "run_study",
    "study_budget",
    "study_module",
    "write_report",
]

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
    values = {
        k: tuple(v) if isinstance(v, list) else v for k, v in card["settings"].items() if k in known
    }
    return base.scaled(**values)


def _read_card(card_path: Path) -> tuple[str, dict[str, Any]]:
    """A study card's study name and contents; ValueError naming the file if it cannot be read."""
    try:
        card = json.loads(card_path.read_text())
        study, _ = card["study"], dict(card["settings"])
    except (ValueError, KeyError, TypeError) as error:
        raise ValueError(
            f"{str(card_path)!r} is not a readable study card: {type(error).__name__}: {error}"
        ) from None
    return study, card


RESUME_MAY_CHANGE = ("seeds",)  # a resumed study may add seeds; every other setting must match


def _check_resumable(out: Path, study: str, settings: dict[str, Any]) -> None:
    """Refuse to resume ``out`` with other settings: its finished jobs would be kept as they are
    and mixed with jobs run under the new settings."""
    card_path = out / STUDY_CARD
    if not card_path.exists():
        return
    before_study, card = _read_card(card_path)
    before = dict(card["settings"])
    if before_study != study:
        raise ValueError(
            f"out={str(out)!r} holds a study of {before_study}, not of {study}; choose another "
            "folder"
        )
    now = json.loads(json.dumps(settings))  # tuples as lists, as in the card
    changed = sorted(
        k
        for k in set(before) | set(now)
        if k not in RESUME_MAY_CHANGE and before.get(k) != now.get(k)
    )
    if changed:
        listed = ", ".join(f"{k}={before.get(k)!r} (now {now.get(k)!r})" for k in changed)
        raise ValueError(
            f"out={str(out)!r} holds a study of {study} run with {listed}; resume it with the same "
            f"settings (only {', '.join(RESUME_MAY_CHANGE)} may change) or choose another folder"
        )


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

    Resuming runs the jobs that have not finished; its settings must be those of the study
    already in ``out``, except that it may add seeds.

    :param budget_name: the named budget ``budget`` derives from (recorded in ``study.json``)
    :return: ``{"ran", "skipped", "failures"}`` job names
    :raise ValueError: ``out`` holds another study, or the same one with other settings, or a
        setting is invalid
    """
    out = Path(out)
    settings = budget.to_json()
    _check_resumable(out, study, settings)
    module = study_module(study)
    jobs = module.jobs(budget)  # a bad setting fails here, before the folder or its card is written
    out.mkdir(parents=True, exist_ok=True)
    named = study_budget(study, budget_name).to_json() if budget_name in BUDGET_NAMES else {}
    changed = sorted(k for k, v in settings.items() if named.get(k) != v)
    card = {"study": study, "budget": budget_name, "changed": changed, "settings": settings}
    (out / STUDY_CARD).write_text(json.dumps(card, indent=2))
    report = run_jobs(
        jobs,
        out,
        backend=backend,  # type: ignore[arg-type]
        workers=workers,
        address=address,
        progress=progress,
    )
    module.aggregate(out, budget)
    ran = [j.name for j in jobs if j.name not in report.skipped and j.name not in report.failures]
    return {"ran": ran, "skipped": list(report.skipped), "failures": dict(report.failures)}


def write_report(out: str | Path) -> Path:
    """Aggregate a study folder and write ``report.md`` (tables + figures); returns its path."""
    out = Path(out)
    card_path = out / STUDY_CARD
    if not card_path.exists():
        raise FileNotFoundError(
            f"{str(out)!r} is not a study folder: no {STUDY_CARD} (run `mixedtraffic sweep` first)"
        )
    study, card = _read_card(card_path)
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
