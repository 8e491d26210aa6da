"""Train and test jobs shared by the studies of paper §9, and the budgets they run under.

A study (:mod:`~mixedtraffic.experiments.sensitivity`, ``adaptation``, ``transfer``,
``comparison``) is a list of :class:`~mixedtraffic.experiments.sweep.Job` whose function is
:func:`train_and_test`: train one policy with
:func:`~mixedtraffic.learning.training_run.run_training`
into ``<job folder>/train``, then test its final checkpoint in each of a list of *situations*
(a scenario, an HV behaviour, ...) with :func:`~mixedtraffic.evaluation.metrics.evaluate`, and
return the
paper §8 aggregates of every situation::

    C (%), MF (%), DT (m) with 95% CIs,  A_error (%) = 2/3 C + 1/3 · 100 (1 - DT / DT_max)

A job can first *pre-train* on a source task and then continue on its target (transfer
learning): the source's resumable checkpoint becomes the target run's starting point.

Test episodes use seeds ``TEST_SEED, TEST_SEED + 1, ...``, never the training seeds.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from mixedtraffic.experiments.sweep import Job

__all__ = [
    "TEST_SEED",
    "Budget",
    "learning_curve",
    "save_figure",
    "situation_config",
    "test_policy",
    "train_and_test",
    "training_job",
    "write_csv",
]

TEST_SEED = 100_000  # seed of the first test episode
JOB_FN = "mixedtraffic.experiments.runs:train_and_test"


@dataclass(frozen=True)
class Budget:
    """How much compute one study spends (common part; studies add their own fields).

    :param train_episodes: episodes per training run
    :param test_episodes: test episodes per (policy, situation)
    :param duration: episode length [s]
    :param humans: HVs per episode (the mission HV included)
    :param seeds: training seeds (one run per seed)
    :param rotation_steps: env steps between learner rotations (paper §6)
    :param observation: "kinematics" (MLP, fast) or "velocity_map" (Conv3D, paper §4)
    :param dqn: SafeDQN overrides (``prefill_episodes``, ``buffer_size``, ``batch_size``, ...)
    """

    train_episodes: int
    test_episodes: int
    duration: float = 20.0  # [s]
    humans: int = 18
    seeds: tuple[int, ...] = (0,)
    rotation_steps: int = 1_000  # [env steps]
    observation: str = "kinematics"
    dqn: Mapping[str, Any] = field(default_factory=dict)

    def training(self, **values: Any) -> dict[str, Any]:
        """A :class:`~mixedtraffic.learning.training_run.TrainingConfig` (as JSON) at this
        budget."""
        from mixedtraffic.learning.training_run import TrainingConfig

        base: dict[str, Any] = {
            "episodes": self.train_episodes,
            "duration": self.duration,
            "humans": self.humans,
            "rotation_steps": self.rotation_steps,
            "observation": self.observation,
            "checkpoint_every": max(1, self.train_episodes // 4),
            "validation_episodes": 0,  # a sweep tests its final policies on its own situations
            "dqn": dict(self.dqn),
        }
        base.update(values)
        return TrainingConfig(**base).to_json()

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["dqn"] = dict(self.dqn)
        return data

    def scaled(self, **changes: Any) -> Budget:
        """A copy with some fields changed (e.g. a cheaper variant)."""
        return replace(self, **changes)


def training_job(
    name: str,
    training: dict[str, Any],
    situations: Sequence[dict[str, Any]],
    test_episodes: int,
    source: dict[str, Any] | None = None,
) -> Job:
    """A :func:`train_and_test` job.

    :param name: unique job name
    :param training: TrainingConfig as JSON
    :param situations: test situations, each ``{"name": ..., **TrainingConfig overrides}``
    :param test_episodes: test episodes per situation
    :param source: a TrainingConfig (as JSON) to pre-train on first (transfer), or None
    """
    return Job(
        name,
        JOB_FN,
        {"training": training, "situations": list(situations), "test_episodes": test_episodes,
         "source": source},
    )  # fmt: skip


def situation_config(training: dict[str, Any], situation: Mapping[str, Any]) -> Any:
    """The TrainingConfig of a test situation: the training's, with the situation's overrides."""
    from mixedtraffic.learning.training_run import TrainingConfig

    values = {**training, **{k: v for k, v in situation.items() if k != "name"}}
    return TrainingConfig.from_json(values)


def _train_or_resume(config: Any, folder: Path) -> Any:
    """A job's training run: resumed from its checkpoint if an interrupted sweep left one, else
    started (without the warning a user's ``--resume`` gets when there is nothing to resume)."""
    from mixedtraffic.learning.training_run import run_training

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="resume: no checkpoint", category=UserWarning)
        return run_training(config, folder, resume=True, progress=False)


