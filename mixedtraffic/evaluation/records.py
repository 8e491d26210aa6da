"""One recorded episode and its summary, paper §8: frames, steps, the episode record.

:func:`~mixedtraffic.evaluation.rollout.run_rollout` fills a :class:`Rollout` (the frames, one
:class:`StepRecord` per policy step, each vehicle's distance travelled);
:func:`episode_record` summarises it as the §8 :class:`EpisodeRecord` that
:func:`~mixedtraffic.evaluation.metrics.evaluate` aggregates; :meth:`Rollout.metrics` is a few of
the record's fields under short names, for a notebook cell.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from mixedtraffic.env.core import av_crashed
from mixedtraffic.safety.selection import Intervention
from mixedtraffic.scene import AV, HV, KIND_NAMES, MISSION, RoadLayout
from mixedtraffic.traffic.scenarios import AV_COLOUR, BEHAVIOUR_COLOURS, MISSION_COLOUR

__all__ = ["CLASS_COLOURS", "EpisodeRecord", "Frame", "Rollout", "StepRecord", "episode_record"]

CLASS_COLOURS: dict[str, tuple[int, int, int]] = {
    "av": AV_COLOUR,
    "mission": MISSION_COLOUR,
    **BEHAVIOUR_COLOURS,
    "other": (150, 150, 150),
}
"""Display colour per vehicle class: the env's own colours (graded and custom HVs in grey)."""


_KIND_OF_CLASS = {"av": AV, "mission": MISSION}  # every other class is an HV


# ---------------------------------------------------------------------- rollout


@dataclass(frozen=True, eq=False)
class Frame:
    """All vehicles at one simulation frame.

    :param time: simulation time [s]
    :param step: index of the policy decision being executed (0-based)
    :param position: (n, 2) positions [m]
    :param velocity: (n, 2) velocities [m/s]
    :param crashed: (n,) crashed so far
    :param speed: (n,) speeds along the heading [m/s]
    """

    time: float
    step: int
    position: np.ndarray
    velocity: np.ndarray
    crashed: np.ndarray
    speed: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class StepRecord:
    """One policy step: the decision at ``time`` and what came of it one step later.

    :param step: decision index (0-based)
    :param time: decision time [s]
    :param speeds: (N,) AV speeds at decision time [m/s]
    :param chosen: the policy's actions
    :param executed: the actions executed (differ where the mask intervened)
    :param interventions: the mask's replacements
    :param safety_scores: (N, 5) TTC per action at decision time [s] (inf = no conflict), or None
    :param no_safe_action: the agents (indices) the mask left with no safe action at decision
        time (Algorithm 3's fallback then picks the highest score); empty without a mask
    :param rewards: (N,) rewards earned in the step
    :param reward_terms: per AV, the decomposition of its reward
    :param mission: ``info["mission"]`` after the step
    :param crashed: ids of every vehicle crashed so far, in crash order
    :param new_crashes: ids that crashed during this step
    :param agents_crashed: (N,) ``info["agents_crashed"]`` after the step: which AVs have crashed
    """

    step: int
    time: float
    speeds: np.ndarray
    chosen: tuple[int, ...]
    executed: tuple[int, ...]
    interventions: tuple[Intervention, ...]
    safety_scores: np.ndarray | None
    rewards: tuple[float, ...]
    reward_terms: tuple[dict[str, float], ...]
    mission: dict[str, Any]
    crashed: tuple[str, ...]
    new_crashes: tuple[str, ...]
    no_safe_action: tuple[int, ...] = ()
    agents_crashed: tuple[bool, ...] = ()

    @property
    def av_crashed(self) -> bool:
        """Whether an AV has crashed by the end of this step
        (:func:`mixedtraffic.env.core.av_crashed`)."""
        return av_crashed({"agents_crashed": self.agents_crashed})


