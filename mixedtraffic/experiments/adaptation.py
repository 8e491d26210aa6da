"""Domain-adaptation study, paper §9 H2: train in each (scenario, behaviour) pair, test in all 8.

The pairs are {merge, exit} × {mixed, aggressive, moderate, conservative}. Each training pair
is one job that trains a social agent and then tests it in the 8 pairs, giving the 8×8
matrices (rows: trained in, columns: tested in) of::

    A_error (%) = 2/3 · C + 1/3 · 100 (1 - DT / DT_max)     (log colour scale)
    C (%) and DT (m)

H2 expects the diagonal to be best, and agents trained with moderate or mixed HVs to adapt best
(lowest mean A_error over the test pairs).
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

__all__ = [
    "BUDGETS",
    "PAIRS",
    "AdaptationBudget",
    "aggregate",
    "jobs",
    "seed_matrices",
    "seed_statistics",
]

SCENARIOS = ("merge", "exit")
BEHAVIOURS = ("mixed", "aggressive", "moderate", "conservative")
PAIRS = tuple(f"{s}/{b}" for s in SCENARIOS for b in BEHAVIOURS)


@dataclass(frozen=True)
class AdaptationBudget(Budget):
    """:class:`~mixedtraffic.experiments.runs.Budget` plus the trained agent's φ [°]."""

    phi_degrees: float = 45.0  # [°]


BUDGETS: dict[str, AdaptationBudget] = {
    "smoke": AdaptationBudget(
        train_episodes=2, test_episodes=1, duration=3.0, humans=5, rotation_steps=5,
        dqn={"prefill_episodes": 1, "buffer_size": 200, "batch_size": 8},
    ),
    "course": AdaptationBudget(
        train_episodes=250, test_episodes=25, duration=15.0, humans=12, rotation_steps=300,
        dqn={"prefill_episodes": 10, "buffer_size": 4_000},
    ),
    "paper": AdaptationBudget(
        train_episodes=10_000, test_episodes=200, seeds=(0, 1, 2), observation="velocity_map",
    ),
}  # fmt: skip


def _name(pair: str, seed: int) -> str:
    return f"train_{pair.replace('/', '-')}_s{seed}"


def jobs(budget: AdaptationBudget) -> list[Job]:
    """One job per (training pair, seed), testing in all 8 pairs."""
    situations = [
        {"name": pair, "scenario": pair.split("/")[0], "behaviour": pair.split("/")[1]}
        for pair in PAIRS
    ]
    out = []
    for pair in PAIRS:
        scenario, behaviour = pair.split("/")
        for seed in budget.seeds:
            training = budget.training(
                scenario=scenario, behaviour=behaviour, phi_degrees=budget.phi_degrees, seed=seed
            )
            out.append(training_job(_name(pair, seed), training, situations, budget.test_episodes))
    return out


def matrices(out: Path, budget: AdaptationBudget) -> dict[str, np.ndarray]:
    """The 8×8 matrices (mean over the finished seeds; NaN where a job has not finished)."""
    result: dict[str, np.ndarray] = {
        m: np.full((len(PAIRS), len(PAIRS)), np.nan) for m in ("A_error", "C", "DT", "MF")
    }
    for r, pair in enumerate(PAIRS):
        found = [load_result(out, _name(pair, seed)) for seed in budget.seeds]
        tests = [f["tests"] for f in found if f is not None]
        if not tests:
            continue
        for c, test in enumerate(PAIRS):
            for metric, matrix in result.items():
                matrix[r, c] = float(np.mean([t[test][metric] for t in tests]))
    return result


def seed_matrices(
    out: Path, budget: AdaptationBudget, metric: str = "A_error"
) -> dict[int, np.ndarray]:
    """One 8×8 ``metric`` matrix per seed whose 8 training jobs have all finished."""
    result: dict[int, np.ndarray] = {}
    for seed in budget.seeds:
        found = [load_result(out, _name(pair, seed)) for pair in PAIRS]
        tests = [f["tests"] for f in found if f is not None]
        if len(tests) == len(PAIRS):
            result[seed] = np.array(
                [[t[test][metric] for test in PAIRS] for t in tests], dtype=np.float64
            )
    return result