def test_policy(
    policy: Any,
    training: dict[str, Any],
    situation: Mapping[str, Any],
    episodes: int,
    safe: bool | None = None,
) -> dict[str, Any]:
    """Test ``policy`` in one situation; the §8 aggregates (value, low, high) and A_error.

    :param policy: a checkpoint path or anything :func:`mixedtraffic.policies.as_policy` takes
    :param training: the policy's TrainingConfig (as JSON): the situation's defaults
    :param situation: ``{"name": ..., **overrides}`` (scenario, behaviour, ...)
    :param episodes: test episodes
    :param safe: apply the env's mask (None: the policy type's default)
    """
    from mixedtraffic.evaluation.metrics import adaptation_error, evaluate, max_distance

    if isinstance(policy, str | os.PathLike):
        from mixedtraffic.learning.checkpoint_io import load_policy

        policy, _ = load_policy(policy)
    config = situation_config(training, situation)
    env_config = config.env_config()
    report = evaluate(policy, config.env_id, env_config, episodes, TEST_SEED, safe=safe)
    dt_max = max_distance({"duration": config.duration})
    summary = report.summary()
    summary.update(
        {
            "situation": situation.get("name", ""),
            "DT_max": dt_max,
            "A_error": adaptation_error(report, dt_max),
        }
    )
    return summary


def learning_curve(
    run_folder: str | Path, skip_episodes: int = 0, skip_steps: int = 0
) -> dict[str, list[float]]:
    """A training run's curve from its ``episodes.csv``.

    :param run_folder: the run folder of :func:`run_training`
    :param skip_episodes: episode count to subtract (a pre-training phase)
    :param skip_steps: env steps to subtract
    :return: ``{"episode", "timesteps", "return", "crashed", "mission_accomplished"}`` lists
    """
    path = Path(run_folder) / "episodes.csv"
    curve: dict[str, list[float]] = {
        k: [] for k in ("episode", "timesteps", "return", "crashed", "mission_accomplished")
    }
    if not path.exists():
        return curve
    with path.open() as handle:
        for row in csv.DictReader(handle):
            curve["episode"].append(float(row["episode"]) - skip_episodes)
            curve["timesteps"].append(float(row["timesteps"]) - skip_steps)
            curve["return"].append(float(row["return"]))
            curve["crashed"].append(float(row["crashed"]))
            curve["mission_accomplished"].append(float(row["mission"] == "accomplished"))
    return curve


def train_and_test(
    training: dict[str, Any],
    situations: list[dict[str, Any]],
    test_episodes: int,
    out: str,
    source: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Job function: (pre-train on ``source``,) train ``training``, test in every situation.

    With a ``source``, the target run starts from the source's final weights, replay buffer and
    ε schedule, and trains ``training["episodes"]`` more episodes.

    :return: ``{"training", "tests": {situation name: summary}, "curve", "source_episodes"}``
    """
    from mixedtraffic.learning.training_run import TrainingConfig

    folder = Path(out)
    target = dict(training)
    skip_episodes = skip_steps = 0
    if source is not None:
        source_trainer = _train_or_resume(TrainingConfig.from_json(source), folder / "source")
        skip_episodes = source_trainer.model.completed_episodes
        skip_steps = source_trainer.model.num_timesteps
        start = folder / "train" / "checkpoint"
        if not start.exists():
            shutil.copytree(folder / "source" / "checkpoint", start)
        target["episodes"] = int(training["episodes"]) + skip_episodes
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="resuming")  # the source's settings differ
        _train_or_resume(TrainingConfig.from_json(target), folder / "train")
    tests = {
        s["name"]: test_policy(str(folder / "train" / "final"), training, s, test_episodes)
        for s in situations
    }
    curve = learning_curve(folder / "train", skip_episodes, skip_steps)
    (folder / "tests.json").write_text(json.dumps(tests, indent=2))
    _drop_replay_buffers(folder)
    return {"training": training, "tests": tests, "curve": curve, "source_episodes": skip_episodes}


def _drop_replay_buffers(folder: Path) -> None:
    """Delete the replay buffers of a finished job's resumable checkpoints (1.7 GB each with the
    paper's 8,000 VelocityMap transitions): a finished job is never resumed, and a study of dozens
    of jobs would otherwise fill the disk. The networks, logs and final policy stay."""
    from mixedtraffic.learning.checkpoint_io import REPLAY

    for phase in ("source", "train"):
        (folder / phase / "checkpoint" / REPLAY).unlink(missing_ok=True)


def save_figure(fig: Any, folder: Path, name: str) -> str:
    """Save ``fig`` as ``folder / name`` (the reports' size: 80 dpi, tight) and return ``name``."""
    fig.savefig(folder / name, dpi=80, bbox_inches="tight")
    return name


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write ``rows`` (dicts with the same keys) as CSV."""
    if not rows:
        return
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
