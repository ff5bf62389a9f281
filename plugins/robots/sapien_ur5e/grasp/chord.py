"""Chord grasp: the jaws close across a round rim along a chord, both pads outside the rim.

* :func:`saucer_chord` (saucers): a saucer lying on the table offers no wall a pinch can
  oppose -- its wall slopes so flatly that the inner pad of a radial pinch presses it down
  against the table, and once lifted that push shoves it out of the jaws.  Both pads on the
  outer edge of the rim press level, against each other.  The rim is wider than the stroke,
  so the jaws take the chord nearest the centre that the open pads still pass outside of,
  the jaw axis along the rim's tangent, on the side away from the robot: the saucer then lies
  between the jaws and the robot, and the carry's swing about the base presses it into the
  jaws instead of out of them.  A saucer with a cup on it gets the same chord: the pads come
  down outside the rim, clear of what stands on it, where the rim pinch lifts the cup alone.
"""

from __future__ import annotations

import math

import numpy as np

from .candidate import MAX_STROKE, PAD_HALF_LENGTH, GraspCandidate, GraspView, frame
from .points import cut_off, measured_candidates, measured_object
from .rim import rim_circle

__all__ = ["saucer_chord"]

PAD_HALF_WIDTH = 0.011  # the pads reach this far either side of the jaw axis
TABLE_CLEARANCE = 0.002  # fingertips this far above the table, well under the rim
# the fully open pads' inner corners stay this far outside the measured rim on the way down:
# the depth points fall short of the rim's outer edge by a few millimetres, so this is about
# the margin left; each millimetre more presses the rim more obliquely
RIM_CLEARANCE = 0.005
# a saucer the image cuts off is measured by the circle through its rim's visible arc, whose
# radius (the farthest visible points) falls 1.5-2.5 mm short of the rim's edge, against 4-5 mm
# for the footprint of a saucer seen whole: the corners aim just inside that circle
RIM_CLEARANCE_CUT_OFF = -0.001
# the rim's normal at the contacts turns at most this far from the jaw axis: pressed more
# obliquely (a rim much wider than the stroke) the rim slides out between the pads
MAX_CONTACT_ANGLE = math.radians(40.0)
# the pads meet the rim obliquely, on their inner edges: each newton of squeeze also pushes the
# saucer out of the jaws, and at the gripper's default force the saucer turns about the two
# contacts and slides out during the carry; this much holds it level through the carry
CHORD_GRIP_FORCE = 30.0


def saucer_chord(view: GraspView) -> list[GraspCandidate]:
    """Close across the far chord that the open pads clear, fingertips under the rim."""
    measure, radial = measured_object(view)
    centre, radius = measure.centre[:2], max(measure.length, measure.width) / 2
    partial = cut_off(view)
    if partial:
        # the image cuts the saucer off: its visible points say neither its centre nor its size;
        # the circle through the rim's visible arc gives the centre, and the farthest visible
        # points from it the rim's edge (as the footprint would, had the whole saucer been seen)
        circle = rim_circle(measure.points, measure.top)
        if circle is None:
            return []
        centre = circle[0]
        radius = float(np.percentile(np.linalg.norm(measure.points[:, :2] - centre, axis=1), 99))
        radial = centre - np.asarray(view.robot_xy, dtype=np.float64)
        radial = radial / max(float(np.linalg.norm(radial)), 1e-9)
    half_open = MAX_STROKE / 2
    clear = radius + (RIM_CLEARANCE_CUT_OFF if partial else RIM_CLEARANCE)
    # the pads' corners nearest the centre must pass outside the rim: how far out from the
    # centre those corners lie, along the radial, sets the chord
    inner_corner = math.sqrt(max(clear * clear - half_open * half_open, 0.0))
    if inner_corner > radius * math.sin(MAX_CONTACT_ANGLE):
        return []
    point = centre + radial * (inner_corner + PAD_HALF_WIDTH)
    z = view.table_z + TABLE_CLEARANCE + PAD_HALF_LENGTH
    rotation = frame(np.array([0.0, 0.0, -1.0]), np.array([-radial[1], radial[0], 0.0]))
    return measured_candidates(np.array([point[0], point[1], z]), rotation, MAX_STROKE, "chord", measure,
                               grip_force=CHORD_GRIP_FORCE)
