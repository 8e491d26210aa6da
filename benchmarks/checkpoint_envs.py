"""Benchmark: the shipped checkpoints on the env they were trained on and on today's default.

The shipped checkpoints were trained before the waiting mission driver, the HVs' gap check, the
mask's dead-end rule and the room it asks of a lane change existed; that env is today's with
``TRAINED_ON`` (but for the mask's ranking of overlaps, which has no switch: it changes only what
an AV with no safe action does). Each checkpoint is
tested on both, mask on, on the same seeded episodes (``--seed``, ``--seed + 1``, ...), and the
script prints C % and MF % with 95 % Wilson intervals. Run::

    python benchmarks/checkpoint_envs.py                       # 100 aggressive episodes each
    python benchmarks/checkpoint_envs.py --episodes 300 --behaviour moderate
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mixedtraffic import checkpoints
from mixedtraffic.evaluation.metrics import evaluate

TRAINED_ON: dict[str, Any] = {
    "mission_lane_end": "force",
    "hv_gap_check": False,
    "safety": {"threshold": 1.5, "horizon": 3.0, "look_ahead": 0.0, "lane_change_headway": 0.0},
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=100_000, help="seed of the first test episode")
    parser.add_argument("--behaviour", default="aggressive")
    args = parser.parse_args(argv)
    print(f"{'checkpoint':16} {'env':10} {'C %':>20} {'MF %':>20}")
    for name in checkpoints.list_pretrained():
        model = checkpoints.pretrained(name)
        for env_name, overrides in (("trained on", TRAINED_ON), ("default", {})):
            config = {"behaviour": args.behaviour, **overrides}
            report = evaluate(
                model, f"mixedtraffic/{name.split('-')[0]}-v0", config, args.episodes, args.seed
            )
            print(
                f"{name:16} {env_name:10} {str(report.crash):>20} "
                f"{str(report.mission_failure):>20}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
