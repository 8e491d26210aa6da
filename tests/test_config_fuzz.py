"""Any config gives a valid episode or one clear error before the episode runs (hypothesis).

Each example draws values, good and bad, for a handful of keys (numbers of every kind, NaN and
infinities, strings, lists, None, numpy scalars), builds the env, resets it and plays a few
random steps. The outcome must be either an episode whose observations and rewards are finite,
or a ValueError or TypeError raised while the env is built or reset whose message names the
offending key (or the config itself). The examples are derandomized, so the suite is the same on
every machine; ``FUZZ_EXAMPLES=5000 python -m pytest tests/test_config_fuzz.py`` draws more
(5,000 examples passed when the test was written).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mixedtraffic.env import MixedTrafficEnv

ODD = st.sampled_from(
    [None, "1", [], {}, [1.0], float("nan"), float("inf"), -float("inf"), True, -1, 0, 1e308]
)


def numbers(low: float, high: float) -> st.SearchStrategy[Any]:
    """In-range values (Python and numpy), then odd ones."""
    good = st.floats(low, high, allow_nan=False)
    return st.one_of(good, good.map(np.float32), good.map(np.float64), ODD)


def integers(low: int, high: int) -> st.SearchStrategy[Any]:
    good = st.integers(low, high)
    return st.one_of(good, good.map(np.int64), good.map(np.int32), ODD)


CONFIGS = st.fixed_dictionaries(
    {},
    optional={
        "controlled_vehicles": integers(1, 6),
        "humans_count": integers(1, 30),
        "lanes_count": integers(1, 4),
        "initial_speed": numbers(1.0, 35.0),
        "speed_limit": numbers(5.0, 40.0),
        "spawn_spacing": numbers(12.0, 60.0),
        "duration": numbers(1.0, 4.0),
        "behaviour": st.sampled_from(
            ["aggressive", "moderate", "conservative", "mixed", 0.5, "reckless", None, 3]
        ),
        "terminate_on": st.sampled_from(["av_crash", "any_crash", "never", "sometimes", None]),
        "av_target_speeds": st.one_of(
            st.lists(st.floats(0.0, 40.0), min_size=2, max_size=5).map(sorted),
            ODD,
            st.just(["a", "b"]),
        ),
        "safety": st.one_of(
            st.none(),
            st.fixed_dictionaries(
                {}, optional={"threshold": numbers(0.0, 3.0), "horizon": numbers(0.5, 4.0)}
            ),
        ),
        "observation": st.sampled_from(
            [
                {"type": "kinematics"},
                {"type": "velocity_map", "resolution": 2.0},
                {"type": []},
                {"type": "lidar"},
            ]
        ),
    },
)


@settings(
    max_examples=int(os.environ.get("FUZZ_EXAMPLES", "150")),
    derandomize=True,  # the same examples on every machine; FUZZ_EXAMPLES=5000 explores further
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(config=CONFIGS, scenario=st.sampled_from(["merge", "exit"]), seed=st.integers(0, 2**16))
def test_every_config_gives_an_episode_or_one_clear_error(
    config: dict[str, Any], scenario: str, seed: int
) -> None:
    try:
        env = MixedTrafficEnv(scenario, config=config)
        observations, _ = env.reset(seed=seed)
    except (ValueError, TypeError) as error:
        message = str(error)
        assert any(key in message for key in config) or "config" in message, message
        event(f"refused: {type(error).__name__}")
        return
    event("episode")
    rng = np.random.default_rng(seed)
    agents = env.config["controlled_vehicles"]
    for observation in observations:
        assert np.all(np.isfinite(observation))
    for _ in range(3):
        observations, reward, terminated, truncated, info = env.step(
            tuple(int(a) for a in rng.integers(5, size=agents))
        )
        assert np.isfinite(reward) and all(np.isfinite(r) for r in info["agents_rewards"])
        for observation in observations:
            assert np.all(np.isfinite(observation))
        if terminated or truncated:
            break


@pytest.mark.parametrize("key", ["humans_count", "controlled_vehicles"])
def test_a_road_too_small_is_named_with_the_key_to_change(key: str) -> None:
    with pytest.raises(ValueError, match=key):
        MixedTrafficEnv("merge", config={"humans_count": 400, "lanes_count": 2})
