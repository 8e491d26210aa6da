"""Sensitivity study, paper §9 H1: the altruistic gain of social over egoistic AVs vs HV
aggressiveness.

Social AVs (AV_S, φ = φ*) and egoistic AVs (AV_E, φ = 0) are trained and then tested with HVs
of graded aggressiveness (paper §3: level 0 conservative, 1 aggressive)::

    PG_safety     = C(AV_E) - C(AV_S)                       [percentage points]
    PG_efficiency = 100 · (DT(AV_S) - DT(AV_E)) / DT(AV_E)  [%]

- 1D: both axes at one level, with 2 and with 4 AVs;
- 2D: lateral (MOBIL) × longitudinal (IDM) levels, with 4 AVs.

H1 expects both gains to grow with aggressiveness. By default (``train_per_level=False``) each
(φ, N) pair is trained once with mixed HVs and tested at every level, which is cheap; with
``train_per_level=True`` (the paper budget) a pair is trained at each test level, as in the paper.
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

__all__ = ["BUDGETS", "SensitivityBudget", "aggregate", "jobs"]


@dataclass(frozen=True)
class SensitivityBudget(Budget):
    """:class:`~mixedtraffic.experiments.runs.Budget` plus the levels of the sensitivity study.

    :param levels: 1D aggressiveness levels in [0, 1]
    :param grid: lateral and longitudinal levels of the 2D grid
    :param agents: AV counts of the 1D study
    :param social_phi: φ* of the social AVs [°]
    :param train_per_level: train at every test level (else once, with mixed HVs)
    """

    levels: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    grid: tuple[float, ...] = (0.0, 0.5, 1.0)
    agents: tuple[int, ...] = (2, 4)
    social_phi: float = 45.0  # [°]
    train_per_level: bool = False


BUDGETS: dict[str, SensitivityBudget] = {
    "smoke": SensitivityBudget(
        train_episodes=2, test_episodes=1, duration=3.0, humans=5, rotation_steps=5,
        levels=(0.0, 1.0), grid=(0.0, 1.0),
        dqn={"prefill_episodes": 1, "buffer_size": 200, "batch_size": 8},
    ),
    "course": SensitivityBudget(
        train_episodes=300, test_episodes=40, duration=15.0, humans=12, rotation_steps=300,
        dqn={"prefill_episodes": 10, "buffer_size": 4_000},
    ),
    "paper": SensitivityBudget(
        train_episodes=10_000, test_episodes=200, seeds=(0, 1, 2), observation="velocity_map",
        levels=(0.0, 0.2, 0.4, 0.6, 0.8, 1.0), grid=(0.0, 0.25, 0.5, 0.75, 1.0),
        train_per_level=True,
    ),
}  # fmt: skip

POLICIES = {"social": None, "egoistic": 0.0}  # φ [°]; None = the budget's social_phi


def _phi(budget: SensitivityBudget, policy: str) -> float:
    phi = POLICIES[policy]
    return budget.social_phi if phi is None else phi


def _situations(budget: SensitivityBudget, agents: int) -> list[dict[str, Any]]:
    tests = [
        {"name": f"level={v:g}", "behaviour": {"lateral": v, "longitudinal": v}}
        for v in budget.levels
    ]
    if agents == max(budget.agents):
        tests += [
            {"name": f"lat={a:g}_lon={o:g}", "behaviour": {"lateral": a, "longitudinal": o}}
            for a in budget.grid
            for o in budget.grid
        ]
    unique = {t["name"]: t for t in tests}
    return list(unique.values())


def jobs(budget: SensitivityBudget) -> list[Job]:
    """One train-and-test job per (policy, AV count, seed[, training level])."""
    out: list[Job] = []
    for policy in POLICIES:
        for agents in budget.agents:
            for seed in budget.seeds:
                situations = _situations(budget, agents)
                if not budget.train_per_level:
                    training = budget.training(
                        phi_degrees=_phi(budget, policy),
                        agents=agents,
                        seed=seed,
                        behaviour="mixed",
                    )
                    out.append(
                        training_job(
                            f"{policy}_n{agents}_s{seed}",
                            training,
                            situations,
                            budget.test_episodes,
                        )
                    )
                    continue
                for situation in situations:
                    training = budget.training(
                        phi_degrees=_phi(budget, policy),
                        agents=agents,
                        seed=seed,
                        behaviour=situation["behaviour"],
                    )
                    name = f"{policy}_n{agents}_s{seed}_{situation['name']}"
                    out.append(training_job(name, training, [situation], budget.test_episodes))
    return out


def _tests(
    out: Path, budget: SensitivityBudget, policy: str, agents: int
) -> dict[str, list[dict[str, Any]]]:
    """Test summaries by situation name, one per seed (finished jobs only)."""
    found: dict[str, list[dict[str, Any]]] = {}
    for job in jobs(budget):
        if not job.name.startswith(f"{policy}_n{agents}_"):
            continue
        result = load_result(out, job.name)
        if result is None:
            continue
        for name, summary in result["tests"].items():
            found.setdefault(name, []).append(summary)
    return found


def _gain(social: list[dict[str, Any]], egoistic: list[dict[str, Any]]) -> dict[str, float]:
    """PG_safety (with a conservative 95% interval) and PG_efficiency, pooled over seeds."""
    if not social or not egoistic:
        return {
            "PG_safety": math.nan,
            "PG_safety_low": math.nan,
            "PG_safety_high": math.nan,
            "PG_efficiency": math.nan,
            "C_social": math.nan,
            "C_egoistic": math.nan,
        }
    c_s, c_e = (float(np.mean([s["C"] for s in group])) for group in (social, egoistic))
    n_s, n_e = (sum(int(s["episodes"]) for s in group) for group in (social, egoistic))
    dt_s, dt_e = (float(np.mean([s["DT"] for s in group])) for group in (social, egoistic))
    # conservative interval from the two Wilson intervals (never empty, even at 0 % vs 0 %)
    low_s, high_s, low_e, high_e = (
        float(np.mean([s[k] for s in group]))
        for group, k in (
            (social, "C_low"),
            (social, "C_high"),
            (egoistic, "C_low"),
            (egoistic, "C_high"),
        )
    )
    return {
        "PG_safety": c_e - c_s,
        "PG_safety_low": low_e - high_s,
        "PG_safety_high": high_e - low_s,
        "PG_efficiency": 100 * (dt_s - dt_e) / dt_e if dt_e else math.nan,
        "C_social": c_s,
        "C_egoistic": c_e,
        "DT_social": dt_s,
        "DT_egoistic": dt_e,
        "MF_social": float(np.mean([s["MF"] for s in social])),
        "MF_egoistic": float(np.mean([s["MF"] for s in egoistic])),
        "episodes": min(n_s, n_e),
    }


def aggregate(out: Path, budget: SensitivityBudget) -> str:
    """Write ``sensitivity_1d.csv``, ``sensitivity_2d.csv``, ``sensitivity.json`` and figures;
    return the report's markdown section."""
    from mixedtraffic.viz import plots

    rows_1d: list[dict[str, Any]] = []
    for agents in budget.agents:
        social, egoistic = (
            _tests(out, budget, "social", agents),
            _tests(out, budget, "egoistic", agents),
        )
        for level in budget.levels:
            name = f"level={level:g}"
            rows_1d.append(
                {
                    "agents": agents,
                    "level": level,
                    **_gain(social.get(name, []), egoistic.get(name, [])),
                }
            )
    many = max(budget.agents)
    social, egoistic = _tests(out, budget, "social", many), _tests(out, budget, "egoistic", many)
    rows_2d = [
        {"lateral": a, "longitudinal": o, **_gain(social.get(f"lat={a:g}_lon={o:g}", []),
                                                  egoistic.get(f"lat={a:g}_lon={o:g}", []))}
        for a in budget.grid
        for o in budget.grid
    ]  # fmt: skip
    write_csv(out / "sensitivity_1d.csv", rows_1d)
    write_csv(out / "sensitivity_2d.csv", rows_2d)
    (out / "sensitivity.json").write_text(json.dumps({"1d": rows_1d, "2d": rows_2d}, indent=2))
    figures = []
    for metric, label in (("PG_safety", "PG_safety [pp]"), ("PG_efficiency", "PG_efficiency [%]")):
        curves = {
            f"{n} AVs": (
                [r["level"] for r in rows_1d if r["agents"] == n],
                [r[metric] for r in rows_1d if r["agents"] == n],
            )
            for n in budget.agents
        }
        fig = plots.learning_curves(curves, xlabel="HV aggressiveness level", ylabel=label)
        fig.axes[0].axhline(0, color="grey", lw=0.8)
        figures.append(save_figure(fig, out, f"sensitivity_1d_{metric}.png"))
        grid = np.array(
            [
                [
                    next(r[metric] for r in rows_2d if r["lateral"] == a and r["longitudinal"] == o)
                    for a in budget.grid
                ]
                for o in budget.grid
            ]
        )
        fig = plots.sensitivity_grid(grid, budget.grid, budget.grid, metric=label)
        figures.append(save_figure(fig, out, f"sensitivity_2d_{metric}.png"))
    import matplotlib.pyplot as plt

    plt.close("all")
    trained = (
        "trained at each level"
        if budget.train_per_level
        else "trained once with mixed HVs, tested at each level"
    )
    lines = [
        "## Sensitivity (H1)",
        "",
        f"Social φ = {budget.social_phi:g}° vs egoistic φ = 0°; {trained}.",
        "",
        "| AVs | level | C egoistic % | C social % | PG_safety pp [95% CI] | PG_efficiency % | "
        "episodes |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows_1d:
        lines.append(
            f"| {r['agents']} | {r['level']:g} | {r['C_egoistic']:.1f} | {r['C_social']:.1f} | "
            f"{r['PG_safety']:.1f} [{r['PG_safety_low']:.1f}, {r['PG_safety_high']:.1f}] | "
            f"{r['PG_efficiency']:.1f} | {r.get('episodes', 0)} |"
        )
    lines += ["", *(f"![{f}]({f})" for f in figures), ""]
    return "\n".join(lines)


def h1_trend(out: Path) -> dict[str, float]:
    """Slope of PG_safety and PG_efficiency vs level (least squares), per AV count: H1 wants > 0."""
    rows = json.loads((out / "sensitivity.json").read_text())["1d"]
    slopes: dict[str, float] = {}
    for agents in sorted({r["agents"] for r in rows}):
        mine = [r for r in rows if r["agents"] == agents and np.isfinite(r["PG_safety"])]
        if len(mine) < 2:
            continue
        x = np.array([r["level"] for r in mine])
        for metric in ("PG_safety", "PG_efficiency"):
            slopes[f"{metric}_slope_n{agents}"] = float(
                np.polyfit(x, [r[metric] for r in mine], 1)[0]
            )
    return slopes
