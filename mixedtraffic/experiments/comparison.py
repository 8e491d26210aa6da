"""Architecture and safety comparison, paper §9 H3: C %, MF % and DT under three HV behaviours.

| approach | network | learner | safety mask | trained with HVs |
|---|---|---|---|---|
| conv2d_dqn | Conv2D (stacked maps) | DQN (no double-Q) | no | moderate |
| conv3d_a2c | Conv3D | SB3 A2C | no | moderate |
| conv3d_dqn_no_mask | Conv3D | double DQN, social | no | moderate |
| full | Conv3D | double DQN, social | safe_th = 1.5 s | mixed (robust) |
| full_threshold0 | Conv3D | double DQN, social | safe_th = 0 (off) | mixed (robust) |

All use the VelocityMap observation and φ = φ*. Each is tested with aggressive, moderate and
conservative HVs. H3 expects the full method to crash least, above all with aggressive HVs, and
``full_threshold0`` (the same agent without the prioritizer) to crash more than ``full``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mixedtraffic.experiments.runs import Budget, save_figure, training_job, write_csv
from mixedtraffic.experiments.sweep import Job, load_result

__all__ = ["APPROACHES", "BUDGETS", "TEST_BEHAVIOURS", "ComparisonBudget", "aggregate", "jobs"]

TEST_BEHAVIOURS = ("aggressive", "moderate", "conservative")
# TrainingConfig overrides; "dqn" merges with the budget's
APPROACHES: dict[str, dict[str, Any]] = {
    "conv2d_dqn": {
        "extractor": "conv2d",
        "safety_threshold": 0.0,
        "behaviour": "moderate",
        "dqn": {"double_q": False},
    },
    "conv3d_a2c": {"extractor": "conv3d", "safety_threshold": 0.0, "behaviour": "moderate"},
    "conv3d_dqn_no_mask": {"extractor": "conv3d", "safety_threshold": 0.0, "behaviour": "moderate"},
    "full": {"extractor": "conv3d", "safety_threshold": 1.5, "behaviour": "mixed"},
    "full_threshold0": {"extractor": "conv3d", "safety_threshold": 0.0, "behaviour": "mixed"},
}


@dataclass(frozen=True)
class ComparisonBudget(Budget):
    """:class:`~mixedtraffic.experiments.runs.Budget` plus φ* [°] and A2C overrides."""

    phi_degrees: float = 45.0  # [°]
    scenario: str = "merge"
    a2c_n_steps: int = 5  # [env steps] per A2C update


BUDGETS: dict[str, ComparisonBudget] = {
    "smoke": ComparisonBudget(
        train_episodes=2, test_episodes=1, duration=3.0, humans=5, rotation_steps=5,
        observation="velocity_map",
        dqn={"prefill_episodes": 1, "buffer_size": 200, "batch_size": 8},
    ),
    "course": ComparisonBudget(
        train_episodes=200, test_episodes=30, duration=15.0, humans=12, rotation_steps=300,
        observation="velocity_map", dqn={"prefill_episodes": 10, "buffer_size": 4_000},
    ),
    "paper": ComparisonBudget(
        train_episodes=10_000, test_episodes=200, seeds=(0, 1, 2), observation="velocity_map",
    ),
}  # fmt: skip


def jobs(budget: ComparisonBudget) -> list[Job]:
    """One job per (approach, seed), testing under the three behaviours."""
    situations = [{"name": b, "behaviour": b} for b in TEST_BEHAVIOURS]
    out = []
    for approach, overrides in APPROACHES.items():
        for seed in budget.seeds:
            values = {**overrides, "dqn": {**dict(budget.dqn), **overrides.get("dqn", {})}}
            training = budget.training(
                scenario=budget.scenario, phi_degrees=budget.phi_degrees, seed=seed, **values
            )
            name = f"{approach}_s{seed}"
            if approach == "conv3d_a2c":
                job = Job(
                    name,
                    "mixedtraffic.experiments.actor_critic:train_a2c_and_test",
                    {
                        "training": training,
                        "situations": situations,
                        "test_episodes": budget.test_episodes,
                        "a2c": {"n_steps": budget.a2c_n_steps},
                    },
                )
            else:
                job = training_job(name, training, situations, budget.test_episodes)
            out.append(job)
    return out


def table(out: Path, budget: ComparisonBudget) -> list[dict[str, Any]]:
    """One row per (approach, behaviour): C, MF, DT with CIs (first seed's CIs; mean over seeds)."""
    rows = []
    for approach in APPROACHES:
        found = [load_result(out, f"{approach}_s{seed}") for seed in budget.seeds]
        results = [f for f in found if f is not None]
        for behaviour in TEST_BEHAVIOURS:
            row: dict[str, Any] = {
                "approach": approach,
                "behaviour": behaviour,
                "seeds": len(results),
            }
            for metric in ("C", "MF", "DT", "C_av", "interventions_per_episode", "episodes"):
                values = [r["tests"][behaviour][metric] for r in results]
                row[metric] = sum(values) / len(values) if values else float("nan")
            for metric in ("C", "MF", "DT"):
                for side in ("low", "high"):
                    values = [r["tests"][behaviour][f"{metric}_{side}"] for r in results]
                    row[f"{metric}_{side}"] = sum(values) / len(values) if values else float("nan")
            rows.append(row)
    return rows


def aggregate(out: Path, budget: ComparisonBudget) -> str:
    """Write ``comparison.csv``, ``comparison.json`` and bar charts; return markdown."""
    import matplotlib.pyplot as plt

    from mixedtraffic.viz import plots

    rows = table(out, budget)
    write_csv(out / "comparison.csv", rows)
    (out / "comparison.json").write_text(json.dumps(rows, indent=2))
    figures = []
    for metric, label in (("C", "C [%]"), ("MF", "MF [%]"), ("DT", "DT [m]")):
        bars = {b: {r["approach"]: (r[metric], r[f"{metric}_low"], r[f"{metric}_high"])
                    for r in rows if r["behaviour"] == b} for b in TEST_BEHAVIOURS}  # fmt: skip
        fig = plots.metric_bars(bars, ylabel=label, title=f"{label} by HV behaviour (95% CI)")
        figures.append(save_figure(fig, out, f"comparison_{metric}.png"))
    plt.close("all")

    def cell(r: dict[str, Any], m: str, digits: int = 1) -> str:
        return f"{r[m]:.{digits}f} [{r[m + '_low']:.{digits}f}, {r[m + '_high']:.{digits}f}]"

    lines = [
        "## Architectures and safety (H3)",
        "",
        "| approach | HVs | C % [95% CI] | MF % [95% CI] | DT m [95% CI] | mask interventions / "
        "episode | episodes |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {r['approach']} | {r['behaviour']} | {cell(r, 'C')} | {cell(r, 'MF')} | "
            f"{cell(r, 'DT', 0)} | "
            f"{r['interventions_per_episode']:.2f} | {r['episodes']:.0f} |"
            for r in rows
        ),
        "",
        *(f"![{f}]({f})" for f in figures),
        "",
    ]
    return "\n".join(lines)
