"""Notebook 00, exercise 3: which vehicles crashed, and in what order?

Read ``info["agents_crashed"]`` and ``info["crashed"]`` after an episode. After every step:

- ``info["agents_crashed"]`` holds one bool per AV, in agent order (av_0, av_1, ...);
- ``info["crashed"]`` holds the ids of every vehicle crashed so far, AVs and HVs, sorted by the
  step of their crash (ties by id), so it is already the crash order.

The scripted policies behind the mask hardly ever crash, so this drives random AVs without the
mask among aggressive humans. An episode ends at the first AV crash by default
(``terminate_on="av_crash"``): with seed 1 it ends at step 2, in which av_0, av_1, hv_1 and hv_3
all crashed (``agents_crashed = (True, True, False, False)``). With ``{"terminate_on": "never"}``
the episode runs its 20 steps and the crashes chain: seed 0 gives av_1 and hv_3 at step 2, av_2
and hv_5 at step 3, av_3 and hv_6 at step 6, hv_8 at step 8, av_0 and hv_2 at step 20.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.env import multi_agent_env
from mixedtraffic.viz.human_driving import RandomPolicy


@dataclass(frozen=True)
class CrashLog:
    """The crash information of one episode.

    :param agent_ids: the AVs' ids, in agent order
    :param agents_crashed: the last ``info["agents_crashed"]``: one bool per AV
    :param crashed: the last ``info["crashed"]``: every crashed vehicle, in crash order
    :param crash_step: the policy step (1-based) after which each vehicle was first listed
    :param steps: policy steps played
    """

    agent_ids: tuple[str, ...]
    agents_crashed: tuple[bool, ...]
    crashed: tuple[str, ...]
    crash_step: dict[str, int]
    steps: int


def crash_log(seed: int, config: dict[str, Any] | None = None, policy: Any = None) -> CrashLog:
    """Play one merge episode (random AVs, no mask, aggressive HVs by default) and read its
    crashes."""
    env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive", **(config or {})})
    policy = policy if policy is not None else RandomPolicy(seed)
    try:
        _, info = env.reset(seed=seed)
        scene = multi_agent_env(env).scene()
        agent_ids = tuple(scene.ids[int(slot)] for slot in scene.agents)
        crash_step: dict[str, int] = {}
        step, done = 0, False
        while not done:
            _, _, terminated, truncated, info = env.step(policy(multi_agent_env(env).scene()))
            step += 1
            for vid in info["crashed"]:
                crash_step.setdefault(vid, step)
            done = bool(terminated or truncated)
    finally:
        env.close()
    return CrashLog(
        agent_ids, tuple(info["agents_crashed"]), tuple(info["crashed"]), crash_step, step
    )


def describe(log: CrashLog) -> list[str]:
    """One line per step with a crash: the vehicles listed for the first time after it."""
    by_step: dict[int, list[str]] = {}
    for vid in log.crashed:
        by_step.setdefault(log.crash_step[vid], []).append(vid)
    return [f"step {step:2d}: {', '.join(vids)}" for step, vids in sorted(by_step.items())]


def main() -> None:
    for seed, config in ((0, {}), (1, {}), (0, {"terminate_on": "never"})):
        log = crash_log(seed, config)
        crashed_avs = [av for av, c in zip(log.agent_ids, log.agents_crashed, strict=True) if c]
        print(
            f"seed {seed} {config or '(defaults)'}: {log.steps} steps, AVs crashed: {crashed_avs}"
        )
        print(f"  info['crashed'] = {log.crashed}")
        for line in describe(log):
            print("  " + line)


if __name__ == "__main__":
    main()
