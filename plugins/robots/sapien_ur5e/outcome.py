"""What a grasp did, as the robot judges it: whether the jaws hold something, and what they hold.

No simulator here: the robot's env reports ``holding`` by :data:`HOLD_MIN_OPENING`, and the
plugin judges every grasp with these.
"""

from __future__ import annotations

import numpy as np

from .grasp.points import backproject_box

__all__ = ["HOLD_MIN_OPENING", "ONLY_LOAD_LIFTED", "holds_a_wall", "object_stayed"]

HOLD_MIN_OPENING = 0.002  # m: jaws closed further than this hold nothing
# a top-down body grasp (fruit, bread) closed below this share of the object's measured width
# and below the absolute limit holds a wall (a bowl's is 6 mm), not the body: the smallest fruit
# body is about 30 mm, and the absolute limit keeps a width measured too large (the box takes in
# the saucer under a banana) from calling a good grasp thin
THIN_HOLD_SHARE = 0.4
THIN_HOLD_MAX = 0.015
ONLY_LOAD_LIFTED = "only what lay on the object was lifted: the object itself stayed on the table"


def holds_a_wall(candidate, closed: float) -> bool:
    """Whether jaws closed to ``closed`` metres on ``candidate`` hold a thin wall, not its body."""
    return (candidate.kind == "top_down" and candidate.object_width is not None
            and HOLD_MIN_OPENING <= closed < min(THIN_HOLD_SHARE * candidate.object_width, THIN_HOLD_MAX))


# after a grasp that was to carry something: depth pixels of the grasped object's box this high
# above what it stands on, and the share of them still there that says the object itself stayed
STAYED_MIN_HEIGHT = 0.005
STAYED_SHARE = 0.5
# what the object stands on: this low percentile of its box's heights (the box's corners show
# the table, or the plate a bowl stands on)
SUPPORT_PERCENTILE = 3


def object_stayed(before, after, bbox) -> bool:
    """Whether the grasped object still lies in its box, by two depth frames from the same pose.

    A grasp meant to carry what lies on the object can lift only that (the pads caught the
    child's wall, or the top plate's rim): the gripper held something and it left the table, yet
    the object is where it was.  The box's pixels that rose above the object's support in
    ``before`` are compared with ``after`` (both with ``depth``, ``intrinsics`` and
    ``camera_pose``); if most of them still do, the object stayed.  The support is measured in
    ``before``, not taken as the table: a bowl standing on a plate leaves the plate's floor,
    above the table, where it stood.  Only for grasps that carry something: a child's own box
    holds its supporter's pixels, which stay.
    """
    points = backproject_box(before.depth, before.intrinsics, before.camera_pose, bbox)
    if not len(points):
        return False
    floor = max(0.0, float(np.percentile(points[:, 2], SUPPORT_PERCENTILE))) + STAYED_MIN_HEIGHT

    def raised(frame) -> int:
        pts = backproject_box(frame.depth, frame.intrinsics, frame.camera_pose, bbox)
        return int(np.count_nonzero(pts[:, 2] > floor)) if len(pts) else 0

    was = raised(before)
    return was > 0 and raised(after) >= STAYED_SHARE * was
