"""The AVs' meta-actions (highway-env's ``DiscreteMetaAction``) and their speed set-points.

This module is the one place the action ids are defined; every other module imports them.

- :class:`Action`: 0 LANE_LEFT, 1 IDLE, 2 LANE_RIGHT, 3 FASTER, 4 SLOWER;
- :data:`ACTIONS`: their names in id order, and :data:`ACTIONS_COUNT`;
- :data:`LANE_LEFT` ... :data:`SLOWER`: the ids as plain ints, and :data:`LANE_CHANGES`;
- :data:`DEFAULT_TARGET_SPEEDS`: the speed set-points FASTER and SLOWER step through [m/s]
  (the env's ``av_target_speeds`` default).
"""

from __future__ import annotations

from enum import IntEnum

__all__ = [
    "ACTIONS",
    "ACTIONS_COUNT",
    "DEFAULT_TARGET_SPEEDS",
    "FASTER",
    "IDLE",
    "LANE_CHANGES",
    "LANE_LEFT",
    "LANE_RIGHT",
    "SLOWER",
    "Action",
]


class Action(IntEnum):
    """A meta-action id."""

    LANE_LEFT = 0
    IDLE = 1
    LANE_RIGHT = 2
    FASTER = 3
    SLOWER = 4


ACTIONS: tuple[str, ...] = tuple(action.name for action in Action)
"""The action names, in id order."""
ACTIONS_COUNT = len(ACTIONS)

LANE_LEFT, IDLE, LANE_RIGHT, FASTER, SLOWER = (int(action) for action in Action)
LANE_CHANGES = (LANE_LEFT, LANE_RIGHT)
"""The ids that change lane."""

DEFAULT_TARGET_SPEEDS = (10.0, 15.0, 20.0, 25.0, 30.0)
"""[m/s] the AVs' speed set-points (highway-env's MDPVehicle speeds, the env's default)."""
