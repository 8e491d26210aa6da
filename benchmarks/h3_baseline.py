"""One of the paper's H3 baselines at the full method's budget, as the comparison study's job.

The job is the one `mixedtraffic sweep comparison --budget paper` builds, with 10,000 training
episodes, 300 test episodes per HV behaviour (seeds 100000-100299, as the full method's tests),
one training seed and a checkpoint every 500 episodes (so an interrupted job resumes near where
it stopped). A finished job is not run again.

Run::

    python benchmarks/h3_baseline.py runs/comparison-paper conv2d_dqn_s0
    python benchmarks/h3_baseline.py runs/comparison-paper conv3d_dqn_no_mask_s0
    python benchmarks/h3_baseline.py runs/comparison-paper conv3d_a2c_s0
    python benchmarks/h3_baseline.py runs/smoke conv2d_dqn_s0 --smoke     # seconds
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mixedtraffic.experiments import comparison
from mixedtraffic.experiments.studies import study_budget
from mixedtraffic.experiments.sweep import execute_job, load_result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("out", type=Path, help="study folder (jobs/<name>/ is written there)")
    parser.add_argument("job", help="conv2d_dqn_s0, conv3d_dqn_no_mask_s0 or conv3d_a2c_s0")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--smoke", action="store_true", help="the comparison study's smoke budget")
    args = parser.parse_args()
    budget = study_budget("comparison", "smoke" if args.smoke else "paper")
    if not args.smoke:
        budget = budget.scaled(train_episodes=10_000, test_episodes=300, seeds=(args.seed,))
    assert isinstance(budget, comparison.ComparisonBudget)
    found = [job for job in comparison.jobs(budget) if job.name == args.job]
    if not found:
        raise SystemExit(
            f"job {args.job!r} is unknown; choose one of "
            f"{[j.name for j in comparison.jobs(budget)]}"
        )
    job = found[0]
    job.kwargs["training"]["checkpoint_every"] = 2 if args.smoke else 500
    if load_result(args.out, job.name) is None:
        execute_job(job, str(args.out))
    print(f"{job.name}: done, results in {args.out / 'jobs' / job.name}")


if __name__ == "__main__":
    main()