def seed_statistics(by_seed: dict[int, np.ndarray]) -> dict[str, Any]:
    """H2's two claims per seed, and their means over seeds with 95 % t intervals.

    - ``diagonal_gap``: mean of the diagonal minus mean off it (negative: the diagonal is better);
    - ``diagonal_best_columns``: test pairs whose best training pair is the pair itself;
    - ``by_training_pair``: each training pair's mean over the 8 test pairs;
    - ``moderate_mixed_gap``: mean of the mixed and moderate rows minus mean of the other rows
      (negative: mixed and moderate training adapt better);
    - ``same_scenario_gap``: mean of the cells trained and tested in the same scenario minus
      mean of the cells tested in the other one (negative: a scenario is learnt for itself).
    """
    from mixedtraffic.evaluation.metrics import mean_interval

    off = ~np.eye(len(PAIRS), dtype=bool)
    chosen = np.array([p.split("/")[1] in ("mixed", "moderate") for p in PAIRS])
    scenario = np.array([p.split("/")[0] for p in PAIRS])
    same = scenario[:, None] == scenario[None, :]
    per_seed: dict[str, dict[int, Any]] = {
        "diagonal_gap": {},
        "diagonal_best_columns": {},
        "moderate_mixed_gap": {},
        "same_scenario_gap": {},
    }
    rows: dict[str, dict[int, float]] = {p: {} for p in PAIRS}
    for seed, m in by_seed.items():
        per_seed["diagonal_gap"][seed] = float(np.mean(np.diag(m)) - np.mean(m[off]))
        per_seed["diagonal_best_columns"][seed] = int(
            sum(m[c, c] <= m[:, c].min() + 1e-9 for c in range(len(PAIRS)))
        )
        by_row = m.mean(axis=1)
        per_seed["moderate_mixed_gap"][seed] = float(by_row[chosen].mean() - by_row[~chosen].mean())
        per_seed["same_scenario_gap"][seed] = float(m[same].mean() - m[~same].mean())
        for pair, value in zip(PAIRS, by_row, strict=True):
            rows[pair][seed] = float(value)

    def summary(values: dict[int, float]) -> dict[str, Any]:
        estimate = mean_interval(values.values())
        return {
            "per_seed": values,
            "mean": estimate.value,
            "low": estimate.low,
            "high": estimate.high,
        }

    return {
        "seeds": sorted(by_seed),
        "diagonal_gap": summary(per_seed["diagonal_gap"]),
        "diagonal_best_columns": per_seed["diagonal_best_columns"],
        "moderate_mixed_gap": summary(per_seed["moderate_mixed_gap"]),
        "same_scenario_gap": summary(per_seed["same_scenario_gap"]),
        "by_training_pair": {p: summary(v) for p, v in rows.items()},
    }


def _seed_lines(stats: dict[str, Any], metric: str) -> list[str]:
    seeds = stats["seeds"]

    def values(s: dict[str, Any]) -> str:
        return " / ".join(f"{s['per_seed'][k]:.1f}" for k in seeds)

    def mean(s: dict[str, Any]) -> str:
        return f"{s['mean']:.1f} [{s['low']:.1f}, {s['high']:.1f}]"

    gap, mixed, same = (
        stats["diagonal_gap"],
        stats["moderate_mixed_gap"],
        stats["same_scenario_gap"],
    )
    best = " / ".join(str(stats["diagonal_best_columns"][k]) for k in seeds)
    return [
        f"### {metric} over seeds ({', '.join(map(str, seeds))}; mean with a 95 % t interval over "
        "seeds)",
        "",
        f"- Diagonal minus off-diagonal mean {metric} (negative: trained-in pairs are tested "
        f"best): {values(gap)} per seed; mean {mean(gap)} pp.",
        f"- Test pairs whose best training pair is the pair itself: {best} of {len(PAIRS)} per "
        "seed.",
        f"- Mixed and moderate training rows minus the other rows (negative: they adapt better): "
        f"{values(mixed)} per seed; mean {mean(mixed)} pp.",
        "- Trained and tested in the same scenario minus tested in the other (negative: a "
        f"scenario is learnt for itself): {values(same)} per seed; mean {mean(same)} pp.",
        "",
        f"| trained in | mean {metric} % per seed ({' / '.join(map(str, seeds))}) | mean over "
        "seeds [95 %] |",
        "|---|---|---|",
        *(f"| {p} | {values(s)} | {mean(s)} |" for p, s in stats["by_training_pair"].items()),
        "",
    ]