@dataclass(eq=False)
class Rollout:
    """A recorded episode. Vehicle arrays are indexed by slot, as in :class:`Scene`.

    :param scenario: "merge" or "exit"
    :param seed: the episode seed
    :param ids: vehicle ids per slot
    :param classes: vehicle class per slot ("av", "mission" or the HV's behaviour name)
    :param length: (n,) vehicle lengths [m]
    :param width: (n,) vehicle widths [m]
    :param agents: (N,) slots of the AVs
    :param road: lane geometry
    :param obstacles: (k, 4) static obstacles as x, y, length, width [m]
    :param policy_period: seconds between decisions [s]
    :param safety_threshold: TTC threshold of the mask that scored the actions [s], or None
    :param safety_horizon: its prediction horizon [s], or None
    :param distance: (n,) distance travelled by each vehicle [m]: the path length through its
        positions at the decision times (DT)
    """

    scenario: str
    seed: int
    ids: tuple[str, ...]
    classes: tuple[str, ...]
    length: np.ndarray
    width: np.ndarray
    agents: np.ndarray
    road: RoadLayout | None
    obstacles: np.ndarray
    policy_period: float
    safety_threshold: float | None = None
    safety_horizon: float | None = None
    frames: list[Frame] = field(default_factory=list)
    steps: list[StepRecord] = field(default_factory=list)
    distance: np.ndarray | None = None

    @property
    def agent_ids(self) -> tuple[str, ...]:
        """Ids of the AVs, in agent order."""
        return tuple(self.ids[int(slot)] for slot in self.agents)

    @property
    def colours(self) -> np.ndarray:
        """(n, 3) uint8 display colour per vehicle (:data:`CLASS_COLOURS`)."""
        return np.array(
            [CLASS_COLOURS.get(c, CLASS_COLOURS["other"]) for c in self.classes], np.uint8
        )

    @property
    def mission(self) -> dict[str, Any]:
        """The final mission record (status, step, time)."""
        return (
            self.steps[-1].mission
            if self.steps
            else {"status": "pending", "step": None, "time": None}
        )

    def term_series(self, agent: int) -> dict[str, np.ndarray]:
        """Every reward term of one AV over the episode, one (steps,) array per term."""
        names: list[str] = []
        for record in self.steps:
            if record.reward_terms:
                names += [n for n in record.reward_terms[agent] if n not in names]
        return {
            name: np.array(
                [
                    r.reward_terms[agent].get(name, np.nan) if r.reward_terms else np.nan
                    for r in self.steps
                ]
            )
            for name in names
        }

    def metrics(self) -> dict[str, Any]:
        """A few fields of :func:`episode_record` under short names: mission status and time [s],
        crash, AV crash, mean distance travelled [m], the AVs' mean return, interventions, steps."""
        record = episode_record(self)
        return {
            "seed": record.seed,
            "mission": record.mission,
            "mission_time_s": record.mission_time,
            "crash": record.crashed,
            "av_crash": record.av_crashed,
            "distance_m": record.distance["all"],
            "av_return": float(np.mean(record.returns)) if record.returns else math.nan,
            "interventions": record.interventions,
            "steps": record.steps,
        }


# ---------------------------------------------------------------------- episode record


