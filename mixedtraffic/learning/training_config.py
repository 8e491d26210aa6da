"""The configuration of a training run (paper §6), written to every checkpoint's JSON card.

:class:`TrainingConfig` holds everything a run depends on: scenario, HV behaviour, SVO angle φ,
safety threshold, observation, extractor, budget, seed, rotation and SafeDQN hyper-parameters.
It imports neither torch nor stable-baselines3, so the command line stays quick to start.
"""

from __future__ import annotations

import inspect
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from mixedtraffic.gym_ids import SCENARIO_IDS
from mixedtraffic.rewards.svo import SVOReward, check_degrees, social_sum

__all__ = ["PRESETS", "SMOKE", "VALIDATION_BEHAVIOURS", "VALIDATION_SEED", "TrainingConfig"]

PRESETS: dict[str, dict[str, Any]] = {
    # chosen by `benchmarks/ablation.py` (environment.md, "Choosing the learner's defaults"): no
    # change of the paper's hyper-parameters showed the social-egoistic gap better; with the
    # checkpoint chosen on validation (best/) the paper's table did, on 5 of 5 seeds
    "default": {},
    # SafeDQN's own defaults are the paper's table (PAPER_HYPERPARAMETERS): Huber loss, rewards
    # as paid, unsafe pairs in the FIFO buffer of 8,000, a hard target copy every 300 env steps
    "paper": {},
    # the squared error, so that Q estimates the mean of the bimodal target, with the rewards
    # scaled so that a credited mission step (about 141) is about 1.4: the lowest social MF of
    # the ablation, but its egoistic arm learns little and lets most humans in too
    "mean": {"loss": "mse", "reward_scale": 0.01},
}
"""SafeDQN overrides by preset name (``TrainingConfig.preset``, ``mixedtraffic train --preset``);
the run's own ``dqn`` overrides come on top."""

VALIDATION_SEED = 300_000
"""The first validation seed (the test seeds of the benchmarks and of ``evaluate`` start at
100000)."""

VALIDATION_BEHAVIOURS = ("aggressive", "moderate", "conservative")

SMOKE: dict[str, Any] = {  # the --smoke budget: seconds, for tests
    "episodes": 4,
    "steps": None,
    "duration": 4.0,
    "humans": 6,
    "checkpoint_every": 2,
    "validation_episodes": 1,
    "dqn": {"prefill_episodes": 1, "buffer_size": 200, "batch_size": 8},
}