def aggregate(out: Path, budget: AdaptationBudget) -> str:
    """Write ``adaptation.json``, ``adaptation_<metric>.csv`` and heatmaps; return markdown."""
    import matplotlib.pyplot as plt

    from mixedtraffic.viz import plots

    found = matrices(out, budget)
    stats = {}
    # the paper's score, and the mission (which A_error leaves out)
    for metric in ("A_error", "MF"):
        by_seed = seed_matrices(out, budget, metric)
        if by_seed:
            stats[metric] = seed_statistics(by_seed)
    (out / "adaptation.json").write_text(
        json.dumps(
            {
                "pairs": list(PAIRS),
                **{k: v.tolist() for k, v in found.items()},
                "over_seeds": stats,
            },
            indent=2,
        )
    )
    figures = []
    metrics = (
        ("A_error", "A_error [%]", True),
        ("C", "C [%]", False),
        ("DT", "DT [m]", False),
        ("MF", "MF [%]", False),
    )
    for metric, label, log in metrics:
        rows = [
            {"trained_in": p, **{q: found[metric][r, c] for c, q in enumerate(PAIRS)}}
            for r, p in enumerate(PAIRS)
        ]
        write_csv(out / f"adaptation_{metric}.csv", rows)
        fig = plots.adaptation_matrix(found[metric], PAIRS, metric=label, log=log)
        figures.append(save_figure(fig, out, f"adaptation_{metric}.png"))
    plt.close("all")
    error = found["A_error"]
    lines = ["## Domain adaptation (H2)", ""]
    if np.isfinite(error).all():
        diagonal = float(np.mean(np.diag(error)))
        off = float(np.mean(error[~np.eye(len(PAIRS), dtype=bool)]))
        by_row = error.mean(axis=1)
        best = PAIRS[int(np.argmin(by_row))]
        lines += [
            f"Mean A_error on the diagonal {diagonal:.1f} %, off the diagonal {off:.1f} %; "
            f"best-adapting training pair (lowest mean A_error): **{best}** ({by_row.min():.1f} "
            "%).",
            "",
            "| trained in | mean A_error % over the 8 test pairs |",
            "|---|---|",
            *(f"| {p} | {v:.1f} |" for p, v in zip(PAIRS, by_row, strict=True)),
            "",
        ]
    else:
        unfinished = int(np.isnan(error).any(axis=1).sum())
        lines += [f"{unfinished} of {len(PAIRS)} training pairs have not finished.", ""]
    for metric, values in stats.items():
        lines += _seed_lines(values, metric)
    lines += [*(f"![{f}]({f})" for f in figures), ""]
    return "\n".join(lines)


def h2_summary(out: Path) -> dict[str, Any]:
    """Whether the diagonal is best per test column, and which training pair adapts best."""
    data = json.loads((out / "adaptation.json").read_text())
    error = np.array(data["A_error"], dtype=float)
    if not np.isfinite(error).all():
        return {"complete": False}
    diagonal_best = [bool(error[c, c] <= error[:, c].min() + 1e-9) for c in range(len(PAIRS))]
    by_row = error.mean(axis=1)
    return {
        "complete": True,
        "diagonal_best_columns": int(sum(diagonal_best)),
        "best_training_pair": PAIRS[int(np.argmin(by_row))],
        "mean_A_error_by_training_pair": dict(zip(PAIRS, (float(v) for v in by_row), strict=True)),
        "diagonal_mean": float(np.mean(np.diag(error))),
        "off_diagonal_mean": float(np.mean(error[~np.eye(len(PAIRS), dtype=bool)]))
        if math.isfinite(error.sum())
        else math.nan,
    }
