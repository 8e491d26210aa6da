"""Does SLE_max order the presets by aggressiveness? (paper §3, behaviour classification)

Runs the paper's loop: simulate every HV with one behaviour (each preset, then graded levels),
measure each driver's SLE_l max and SLE_o max, print the table, and classify held-out drivers
with a nearest-preset classifier fitted on the training seeds.

Run: ``python benchmarks/classification.py [--episodes 3]``
"""

from __future__ import annotations

import argparse

import numpy as np

from mixedtraffic.evaluation.classify import BehaviourClassifier, simulate_styles

PRESETS = ("aggressive", "moderate", "conservative")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--scenario", default="merge", choices=["merge", "exit"])
    args = parser.parse_args()

    def row(label: str, features: np.ndarray) -> None:
        print(
            f"{label:<34} {features[:, 0].mean() * 1e4:8.2f} ± {features[:, 0].std() * 1e4:5.2f}"
            f"   {features[:, 1].mean():6.2f} ± {features[:, 1].std():4.2f}"
            f"   {100 * (features[:, 1] == 0).mean():5.1f} %"
        )

    print(f"{args.scenario}, {args.episodes} episodes of 20 s per behaviour, sampled at 5 Hz")
    print(
        f"{'behaviour':<34} {'SLE_l max [1e-4/(m s)]':>20} {'SLE_o max [1/s]':>16} {'SLE_o=0':>8}"
    )
    train, held_out = {}, {}
    for name in PRESETS:
        train[name] = simulate_styles(name, episodes=args.episodes, seed=0, scenario=args.scenario)
        held_out[name] = simulate_styles(name, episodes=1, seed=1000, scenario=args.scenario)
        row(name, train[name])
    for axis in ("lateral", "longitudinal"):
        for level in (0.0, 0.5, 1.0):
            other = "longitudinal" if axis == "lateral" else "lateral"
            spec = {axis: level, other: 0.5}
            row(f"graded {axis}={level} ({other}=0.5)", simulate_styles(spec, episodes=1, seed=0))
    means = [train[name][:, 0].mean() for name in PRESETS]
    ordered = means[0] > means[1] > means[2]
    print(f"\nSLE_l max orders aggressive > moderate > conservative: {ordered}")
    means_o = [train[name][:, 1].mean() for name in PRESETS]
    print(
        "SLE_o max orders aggressive > moderate > conservative: "
        f"{means_o[0] > means_o[1] > means_o[2]}"
    )
    classifier = BehaviourClassifier().fit(train)
    print(
        f"nearest-preset classifier, held-out drivers: {100 * classifier.accuracy(held_out):.1f} % "
        "correct"
    )
    for name in PRESETS:
        predicted = classifier.predict(held_out[name])
        shares = {label: predicted.count(label) / len(predicted) for label in PRESETS}
        print(
            f"  true {name:<13} -> " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items())
        )


if __name__ == "__main__":
    main()