@dataclass
class TrainingConfig:
    """Everything a training run depends on (stored in each checkpoint's card).

    :param scenario: "merge" or "exit"
    :param behaviour: HV behaviour ("aggressive", "moderate", "conservative", "mixed")
    :param phi_degrees: SVO angle φ [°] in [0, 90]; 0 is egoistic
    :param safety_threshold: TTC threshold safe_th [s]; 0 turns the mask off
    :param observation: "kinematics" or "velocity_map"
    :param observation_params: parameters of the observation model
    :param extractor: "auto", "mlp", "conv3d" or "conv2d"
    :param extractor_params: keyword arguments of the extractor (e.g. ``{"channels": [16, 32]}``
        for the convolutions' output channels)
    :param agents: number of AVs N
    :param humans: number of HVs M (the mission HV included)
    :param duration: episode length [s]
    :param episodes: budget in episodes (or None with ``steps``)
    :param steps: budget in env steps (or None with ``episodes``)
    :param seed: seed of the learner and the env
    :param rotation_steps: env steps between syncs w⁻ ← w⁺ and learner rotations
    :param train_freq: env steps between gradient steps (SB3's ``train_freq``; the paper does not
        fix it; 2, the cheapest setting that learned as well as 1 in a comparison over seeds,
        see environment.md, "CPU defaults")
    :param share_experience: store the partners' transitions too
    :param checkpoint_every: episodes between checkpoints
    :param keep_snapshots: also keep each periodic checkpoint's policy (network and card, no
        replay buffer) in ``<out>/snapshots/episode-NNNNN``, to choose a checkpoint on
        validation episodes afterwards; it does not change what is learned
    :param validation_episodes: episodes per behaviour of the validation run at every checkpoint
        and at the end (0: no validation); the policy with the lowest validation score (mean
        over the behaviours of MF + C, in %) is kept in ``<out>/best``, as SB3's
        ``EvalCallback`` keeps its best model
    :param validation_seed: seed of the first validation episode; the test seeds of the
        benchmarks and of ``mixedtraffic evaluate`` (100000 on) are disjoint from the default
    :param validation_behaviours: the HV behaviours validated on (each ``validation_episodes``);
        the default covers every behaviour the tests use
    :param preset: the SafeDQN hyper-parameters the run starts from (:data:`PRESETS`): "default"
        (chosen by measurement; today the paper's table), "paper" (the paper's table, kept under
        its name whatever the default becomes) or "mean" (squared error, scaled rewards)
    :param dqn: SafeDQN keyword overrides (on top of the preset) (e.g. ``prefill_episodes``,
        ``unsafe_reward``)
    :param social: keyword arguments of :func:`mixedtraffic.rewards.social_sum`, the social sum
        of the reward (empty: the default social sum)
    """

    scenario: str = "merge"
    behaviour: str = "mixed"
    phi_degrees: float = 45.0  # [°]
    safety_threshold: float = 1.5  # [s]
    observation: str = "kinematics"
    observation_params: dict[str, Any] = field(default_factory=dict)
    extractor: str = "auto"
    extractor_params: dict[str, Any] = field(default_factory=dict)
    agents: int = 4
    humans: int = 18
    duration: float = 20.0  # [s]
    episodes: int | None = 10_000
    steps: int | None = None
    seed: int = 0
    rotation_steps: int = 1_000  # [env steps]
    # [env steps]; chosen by `benchmarks/learning.py cpu-defaults` (environment.md)
    train_freq: int = 2
    share_experience: bool = False
    checkpoint_every: int = 500  # [episodes]
    keep_snapshots: bool = False
    validation_episodes: int = 50
    validation_seed: int = VALIDATION_SEED
    validation_behaviours: list[str] = field(default_factory=lambda: list(VALIDATION_BEHAVIOURS))
    preset: str = "default"
    dqn: dict[str, Any] = field(default_factory=dict)
    social: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIO_IDS:
            raise ValueError(
                f"scenario={self.scenario!r} is unknown; choose one of {sorted(SCENARIO_IDS)}"
            )
        if (self.episodes is None) == (self.steps is None):
            raise ValueError(
                f"give exactly one budget: episodes={self.episodes!r}, steps={self.steps!r}"
            )
        for name in ("episodes", "steps", "checkpoint_every", "rotation_steps", "train_freq"):
            value = getattr(self, name)
            optional = name in ("episodes", "steps")  # the budget not given is None
            if (value is not None or not optional) and (
                isinstance(value, bool) or not isinstance(value, int) or value < 1
            ):
                raise ValueError(f"{name}={value!r} must be a positive integer")
        for name in ("validation_episodes", "validation_seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name}={value!r} must be an integer >= 0")
        # the names are checked against the presets when a run starts (`run_training`): the
        # behaviours module loads highway-env, which `mixedtraffic --help` must not
        behaviours = (
            list(self.validation_behaviours)
            if isinstance(self.validation_behaviours, list | tuple)
            else None
        )
        if not behaviours or not all(isinstance(b, str) for b in behaviours):
            raise ValueError(
                f"validation_behaviours={self.validation_behaviours!r} must be a non-empty list of "
                f"behaviour names (e.g. {list(VALIDATION_BEHAVIOURS)})"
            )
        self.validation_behaviours = behaviours
        if self.preset not in PRESETS:
            raise ValueError(f"preset={self.preset!r} is unknown; choose one of {list(PRESETS)}")
        if not isinstance(self.keep_snapshots, bool):
            raise ValueError(f"keep_snapshots={self.keep_snapshots!r} must be True or False")
        check_degrees(self.phi_degrees, "phi_degrees")
        if not self.safety_threshold >= 0:
            raise ValueError(f"safety_threshold={self.safety_threshold!r} must be >= 0 [s]")
        if self.observation not in ("kinematics", "velocity_map"):
            raise ValueError(
                f"observation={self.observation!r} is unknown; choose 'kinematics' or "
                "'velocity_map'"
            )
        if not isinstance(self.extractor_params, dict):
            raise ValueError(f"extractor_params={self.extractor_params!r} must be a dict")
        allowed = set(inspect.signature(social_sum).parameters)
        unknown = sorted(set(self.social) - allowed)
        if unknown:
            raise ValueError(f"social has unknown keys {unknown}; allowed: {sorted(allowed)}")
        social_sum(**self.social)  # checks the values

    @property
    def env_id(self) -> str:
        return SCENARIO_IDS[self.scenario]

    def env_config(self) -> dict[str, Any]:
        """The env config overrides of this run."""
        return {
            "controlled_vehicles": self.agents,
            "humans_count": self.humans,
            "behaviour": self.behaviour,
            "duration": self.duration,
            "observation": {"type": self.observation, **self.observation_params},
            "reward": SVOReward.from_degrees(self.phi_degrees, social=social_sum(**self.social)),
            "safety": {"threshold": self.safety_threshold} if self.safety_threshold > 0 else None,
        }

    def agent_kwargs(self) -> dict[str, Any]:
        """SafeDQN arguments of this run."""
        return {
            "extractor": self.extractor,
            "extractor_kwargs": dict(self.extractor_params),
            "safety": self.safety_threshold > 0,
            "train_freq": self.train_freq,
            **PRESETS[self.preset],
            **self.dqn,
        }

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> TrainingConfig:
        known = {f.name for f in fields(cls)}
        values = {k: v for k, v in data.items() if k in known}
        values.setdefault("train_freq", 1)  # cards written before the field trained at 1
        values.setdefault("preset", "paper")  # ... and before presets with the paper's table
        return cls(**values)
