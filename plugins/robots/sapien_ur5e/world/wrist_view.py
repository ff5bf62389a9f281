"""The robot's wrist camera as the world sees it: its optics and the poses it looks from.

The robot's agent (:mod:`..ur5e_agent`) mounts a camera with these optics, and its arm's rest
pose puts it at ``REST_CAMERA_EYE``; the world renders the dataset's wrist views
(:func:`.rendering.wrist_view_poses`) with the same numbers, so that a detector trained on them
sees what the robot's closed loop sees.  Numbers only: no simulator.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CAMERA_WIDTH", "CAMERA_HEIGHT", "CAMERA_INTRINSICS", "CAMERA_NEAR", "CAMERA_FAR",
           "REST_CAMERA_EYE", "REST_CAMERA_TARGET", "WIDE_LOOK_BACK"]

# D435i colour stream at 640 x 480: fx = fy ~ 615 px, i.e. 42.6 deg vertical
# and 55 deg horizontal (the published 69 x 42 deg is the 16:9 full frame).
# Depth is rendered aligned to colour, as `rs-align` delivers it.
CAMERA_WIDTH, CAMERA_HEIGHT = 640, 480
CAMERA_FX = CAMERA_FY = 615.0
CAMERA_INTRINSICS = np.array([[CAMERA_FX, 0.0, CAMERA_WIDTH / 2], [0.0, CAMERA_FY, CAMERA_HEIGHT / 2], [0.0, 0.0, 1.0]])
CAMERA_NEAR, CAMERA_FAR = 0.1, 10.0  # D435i ideal range is 0.3-3 m; the renderer clips only

# The arm's rest keyframe is the observation pose: the wrist camera at
# REST_CAMERA_EYE looking at REST_CAMERA_TARGET (world frame, robot base at
# the dining table's ROBOT_BASE_POSE, x = -0.62).  The camera sits beside the
# flange, so the arm cannot put it closer above the table edge.
REST_CAMERA_EYE = (-0.22, 0.0, 0.62)
REST_CAMERA_TARGET = (0.03, 0.0, 0.0)
WIDE_LOOK_BACK = 0.25  # m: the wide second look's camera, this much further back along the usual view
