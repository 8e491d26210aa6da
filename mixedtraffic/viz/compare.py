"""Small seeded comparisons for the notebooks: policies × human-driver behaviours.

:func:`compare_policies` runs the same seeds for every (behaviour, policy) pair, so that the
pairs differ only by what is compared, and returns one row of episode metrics per episode.
:func:`share_table` turns the rows into the shares (mission failure %, crash %) with their 95 %
Wilson intervals that :func:`~mixedtraffic.viz.plots.metric_bars` draws, and
:func:`mean_table` does the same for a mean (distance travelled [m]).

The paper's metrics with confidence intervals over many episodes are
:mod:`mixedtraffic.evaluation.metrics`;
this module is the few-episode version a notebook cell can afford.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import gymnasium as gym

from mixedtraffic.env.config import safety_mask
from mixedtraffic.evaluation.metrics import mean_interval, wilson_interval
from mixedtraffic.evaluation.rollout import run_rollout
from mixedtraffic.gym_ids import SCENARIO_IDS
from mixedtraffic.observations.registry import env_config_for
from mixedtraffic.viz.plots import Interval

__all__ = ["compare_policies", "mean_table", "share_table"]


def compare_policies(
    policies: Mapping[str, Any],
    behaviours: Sequence[Any] = ("aggressive", "moderate", "conservative"),
    episodes: int = 5,
    seed: int = 0,
    scenario: str = "merge",
    threshold: float = 0.0,
    config: dict[str, Any] | None = None,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """Episode metrics of every policy under every behaviour, on seeds ``seed .. seed+episodes-1``.

    :param policies: ``{name: policy}`` (anything :func:`~mixedtraffic.policies.as_policy` takes)
    :param behaviours: env ``behaviour`` values (a preset, "mixed", a graded level, ...)
    :param episodes: episodes per pair
    :param seed: first seed
    :param scenario: "merge" or "exit"
    :param threshold: safety mask TTC threshold [s]; 0 = no mask
    :param config: other env config keys (a learned policy gets the observation it reads, see
        :func:`~mixedtraffic.observations.env_config_for`)
    :param progress: show a tqdm bar over all ``len(behaviours) * len(policies) * episodes``
        episodes
    :return: rows with ``behaviour``, ``policy``, ``threshold`` and :meth:`Rollout.metrics` keys
        (``mission``, ``crash``, ``av_crash``, ``distance_m``, ``av_return``, ``interventions``,
        ...)
    """
    if episodes < 1:
        raise ValueError(f"episodes={episodes!r} must be >= 1")
    mask = safety_mask(config, threshold)
    rows = []
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(behaviours) * len(policies) * episodes, desc="compare", unit="episode")
    for behaviour in behaviours:
        base = {**(config or {}), "behaviour": behaviour, "safety": None}
        envs: dict[str, gym.Env[Any, Any]] = {}  # one env per observation the policies read
        for name, policy in policies.items():
            policy_config = env_config_for(policy, base)
            key = repr(policy_config.get("observation"))
            if key not in envs:
                envs[key] = gym.make(SCENARIO_IDS[scenario], config=policy_config)
            env = envs[key]
            for episode in range(episodes):
                rollout = run_rollout(env, policy, seed + episode, mask=mask, substeps=False)
                rows.append(
                    {
                        "behaviour": str(behaviour),
                        "policy": name,
                        "threshold": threshold,
                        **rollout.metrics(),
                    }
                )
                if bar is not None:
                    bar.update()
        for env in envs.values():
            env.close()
    if bar is not None:
        bar.close()
    return rows


def _groups(
    rows: Iterable[dict[str, Any]], group: str, series: str
) -> dict[str, dict[str, list[dict[str, Any]]]]:
    table: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for row in rows:
        table.setdefault(str(row[group]), {}).setdefault(str(row[series]), []).append(row)
    return table


def share_table(
    rows: Iterable[dict[str, Any]],
    metric: str = "mission_failed",
    group: str = "behaviour",
    series: str = "policy",
) -> dict[str, dict[str, Interval]]:
    """Share of episodes [%] where ``metric`` holds, with its 95 % Wilson interval.

    :param metric: "mission_failed" (mission not accomplished), or a boolean row key such as
        "crash" or "av_crash"
    :return: ``{group: {series: (share, low, high)}}`` in percent
    """
    result: dict[str, dict[str, Interval]] = {}
    for g, by_series in _groups(rows, group, series).items():
        for s, cell in by_series.items():
            hits = sum(
                (r["mission"] != "accomplished") if metric == "mission_failed" else bool(r[metric])
                for r in cell
            )
            result.setdefault(g, {})[s] = wilson_interval(hits, len(cell)).interval()  # in %
    return result


def mean_table(
    rows: Iterable[dict[str, Any]],
    metric: str = "distance_m",
    group: str = "behaviour",
    series: str = "policy",
) -> dict[str, dict[str, Interval]]:
    """Mean of ``metric`` with its 95 % interval (Student t): ``{group: {series: (mean, low,
    high)}}``."""
    return {
        g: {
            s: mean_interval([float(r[metric]) for r in cell]).interval()
            for s, cell in by_series.items()
        }
        for g, by_series in _groups(rows, group, series).items()
    }
