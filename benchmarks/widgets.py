"""Widget latency: how long a Run click of the rollout panel takes, per AV policy.

A click runs one seeded episode, draws its reward decomposition and builds its animation
(:meth:`mixedtraffic.viz.widgets.RolloutPanel.on_run`). For each policy this prints the wall
time of building the panel (which loads the panel's checkpoint, if its policy is a learned one),
then the wall and CPU time of a first click and of a second click on the next seed. Measure on
a quiet machine: under load both grow.

Run: ``python benchmarks/widgets.py [--policies "social (merge)" yielding ...] [--no-animate]``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import time

from mixedtraffic.viz.widgets import PanelSettings, RolloutPanel, available_policies

DEFAULT_POLICIES = ("yielding", "social (merge)", "egoistic (merge)", "social (exit)")


def click(panel: RolloutPanel) -> tuple[float, float]:
    """Wall and CPU time [s] of one Run click (what it displays is dropped: no notebook here)."""
    wall, cpu = time.perf_counter(), time.process_time()
    with contextlib.redirect_stdout(io.StringIO()):
        panel.on_run()
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--policies", nargs="+", default=list(DEFAULT_POLICIES), help="panel policy names"
    )
    parser.add_argument(
        "--no-animate", action="store_true", help="time the clicks without the animation"
    )
    args = parser.parse_args()
    unknown = sorted(set(args.policies) - set(available_policies()))
    if unknown:
        parser.error(
            f"--policies {unknown} are not panel policies; choose among {available_policies()}"
        )
    print("load average (1, 5, 15 min):", ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    print(
        f"{'policy':20s} {'scenario':8s} {'panel s':>7s} {'1st click wall s':>16s} {'CPU s':>6s} "
        f"{'2nd click wall s':>16s} {'CPU s':>6s}"
    )
    for name in args.policies:
        scenario = "exit" if "(exit)" in name else "merge"
        built = time.perf_counter()
        panel = RolloutPanel(
            PanelSettings(scenario=scenario, policy=name), animate=not args.no_animate
        )
        built = time.perf_counter() - built
        first = click(panel)
        panel.inputs["seed"].value += 1
        second = click(panel)
        print(
            f"{name:20s} {scenario:8s} {built:7.2f} {first[0]:16.2f} {first[1]:6.2f} "
            f"{second[0]:16.2f} {second[1]:6.2f}",
            flush=True,
        )
    print("load average (1, 5, 15 min):", ", ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
