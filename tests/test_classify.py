"""Behaviour classification (paper §3): centralities on hand-built scenes, and the paper's loop."""

from __future__ import annotations

import numpy as np
import pytest

from mixedtraffic.evaluation.classify import (
    BehaviourClassifier,
    closeness_centrality,
    degree_centrality,
    simulate_styles,
    style_estimates,
    travel_distances,
)
from mixedtraffic.scene import HV, make_scene


def test_travel_distance_and_closeness_by_hand() -> None:
    scene = make_scene([[0, 0], [10, 0], [30, 4]], [20, 20, 20], [HV, HV, HV])
    distances = travel_distances(scene)
    assert distances[0, 1] == 10 and distances[0, 2] == 30 + 4 and distances[1, 2] == 24
    closeness = closeness_centrality(distances)
    assert closeness == pytest.approx([2 / 44, 2 / 34, 2 / 58])


def test_degree_counts_each_new_no_faster_neighbour_once() -> None:
    # vehicle 0 (30 m/s) catches up with vehicle 1 (20 m/s), which stays near it afterwards
    far = make_scene([[0, 0], [100, 4]], [30, 20], [HV, HV])
    near = make_scene([[80, 0], [100, 4]], [30, 20], [HV, HV])
    nearer = make_scene([[95, 0], [100, 4]], [30, 20], [HV, HV])
    degree = degree_centrality([far, near, nearer], proximity=30)
    assert degree[:, 0].tolist() == [0, 1, 1]  # met once, counted once
    assert degree[:, 1].tolist() == [0, 0, 0]  # the faster vehicle 0 does not count for 1


def test_style_estimates_are_derivatives() -> None:
    a = make_scene([[0, 0], [50, 0]], [25, 25], [HV, HV])
    b = make_scene([[10, 0], [50, 0]], [25, 25], [HV, HV])
    estimates = style_estimates([a, b], dt=0.5)
    expected = abs(1 / 40 - 1 / 50) / 0.5
    assert estimates.sle_l[0] == pytest.approx([expected, expected])
    assert estimates.sle_l_max == pytest.approx([expected, expected])
    with pytest.raises(ValueError, match="dt"):
        style_estimates([a, b], dt=0)


def test_classifier_picks_the_nearest_preset() -> None:
    rng = np.random.default_rng(0)
    samples = {
        "aggressive": np.abs(rng.normal([4e-4, 3.0], [5e-5, 0.3], size=(20, 2))),
        "conservative": np.abs(rng.normal([1e-4, 0.5], [2e-5, 0.2], size=(20, 2))),
    }
    classifier = BehaviourClassifier().fit(samples)
    assert classifier.predict([[4.2e-4, 2.9], [0.9e-4, 0.4]]) == ["aggressive", "conservative"]
    assert classifier.accuracy(samples) > 0.9
    with pytest.raises(ValueError, match="not fitted"):
        BehaviourClassifier().predict([[1, 1]])


def test_simulated_aggressive_drivers_score_higher_than_conservative_ones() -> None:
    aggressive = simulate_styles("aggressive", episodes=1, duration=10, policy_frequency=5)
    conservative = simulate_styles("conservative", episodes=1, duration=10, policy_frequency=5)
    assert aggressive.shape == conservative.shape == (18, 2)
    assert aggressive[:, 0].mean() > conservative[:, 0].mean()  # SLE_l
