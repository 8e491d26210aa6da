"""Evaluation metrics, paper §8: per-episode records and C, MF, DT, PG_safety, PG_efficiency and
A_error with 95% CIs.

``evaluate(policy, env_id, config, episodes, seed)`` runs ``episodes`` test episodes with seeds
``seed, seed + 1, ...`` (one seed, one rollout), all AVs driven by ``policy``, and returns an
:class:`EvaluationReport`. The aggregates::

    C  (%)  = 100 · (episodes with a crash of any vehicle) / episodes
    MF (%)  = 100 · (episodes whose mission failed) / episodes
    DT (m)  = mean over episodes of the mean distance travelled by the vehicles
    PG_safety     = C(AV_E) - C(AV_S)                       [percentage points]
    PG_efficiency = 100 · (DT(AV_S) - DT(AV_E)) / DT(AV_E)  [%]
    A_error (%)   = w_s · C + w_e · 100 · (1 - DT / DT_max), w_s = 2/3, w_e = 1/3

The intervals are 95%: Wilson score intervals for the rates, normal (Student t for few values)
intervals for means. :func:`across_seeds` aggregates reports of several training seeds with a
t-interval over the seeds.

A policy is anything :func:`mixedtraffic.policies.as_policy` accepts: a
:class:`~mixedtraffic.learning.SafeDQN` (or another SB3 model), a scripted policy
``policy(scene) -> actions`` from :mod:`mixedtraffic.policies`, or an object with
``act(state)``. Each episode is one :func:`~mixedtraffic.evaluation.rollout.run_rollout`; with
``safe`` (the default for learned policies) the env's own safety mask is applied there.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from mixedtraffic.env.core import MixedTrafficEnv, multi_agent_env
from mixedtraffic.evaluation.records import EpisodeRecord, episode_record
from mixedtraffic.evaluation.rollout import run_rollout
from mixedtraffic.observations.registry import env_config_for
from mixedtraffic.policies.protocol import as_policy, is_learned

__all__ = [
    "Estimate",
    "EvaluationReport",
    "adaptation_error",
    "across_seeds",
    "efficiency_gain",
    "evaluate",
    "max_distance",
    "mean_interval",
    "run_episode",
    "safety_gain",
    "wilson_interval",
]

Z95 = 1.959963984540054  # two-sided 95% normal quantile
_T95 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
        2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
        2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042)  # df 1..30


# ------------------------------------------------------------------ statistics


@dataclass(frozen=True)
class Estimate:
    """A value with its 95% confidence interval.

    :param value: the point estimate
    :param low: lower bound
    :param high: upper bound
    :param unit: "%", "m", ...
    """

    value: float
    low: float
    high: float
    unit: str = ""

    def __str__(self) -> str:
        return f"{self.value:.1f} {self.unit} [{self.low:.1f}, {self.high:.1f}]".replace("  ", " ")

    def interval(self) -> tuple[float, float, float]:
        """(value, low, high), as the plots take it."""
        return self.value, self.low, self.high


def wilson_interval(successes: int, trials: int) -> Estimate:
    """Rate in % with its 95% Wilson score interval (sound near 0 % and 100 %)."""
    if trials <= 0:
        return Estimate(math.nan, math.nan, math.nan, "%")
    p = successes / trials
    z2 = Z95**2
    centre = (p + z2 / (2 * trials)) / (1 + z2 / trials)
    half = Z95 * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials**2)) / (1 + z2 / trials)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == trials else min(1.0, centre + half)
    return Estimate(100 * p, 100 * low, 100 * high, "%")


def mean_interval(values: Iterable[float], unit: str = "") -> Estimate:
    """Mean with its 95% interval: Student t up to 30 degrees of freedom, normal beyond."""
    x = np.asarray(list(values), dtype=float)
    if x.size == 0:
        return Estimate(math.nan, math.nan, math.nan, unit)
    mean = float(x.mean())
    if x.size == 1:
        return Estimate(mean, mean, mean, unit)
    quantile = _T95[x.size - 2] if x.size - 1 <= len(_T95) else Z95
    half = quantile * float(x.std(ddof=1)) / math.sqrt(x.size)
    return Estimate(mean, mean - half, mean + half, unit)


def run_episode(
    env: MixedTrafficEnv,
    policy: Any,
    seed: int,
    episode: int = 0,
    gamma: float = 0.95,
    *,
    safe: bool | None = None,
) -> EpisodeRecord:
    """Play one episode with every AV driven by ``policy`` (:func:`run_rollout`) and record it.

    :param policy: anything :func:`mixedtraffic.policies.as_policy` takes
    :param gamma: discount factor of :attr:`EpisodeRecord.discounted` (paper §6: 0.95)
    :param safe: apply the env's own safety mask (default: for learned policies, not for scripted
        ones; see :func:`evaluate`)
    """
    apply = is_learned(policy) if safe is None else safe
    return episode_record(
        run_rollout(env, policy, seed, mask=apply, substeps=False), episode, gamma
    )


# ------------------------------------------------------------------ report


@dataclass
class EvaluationReport:
    """Per-episode records and the paper §8 aggregates.

    :param records: one :class:`EpisodeRecord` per episode
    :param env_id: the evaluated env
    :param config: the env config overrides used (JSON-friendly form)
    """

    records: list[EpisodeRecord]
    env_id: str = ""
    config: dict[str, Any] = field(default_factory=dict)

    @property
    def episodes(self) -> int:
        return len(self.records)

    @property
    def crash(self) -> Estimate:
        """C (%): episodes with a crash of any vehicle."""
        return wilson_interval(sum(r.crashed for r in self.records), self.episodes)

    @property
    def av_crash(self) -> Estimate:
        """Episodes with a crash involving an AV (%)."""
        return wilson_interval(sum(r.av_crashed for r in self.records), self.episodes)

    @property
    def mission_failure(self) -> Estimate:
        """MF (%): episodes whose mission was not accomplished."""
        return wilson_interval(sum(r.mission_failed for r in self.records), self.episodes)

    @property
    def distance(self) -> Estimate:
        """DT (m): mean distance travelled by the vehicles."""
        return mean_interval((r.distance["all"] for r in self.records), "m")

    def distance_of(self, kind: str) -> Estimate:
        """Mean distance travelled by one class ("av", "hv", "mission") [m]."""
        return mean_interval((r.distance[kind] for r in self.records), "m")

    @property
    def no_safe_action(self) -> Estimate:
        """Episodes in which the mask left some AV with no safe action at some decision (%)."""
        return wilson_interval(sum(r.no_safe_action > 0 for r in self.records), self.episodes)

    @property
    def interventions(self) -> float:
        """Mean mask interventions per episode."""
        return float(np.mean([r.interventions for r in self.records])) if self.records else math.nan

    def summary(self) -> dict[str, Any]:
        """The aggregates as a flat dict (value, low, high per metric)."""
        out: dict[str, Any] = {"episodes": self.episodes}
        for name, estimate in (
            ("C", self.crash),
            ("C_av", self.av_crash),
            ("MF", self.mission_failure),
            ("DT", self.distance),
            ("DT_av", self.distance_of("av")),
            ("no_safe_action", self.no_safe_action),
        ):
            out.update(
                {name: estimate.value, f"{name}_low": estimate.low, f"{name}_high": estimate.high}
            )
        out["interventions_per_episode"] = self.interventions
        return out

    def to_frame(self) -> list[dict[str, Any]]:
        """One flat dict per episode (``pandas.DataFrame(report.to_frame())`` if you like)."""
        return [record.row() for record in self.records]

    def __str__(self) -> str:
        return (
            f"{self.episodes} episodes: C {self.crash}, MF {self.mission_failure}, "
            f"DT {self.distance}, AV crashes {self.av_crash}, "
            f"interventions/episode {self.interventions:.2f}"
        )


def evaluate(
    policy: Any,
    env_id: str = "mixedtraffic/merge-v0",
    config: dict[str, Any] | None = None,
    episodes: int = 200,
    seed: int = 0,
    *,
    safe: bool | None = None,
    progress: bool = False,
) -> EvaluationReport:
    """Run ``episodes`` seeded test episodes and report C, MF, DT (paper §8).

    :param policy: see :func:`mixedtraffic.policies.as_policy`
    :param env_id: gymnasium id
    :param config: env config overrides (a learned policy's own observation is added, see
        :func:`~mixedtraffic.observations.env_config_for`)
    :param episodes: number of test episodes
    :param seed: seed of the first episode (then ``seed + 1``, ...)
    :param safe: apply the env's safety mask (default: True for learned policies, False for
        scripted ones)
    :param progress: show a tqdm bar
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} must be an integer >= 1")
    policy = as_policy(policy)  # once, not at every episode
    apply = is_learned(policy) if safe is None else safe
    env = gym.make(env_id, config=env_config_for(policy, config))
    multi_agent = multi_agent_env(env)
    indices: Iterable[int] = range(episodes)
    if progress:
        from tqdm.auto import tqdm

        indices = tqdm(indices, desc="evaluate", unit="episode")
    records = [run_episode(multi_agent, policy, seed + i, episode=i, safe=apply) for i in indices]
    env.close()
    printable = {k: (v if isinstance(v, int | float | str | bool | type(None)) else repr(v))
                 for k, v in (config or {}).items()}
    return EvaluationReport(records, env_id, printable)