@dataclass(frozen=True)
class EpisodeRecord:
    """One test episode.

    :param episode: index in the evaluation
    :param seed: the env seed
    :param steps: policy steps played
    :param duration: simulated time [s]
    :param crashed: a crash of any vehicle happened
    :param av_crashed: an AV was involved in a crash
    :param crash_time: time of the first crash [s] (None without one)
    :param mission: "accomplished", "failed" or "pending"
    :param mission_time: time the mission was decided [s]
    :param distance: mean distance travelled per vehicle [m], by class ("all", "av", "hv",
        "mission")
    :param mean_speed: mean speed over vehicles and steps [m/s], by class as ``distance``
    :param interventions: actions the safety mask replaced
    :param no_safe_action: decisions at which the mask left some AV with no safe action
    :param returns: each AV's undiscounted return
    :param discounted: each AV's discounted return (γ of :func:`run_episode`) of every reward term
        the env decomposes (``info["reward_terms"]``: ``"ego"``, ``"social"``, ``"svo"``, ...), by
        term name; with an SVO reward, the return at any φ is ``cos φ · ego + sin φ · social``
    """

    episode: int
    seed: int
    steps: int
    duration: float
    crashed: bool
    av_crashed: bool
    crash_time: float | None
    mission: str
    mission_time: float | None
    distance: dict[str, float]
    mean_speed: dict[str, float]
    interventions: int
    no_safe_action: int = 0
    returns: tuple[float, ...] = field(default=())
    discounted: dict[str, tuple[float, ...]] = field(default_factory=dict)

    @property
    def mission_failed(self) -> bool:
        """MF counts every episode whose mission was not accomplished."""
        return self.mission != "accomplished"

    def row(self) -> dict[str, Any]:
        """A flat dict (one table row)."""
        row = asdict(self)
        for key in ("distance", "mean_speed"):
            row.update({f"{key}_{k}": v for k, v in row.pop(key).items()})
        row["returns"] = list(self.returns)
        for name, values in row.pop("discounted").items():  # the AVs' mean, one column per term
            row[f"discounted_{name}"] = float(np.mean(values))
        row["mean_return"] = float(np.mean(self.returns)) if self.returns else math.nan
        return row


def _by_class(values: np.ndarray, kinds: np.ndarray) -> dict[str, float]:
    out = {"all": float(values.mean()) if values.size else math.nan}
    for code, name in enumerate(KIND_NAMES):
        chosen = values[kinds == code]
        out[name] = float(chosen.mean()) if chosen.size else math.nan
    return out


def episode_record(rollout: Rollout, episode: int = 0, gamma: float = 0.95) -> EpisodeRecord:
    """The §8 record of one recorded episode.

    :param rollout: a :func:`run_rollout` record
    :param episode: its index in the evaluation
    :param gamma: discount factor of :attr:`EpisodeRecord.discounted`
    """
    kinds = np.array([_KIND_OF_CLASS.get(c, HV) for c in rollout.classes])
    decisions = _decision_frames(rollout)
    steps = len(rollout.steps)
    speed_sum = (
        np.sum([f.speed for f in decisions[1:]], axis=0) if steps else np.zeros(len(rollout.ids))
    )
    returns = np.zeros(len(rollout.agents))
    discounted: dict[str, np.ndarray] = {}
    crash_step: int | None = None
    for k, record in enumerate(rollout.steps):
        returns += np.asarray(record.rewards)
        weight = gamma**k
        for agent, terms in enumerate(record.reward_terms):
            for name, value in terms.items():
                discounted.setdefault(name, np.zeros(returns.size))[agent] += weight * value
        if crash_step is None and record.crashed:
            crash_step = k + 1
    crashed_ids = rollout.steps[-1].crashed if steps else ()
    mission = rollout.mission
    distance = rollout.distance if rollout.distance is not None else np.zeros(len(rollout.ids))
    return EpisodeRecord(
        episode=episode,
        seed=rollout.seed,
        steps=steps,
        duration=steps * rollout.policy_period,
        crashed=bool(crashed_ids),
        av_crashed=bool(steps) and rollout.steps[-1].av_crashed,
        crash_time=None if crash_step is None else crash_step * rollout.policy_period,
        mission=str(mission["status"]),
        mission_time=mission["time"],
        distance=_by_class(distance, kinds),
        mean_speed=_by_class(speed_sum / max(steps, 1), kinds),
        interventions=sum(len(record.interventions) for record in rollout.steps),
        no_safe_action=sum(bool(record.no_safe_action) for record in rollout.steps),
        returns=tuple(float(r) for r in returns),
        discounted={name: tuple(float(v) for v in values) for name, values in discounted.items()},
    )


def _decision_frames(rollout: Rollout) -> list[Any]:
    """The frame at each decision time: the first frame of each step (the substeps follow it)."""
    first_of_step: dict[int, Any] = {}
    for frame in rollout.frames:
        first_of_step.setdefault(frame.step, frame)
    return [first_of_step[k] for k in sorted(first_of_step)]
