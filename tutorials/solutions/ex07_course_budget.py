"""Notebook 07, exercise 1: how many env steps does the course adaptation study take, and how long
is that on your machine?

``study_budget("adaptation", "course")`` trains one agent per (scenario, behaviour) pair and seed
(8 pairs × 1 seed) for 250 episodes of 15 s, then tests each in the 8 pairs for 25 episodes. The
policy decides once per second (``policy_frequency`` = 1 Hz), so an episode is at most 15 env steps
(fewer when an AV crash ends it):

    training: 8 jobs × 250 episodes × 15 steps           = 30,000 env steps
    testing:  8 jobs × 8 test pairs × 25 episodes × 15   = 24,000 env steps
    total                                                ≤ 54,000 env steps

The time is steps / speed. ``main`` measures the training speed the way notebook 05's progress
bar shows it (env steps per second over a short run at the course's traffic size) and counts the
test steps at the same speed, an upper bound: test steps skip the gradient steps. At the
throughput of environment.md (214 env steps/s, kinematics MLP, one process) it is about 4
minutes; ``results/README.md`` records 26 minutes for the committed course run, on a 2-core
machine shared by two to four jobs.
"""

from __future__ import annotations

import tempfile
import time
from typing import Any

from mixedtraffic.env import MixedTrafficEnv
from mixedtraffic.experiments import adaptation, study_budget
from mixedtraffic.learning.training_config import TrainingConfig
from mixedtraffic.learning.training_run import run_training


def study_env_steps(budget: Any) -> dict[str, int]:
    """Upper bounds on the env steps of the adaptation study at ``budget``: train, test, total."""
    jobs = adaptation.jobs(budget)
    steps_per_episode = round(
        budget.duration * MixedTrafficEnv.default_config()["policy_frequency"]
    )
    train = len(jobs) * budget.train_episodes * steps_per_episode
    test = (
        sum(len(job.kwargs["situations"]) for job in jobs)
        * budget.test_episodes
        * steps_per_episode
    )
    return {"train": train, "test": test, "total": train + test}


def measure_training_speed(
    episodes: int = 20, humans: int = 12, duration: float = 15.0, dqn: dict[str, Any] | None = None
) -> float:
    """Env steps per second of a short training run (kinematics MLP, as the course budget)."""
    config = TrainingConfig(
        humans=humans, duration=duration, episodes=episodes, checkpoint_every=episodes,
        rotation_steps=300, dqn=dqn if dqn is not None else {"prefill_episodes": 2},
    )  # fmt: skip
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        steps = run_training(config, out, progress=False).model.num_timesteps
        elapsed = time.perf_counter() - start
    return steps / elapsed


def study_hours(steps: int, steps_per_second: float) -> float:
    return steps / steps_per_second / 3600


def main() -> None:
    budget = study_budget("adaptation", "course")
    print(budget)
    steps = study_env_steps(budget)
    print(
        f"env steps: {steps['train']:,} training + {steps['test']:,} testing = {steps['total']:,} "
        "(at most)"
    )
    speed = measure_training_speed()
    hours = study_hours(steps["total"], speed)
    print(f"measured training speed here: {speed:.0f} env steps/s → about {60 * hours:.0f} min "
          f"for the whole study in one process")


if __name__ == "__main__":
    main()