# ------------------------------------------------------------------ comparisons


def safety_gain(social: EvaluationReport, egoistic: EvaluationReport) -> float:
    """PG_safety = C(AV_E) - C(AV_S) [percentage points]; positive: the social AVs crash less."""
    return egoistic.crash.value - social.crash.value


def efficiency_gain(social: EvaluationReport, egoistic: EvaluationReport) -> float:
    """PG_efficiency = 100 (DT(AV_S) - DT(AV_E)) / DT(AV_E) [%]."""
    return 100.0 * (social.distance.value - egoistic.distance.value) / egoistic.distance.value


def max_distance(config: dict[str, Any] | None = None) -> float:
    """DT_max [m]: every vehicle at the speed limit for the whole episode."""
    defaults = MixedTrafficEnv.default_config()
    merged = {**defaults, **(config or {})}
    return float(merged["speed_limit"]) * float(merged["duration"])


def adaptation_error(
    report: EvaluationReport,
    dt_max: float,
    safety_weight: float = 2 / 3,
    efficiency_weight: float = 1 / 3,
) -> float:
    """A_error (%) = w_s · C + w_e · 100 (1 - DT / DT_max).

    :param report: the agent's report in the test situation
    :param dt_max: DT_max of the test situation [m] (see :func:`max_distance`)
    :param safety_weight: w_s
    :param efficiency_weight: w_e
    """
    if not dt_max > 0:
        raise ValueError(f"dt_max={dt_max!r} must be a positive distance [m]")
    return safety_weight * report.crash.value + efficiency_weight * 100 * (
        1 - report.distance.value / dt_max
    )


def across_seeds(reports: Sequence[EvaluationReport]) -> dict[str, Estimate]:
    """C, MF and DT over several training seeds: mean and 95% t-interval of the per-seed values."""
    return {
        "C": mean_interval((r.crash.value for r in reports), "%"),
        "MF": mean_interval((r.mission_failure.value for r in reports), "%"),
        "DT": mean_interval((r.distance.value for r in reports), "m"),
    }
