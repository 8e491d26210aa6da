"""The meta-action ids are highway-env's, and defined once (mixedtraffic.actions)."""

from __future__ import annotations

from highway_env.envs.common.action import DiscreteMetaAction

import mixedtraffic
from mixedtraffic import actions, env, rewards, safety, views
from mixedtraffic.policies import scripted as policies


def test_the_ids_are_highway_envs_discrete_meta_actions() -> None:
    assert dict(enumerate(actions.ACTIONS)) == DiscreteMetaAction.ACTIONS_ALL
    assert [a.name for a in actions.Action] == list(actions.ACTIONS) and actions.ACTIONS_COUNT == 5
    assert actions.LANE_CHANGES == (actions.Action.LANE_LEFT, actions.Action.LANE_RIGHT)
    assert all(
        type(i) is int
        for i in (
            actions.LANE_LEFT,
            actions.IDLE,
            actions.LANE_RIGHT,
            actions.FASTER,
            actions.SLOWER,
        )
    )


def test_every_module_uses_the_one_vocabulary() -> None:
    assert mixedtraffic.ACTIONS is env.ACTIONS is actions.ACTIONS
    assert not hasattr(safety, "ACTION_NAMES")  # one name for the action names: actions.ACTIONS
    assert views.IDLE == safety.IDLE == policies.IDLE == actions.IDLE == 1
    assert (
        policies.FASTER == safety.FASTER == actions.FASTER == 3
        and policies.SLOWER == actions.SLOWER == 4
    )
    assert rewards.LANE_CHANGE_ACTIONS is actions.LANE_CHANGES
    assert safety.SafetyMask().target_speeds is actions.DEFAULT_TARGET_SPEEDS
    assert (
        tuple(env.MixedTrafficEnv.default_config()["av_target_speeds"])
        == actions.DEFAULT_TARGET_SPEEDS
    )
