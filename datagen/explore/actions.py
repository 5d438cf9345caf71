"""The four discrete actions of DESIGN.md section 2, as Habitat's ObjectNav numbers them.

STOP ends the episode (success is judged there), MOVE_FORWARD moves 0.25 m (5 map cells of
5 cm), the turns rotate 30 deg in place: left is counter-clockwise seen from above, i.e.
the heading (degrees counter-clockwise from +x) grows by 30.
"""

from __future__ import annotations

from enum import IntEnum

FORWARD_STEP_M = 0.25
TURN_ANGLE_DEG = 30.0


class Action(IntEnum):
    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3


# Plain ints as well, so that callers who store actions in numpy arrays need no enum.
STOP = int(Action.STOP)
MOVE_FORWARD = int(Action.MOVE_FORWARD)
TURN_LEFT = int(Action.TURN_LEFT)
TURN_RIGHT = int(Action.TURN_RIGHT)
