"""Behaviour classification from the traffic graph, paper §3 (how the presets were validated).

At each step t the traffic is a graph: vertices are vehicles, and the edge weight between
vehicles k and m is their travel distance along the road,
``A(k, m) = |s_k - s_m| + lane_width * |l_k - l_m|`` (longitudinal distance plus the lateral
distance of the lane changes between them). This distance obeys the triangle inequality, so the
shortest-path distance d_t(k, m) is A(k, m) itself.

- Closeness centrality: ``C_C^k[t] = (N - 1) / Σ_m d_t(k, m)``.
- Degree centrality: ``C_D^k[t] = |N_k(t)| + C_D^k[t-1]``, where N_k(t) holds the *new*
  neighbours m of k at t: never adjacent to k before, within ``proximity`` metres of it, and no
  faster than k (so it counts the vehicles k catches up with: overspeeding).
- Style likelihood estimates: ``SLE_l(t) = |dC_C/dt|`` (overtaking and sudden lane changes) and
  ``SLE_o(t) = |dC_D/dt|`` (overspeeding), each summarised by its maximum over the window.

:func:`style_estimates` computes SLE_l and SLE_o for every vehicle of a recorded sequence of
scenes, :func:`simulate_styles` runs the paper's loop (simulate one behaviour, then measure),
and :class:`BehaviourClassifier` labels a driver by its nearest preset in (SLE_l max, SLE_o max).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from mixedtraffic.actions import IDLE
from mixedtraffic.env.core import multi_agent_env
from mixedtraffic.gym_ids import SCENARIO_IDS
from mixedtraffic.scene import HV, MISSION, Scene
from mixedtraffic.traffic.behaviours import DriverBehaviour

__all__ = [
    "BehaviourClassifier",
    "StyleEstimates",
    "closeness_centrality",
    "degree_centrality",
    "simulate_styles",
    "style_estimates",
    "travel_distances",
]


def travel_distances(scene: Scene, lane_width: float = 4.0) -> np.ndarray:
    """(n, n) travel distance A(k, m) along the road [m]."""
    s = scene.position[:, 0]
    lanes = scene.lane.astype(float)
    result: np.ndarray = np.abs(s[:, None] - s[None, :]) + lane_width * np.abs(
        lanes[:, None] - lanes[None, :]
    )
    return result


def closeness_centrality(distances: np.ndarray) -> np.ndarray:
    """(n,) ``C_C^k = (N - 1) / Σ_m d(k, m)`` from an (n, n) distance matrix [1/m]."""
    n = distances.shape[0]
    totals = distances.sum(axis=1)
    with np.errstate(divide="ignore"):
        result: np.ndarray = np.where(totals > 0, (n - 1) / totals, 0.0)
    return result


def degree_centrality(
    scenes: Sequence[Scene], proximity: float = 30.0, lane_width: float = 4.0
) -> np.ndarray:
    """(T, n) cumulative count of new, no-faster neighbours within ``proximity`` [m]."""
    count = scenes[0].count
    met = np.zeros((count, count), dtype=bool)
    degree = np.zeros((len(scenes), count))
    total = np.zeros(count)
    for t, scene in enumerate(scenes):
        near = travel_distances(scene, lane_width) <= proximity
        np.fill_diagonal(near, False)
        slower = scene.speed[None, :] <= scene.speed[:, None]  # m no faster than k
        new = near & slower & ~met
        total = total + new.sum(axis=1)
        met |= near
        degree[t] = total
    return degree


@dataclass(frozen=True)
class StyleEstimates:
    """SLE_l and SLE_o of every vehicle over a window.

    :param sle_l: (T-1, n) |dC_C/dt| [1/(m s)]
    :param sle_o: (T-1, n) |dC_D/dt| [1/s]
    :param kind: (n,) vehicle kinds
    :param ids: vehicle ids
    """

    sle_l: np.ndarray
    sle_o: np.ndarray
    kind: np.ndarray
    ids: tuple[str, ...]

    @property
    def sle_l_max(self) -> np.ndarray:
        """(n,) maximum of SLE_l over the window."""
        result: np.ndarray = self.sle_l.max(axis=0)
        return result

    @property
    def sle_o_max(self) -> np.ndarray:
        """(n,) maximum of SLE_o over the window."""
        result: np.ndarray = self.sle_o.max(axis=0)
        return result

    def features(self, humans_only: bool = True) -> np.ndarray:
        """(k, 2) rows ``[SLE_l max, SLE_o max]``, for the HVs only by default."""
        rows = np.stack([self.sle_l_max, self.sle_o_max], axis=1)
        if humans_only:
            rows = rows[(self.kind == HV) | (self.kind == MISSION)]
        return rows


def style_estimates(
    scenes: Sequence[Scene], dt: float, proximity: float = 30.0, lane_width: float = 4.0
) -> StyleEstimates:
    """SLE_l and SLE_o for every vehicle of ``scenes`` (the same vehicles in every scene).

    :param scenes: consecutive snapshots, ``dt`` seconds apart
    :param dt: time between snapshots [s]
    :param proximity: radius of the degree-centrality neighbourhood [m]
    """
    if len(scenes) < 2:
        raise ValueError(f"scenes has {len(scenes)} snapshots; at least 2 are needed")
    if not dt > 0:
        raise ValueError(f"dt={dt!r} must be a positive number of seconds")
    ids = scenes[0].ids
    if any(scene.ids != ids for scene in scenes):
        raise ValueError("every scene must list the same vehicles in the same order")
    closeness = np.array([closeness_centrality(travel_distances(s, lane_width)) for s in scenes])
    degree = degree_centrality(scenes, proximity, lane_width)
    return StyleEstimates(
        sle_l=np.abs(np.diff(closeness, axis=0)) / dt,
        sle_o=np.abs(np.diff(degree, axis=0)) / dt,
        kind=scenes[0].kind,
        ids=ids,
    )


def simulate_styles(
    behaviour: str | DriverBehaviour | float | dict[str, float],
    episodes: int = 2,
    seed: int = 0,
    scenario: str = "merge",
    policy_frequency: int = 5,
    duration: float = 20.0,
    config: dict[str, Any] | None = None,
) -> np.ndarray:
    """The paper's loop: simulate HVs of one ``behaviour``, then measure their (SLE_l, SLE_o).

    The AVs keep IDLE; the scene is sampled at ``policy_frequency``. Returns (k, 2) feature
    rows ``[SLE_l max, SLE_o max]``, one per HV and episode.
    """
    if scenario not in SCENARIO_IDS:
        raise ValueError(f"scenario={scenario!r} is unknown; choose one of {sorted(SCENARIO_IDS)}")
    env = gym.make(
        SCENARIO_IDS[scenario],
        config={
            "behaviour": behaviour,
            "policy_frequency": policy_frequency,
            "duration": duration,
            "terminate_on": "never",
            "safety": None,
            **(config or {}),
        },
    )
    multi_agent = multi_agent_env(env)
    idle = tuple([IDLE] * len(multi_agent.action_space))
    rows = []
    for episode in range(episodes):
        env.reset(seed=seed + episode)
        scenes = [multi_agent.scene()]
        truncated = False
        while not truncated:
            _, _, _, truncated, _ = env.step(idle)
            scenes.append(multi_agent.scene())
        rows.append(style_estimates(scenes, dt=1.0 / policy_frequency).features())
    env.close()
    return np.concatenate(rows)


@dataclass
class BehaviourClassifier:
    """Nearest preset in standardised (log) SLE space.

    Fit it on simulated drivers of known behaviour (:func:`simulate_styles`), then
    :meth:`predict` labels new drivers.
    """

    labels: list[str] = field(default_factory=list)
    centroids: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    scale: np.ndarray = field(default_factory=lambda: np.ones(2))

    @staticmethod
    def _transform(features: np.ndarray) -> np.ndarray:
        return np.log1p(np.asarray(features, dtype=float) * 1e3)

    def fit(self, samples: dict[str, np.ndarray]) -> BehaviourClassifier:
        """Learn one centroid per label from (k, 2) feature rows."""
        if len(samples) < 2:
            raise ValueError(f"samples has {len(samples)} labels; at least 2 are needed")
        transformed = {label: self._transform(rows) for label, rows in samples.items()}
        everything = np.concatenate(list(transformed.values()))
        self.scale = np.where(everything.std(axis=0) > 0, everything.std(axis=0), 1.0)
        self.labels = list(samples)
        self.centroids = np.array([rows.mean(axis=0) for rows in transformed.values()])
        return self

    def predict(self, features: np.ndarray | Iterable[Sequence[float]]) -> list[str]:
        """The nearest label of each (SLE_l max, SLE_o max) row."""
        if not self.labels:
            raise ValueError("the classifier is not fitted: call fit(samples) first")
        rows = self._transform(np.atleast_2d(np.asarray(features, dtype=float)))
        distances = np.linalg.norm(
            (rows[:, None, :] - self.centroids[None, :, :]) / self.scale, axis=2
        )
        return [self.labels[i] for i in distances.argmin(axis=1)]

    def accuracy(self, samples: dict[str, np.ndarray]) -> float:
        """Share of rows of ``samples`` labelled correctly."""
        hits = total = 0
        for label, rows in samples.items():
            predicted = self.predict(rows)
            hits += sum(p == label for p in predicted)
            total += len(predicted)
        return hits / total if total else float("nan")
