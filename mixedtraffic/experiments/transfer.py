"""Transfer-learning study, paper §9: learning curves of six tasks, with and without pre-training.

| task | pre-training (source) | target |
|---|---|---|
| T1 | none | merge |
| T2 | highway driving | merge |
| T3 | exit | merge |
| T4 | none | exit |
| T5 | highway driving | exit |
| T6 | merge | exit |

*Highway driving* is plain driving on the merge road with an egoistic reward (φ = 0: only the
AV's own speed, crash and lane-change terms; no mission or social term), so the pre-trained
agent has learnt to drive but not to help a merge. A pre-trained task starts its target phase
from the source's weights, replay buffer and ε schedule.

The *steps to target* of a task are the target-phase env steps after which the moving average
(over ``window`` episodes) of the training return first reaches the *target return*: the final
moving average of the from-scratch task on the same target (T1 for merge, T4 for exit).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mixedtraffic.experiments.runs import Budget, save_figure, training_job, write_csv
from mixedtraffic.experiments.sweep import Job, load_result

__all__ = ["BUDGETS", "TASKS", "TransferBudget", "aggregate", "jobs", "steps_to_target"]

TASKS: dict[str, tuple[str | None, str]] = {  # task: (source, target)
    "T1": (None, "merge"),
    "T2": ("highway", "merge"),
    "T3": ("exit", "merge"),
    "T4": (None, "exit"),
    "T5": ("highway", "exit"),
    "T6": ("merge", "exit"),
}
SCRATCH = {"merge": "T1", "exit": "T4"}


@dataclass(frozen=True)
class TransferBudget(Budget):
    """:class:`~mixedtraffic.experiments.runs.Budget` plus the transfer settings.

    :param source_episodes: pre-training episodes of a source task
    :param window: episodes of the moving average of the learning curves
    :param phi_degrees: φ of the target tasks [°]
    """

    source_episodes: int = 1_000
    window: int = 50
    phi_degrees: float = 45.0  # [°]


BUDGETS: dict[str, TransferBudget] = {
    "smoke": TransferBudget(
        train_episodes=2, test_episodes=1, duration=3.0, humans=5, rotation_steps=5,
        source_episodes=2, window=1,
        dqn={"prefill_episodes": 1, "buffer_size": 200, "batch_size": 8},
    ),
    "course": TransferBudget(
        train_episodes=250, test_episodes=25, duration=15.0, humans=12, rotation_steps=300,
        source_episodes=150, window=25, dqn={"prefill_episodes": 10, "buffer_size": 4_000},
    ),
    "paper": TransferBudget(
        train_episodes=10_000, test_episodes=200, seeds=(0, 1, 2), observation="velocity_map",
        source_episodes=5_000, window=200,
    ),
}  # fmt: skip


def _source(budget: TransferBudget, source: str, seed: int) -> dict[str, Any]:
    if source == "highway":
        return budget.training(scenario="merge", phi_degrees=0.0, behaviour="mixed", seed=seed,
                               episodes=budget.source_episodes)  # fmt: skip
    return budget.training(
        scenario=source,
        phi_degrees=budget.phi_degrees,
        behaviour="mixed",
        seed=seed,
        episodes=budget.source_episodes,
    )


def jobs(budget: TransferBudget) -> list[Job]:
    """One job per (task, seed): pre-train if the task has a source, train on the target, test."""
    out = []
    for task, (source, target) in TASKS.items():
        for seed in budget.seeds:
            training = budget.training(
                scenario=target, phi_degrees=budget.phi_degrees, behaviour="mixed", seed=seed
            )
            situations = [{"name": target}]
            source_config = None if source is None else _source(budget, source, seed)
            out.append(
                training_job(
                    f"{task}_s{seed}", training, situations, budget.test_episodes, source_config
                )
            )
    return out


def moving_average(values: list[float], window: int) -> np.ndarray:
    """Trailing moving average (the first ``window - 1`` points average what there is)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return x
    cumulative = np.cumsum(np.insert(x, 0, 0.0))
    counts = np.minimum(np.arange(1, x.size + 1), window)
    return (cumulative[1:] - cumulative[np.maximum(np.arange(1, x.size + 1) - window, 0)]) / counts


