"""Notebook 06, exercise 2: find the first mask intervention, then read the TTC that caused it.

A recording (``record_rollout``) logs each intervention to ``events`` as a WARN line
``mask: av_2 SLOWER (TTC 1.37 s) → IDLE (TTC 19.76 s)``, and every AV's safety scores as the
time series ``safety/<av>/<ACTION>`` [s] beside ``safety/<av>/threshold``, one row per decision.
The mask replaces an action when its score is below the threshold (paper §7, Algorithm 3):

    unsafe(a)  ⇔  TTC(a) < threshold

so at the time of the first intervention, the intervened action's series lies below the
threshold's. Both are read back from the file with ``rerun.chunk.RrdReader``.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

import mixedtraffic  # noqa: F401  (registers the gymnasium ids)
from mixedtraffic.actions import ACTIONS
from mixedtraffic.policies import Yielding
from mixedtraffic.safety import SafetyMask
from mixedtraffic.viz.rerun import event_log, record_rollout

AV_SPEEDS = (10.0, 15.0, 20.0, 25.0, 30.0)  # [m/s] the env's av_target_speeds, as in the notebook
_TTC = r"(-?[\d.]+|inf)"  # a predicted overlap scores below 0
_MASK_LINE = re.compile(rf"mask: (\S+) (\w+) \(TTC {_TTC} s\) → (\w+) \(TTC {_TTC} s\)")


@dataclass(frozen=True)
class LoggedIntervention:
    """One ``mask:`` line of the event log.

    :param time: simulation time of the decision [s]
    :param av: the AV's id, such as "av_0"
    :param original: the unsafe meta-action the policy chose
    :param original_ttc: its TTC as logged (two decimals) [s]
    :param replacement: the meta-action executed instead
    """

    time: float
    av: str
    original: str
    original_ttc: float
    replacement: str


def record_yielding(
    path: str | Path, seed: int = 0, config: dict[str, Any] | None = None, threshold: float = 1.5
) -> Any:
    """Record yielding AVs in the aggressive merge, with the mask on; returns the rollout."""
    env = gym.make("mixedtraffic/merge-v0", config={"behaviour": "aggressive", **(config or {})})
    mask = SafetyMask(threshold=threshold, target_speeds=AV_SPEEDS)
    try:
        return record_rollout(
            env, Yielding(), path, seed=seed, mask=mask, substeps=False,
            recording_id=f"merge-yielding-seed{seed}",
        )  # fmt: skip
    finally:
        env.close()


def first_intervention(path: str | Path) -> LoggedIntervention | None:
    """The earliest ``mask:`` line of the recording's event log, or None if the mask never acted."""
    for time, level, text in event_log(path):
        match = _MASK_LINE.fullmatch(text)
        if level == "WARN" and match:
            av, original, ttc, replacement, _ = match.groups()
            return LoggedIntervention(time, av, original, float(ttc), replacement)
    return None


def safety_scores_at(path: str | Path, av: str, time: float) -> dict[str, float]:
    """The ``safety/<av>/*`` series at one time [s]: each action's TTC and the threshold [s]."""
    from rerun.chunk import RrdReader

    prefix = f"/safety/{av}/"
    values: dict[str, float] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        if not chunk.entity_path.startswith(prefix):
            continue
        table = chunk.to_record_batch().to_pydict()
        for stamp, scalar in zip(table["time"], table["Scalars:scalars"], strict=True):
            seconds = stamp.total_seconds() if hasattr(stamp, "total_seconds") else stamp / 1e9
            if abs(seconds - time) < 1e-6:
                values[chunk.entity_path.removeprefix(prefix)] = float(scalar[0])
    if "threshold" not in values:
        raise ValueError(f"path={str(path)!r} has no safety/{av} scores at time={time!r} s")
    return values


def actions_below_threshold(path: str | Path, av: str, time: float) -> list[str]:
    """The meta-actions whose recorded TTC is below the threshold at ``time``, in action order."""
    values = safety_scores_at(path, av, time)
    return [name for name in ACTIONS if values[name] < values["threshold"]]


def main() -> None:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "merge-yielding-seed0.rrd"
        record_yielding(path)
        first = first_intervention(path)
        if first is None:
            print("the mask never intervened")
            return
        what = f"{first.av} {first.original} → {first.replacement}"
        print(f"first intervention at t = {first.time:.1f} s: {what}")
        values = safety_scores_at(path, first.av, first.time)
        for name in (*ACTIONS, "threshold"):
            print(f"  safety/{first.av}/{name:10} {values[name]:6.2f} s")
        print("below the threshold:", actions_below_threshold(path, first.av, first.time))


if __name__ == "__main__":
    main()