def steps_to_target(curve: dict[str, list[float]], target: float, window: int) -> float:
    """Target-phase env steps until the moving-average return reaches ``target`` (NaN: never).

    Only full windows count: one lucky early episode does not reach the target on its own.
    """
    smoothed = moving_average(curve["return"], window)
    reached = np.flatnonzero(smoothed[window - 1 :] >= target) + (window - 1)
    return float(curve["timesteps"][int(reached[0])]) if reached.size else math.nan


def aggregate(out: Path, budget: TransferBudget) -> str:
    """Write ``transfer.json``, ``transfer.csv`` and the learning-curve figures; return markdown."""
    import matplotlib.pyplot as plt

    from mixedtraffic.evaluation.metrics import mean_interval
    from mixedtraffic.viz import plots

    curves: dict[str, list[dict[str, list[float]]]] = {}
    tests: dict[str, list[dict[str, Any]]] = {}
    for task in TASKS:
        for seed in budget.seeds:
            result = load_result(out, f"{task}_s{seed}")
            if result is not None:
                curves.setdefault(task, []).append(result["curve"])
                tests.setdefault(task, []).append(next(iter(result["tests"].values())))
    targets: dict[str, float] = {}
    for scenario, task in SCRATCH.items():
        finals = [
            moving_average(c["return"], budget.window)[-1]
            for c in curves.get(task, [])
            if c["return"]
        ]
        targets[scenario] = float(np.mean(finals)) if finals else math.nan
    rows = []
    for task, (source, target) in TASKS.items():
        runs, summaries = curves.get(task, []), tests.get(task, [])
        steps = [steps_to_target(c, targets[target], budget.window) for c in runs if c["return"]]
        final = mean_interval(
            moving_average(c["return"], budget.window)[-1] for c in runs if c["return"]
        )
        rows.append(
            {
                "task": task,
                "source": source or "-",
                "target": target,
                "runs": len(runs),
                "target_return": targets[target],
                "steps_to_target": float(np.mean(steps))
                if steps and np.isfinite(steps).all()
                else math.nan,
                "steps_to_target_per_seed": " / ".join(
                    "never" if math.isnan(x) else f"{x:.0f}" for x in steps
                ),
                "final_return": final.value,
                "final_return_low": final.low,
                "final_return_high": final.high,
                **{
                    m: float(np.mean([s[m] for s in summaries])) if summaries else math.nan
                    for m in ("C", "MF", "DT")
                },
                "MF_per_seed": " / ".join(f"{s['MF']:.1f}" for s in summaries),
            }
        )
    write_csv(out / "transfer.csv", rows)
    (out / "transfer.json").write_text(json.dumps({"tasks": rows, "curves": curves}, indent=2))
    figures = []
    for scenario in ("merge", "exit"):
        shown = {
            f"{task} ({TASKS[task][0] or 'scratch'} → {scenario})": (
                runs[0]["episode"],
                runs[0]["return"],
            )
            for task, runs in curves.items()
            if TASKS[task][1] == scenario and runs
        }
        if shown:
            fig = plots.learning_curves(
                shown,
                smooth=max(1, budget.window),
                xlabel="target-phase episode",
                ylabel="training return",
            )
            fig.axes[0].set_title(f"transfer to {scenario} (seed {budget.seeds[0]})", fontsize=10)
            figures.append(save_figure(fig, out, f"transfer_{scenario}.png"))
    plt.close("all")
    lines = [
        "## Transfer learning",
        "",
        f"Target return: the final {budget.window}-episode moving-average return of the "
        "from-scratch task.",
        "",
        f"Seeds {', '.join(map(str, budget.seeds))}; per-seed values are listed in seed order, the "
        "final return is the mean over seeds with a 95 % t interval, C, MF and DT are means over "
        "seeds of the test episodes.",
        "",
        "| task | source → target | steps to target (per seed) | final return | C % "
        "| MF % (per seed) | DT m |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {r['task']} | {r['source']} → {r['target']} | "
            f"{r['steps_to_target_per_seed'] or '-'} | "
            f"{r['final_return']:.2f} "
            f"[{r['final_return_low']:.2f}, {r['final_return_high']:.2f}] | "
            f"{r['C']:.1f} | {r['MF']:.1f} ({r['MF_per_seed'] or '-'}) | {r['DT']:.0f} |"
            for r in rows
        ),
        "",
        *(f"![{f}]({f})" for f in figures),
        "",
    ]
    return "\n".join(lines)
