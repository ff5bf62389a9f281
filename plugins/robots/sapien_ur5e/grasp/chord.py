"""Chord grasp: the jaws close across a round rim along a chord, both pads outside the rim.

* :func:`saucer_chord` (saucers): a saucer lying on the table offers no wall a pinch can
  oppose -- its wall slopes so flatly that the inner pad of a radial pinch presses it down
  against the table, and once lifted that push shoves it out of the jaws.  Both pads on the
  outer edge of the rim press level, against each other.  The rim is wider than the stroke,
  so the jaws take the chord nearest the centre that the open pads still pass outside of,
  the jaw axis along the rim's tangent, on the side away from the robot: the saucer then lies
  between the jaws and the robot, and the carry's swing about the base presses it into the
  jaws instead of out of them.
"""

from __future__ import annotations

import math

import numpy as np

from .candidate import MAX_STROKE, PAD_HALF_LENGTH, GraspCandidate, GraspView, frame
from .points import measured_candidates, measured_object

__all__ = ["saucer_chord"]

PAD_HALF_WIDTH = 0.011  # the pads reach this far either side of the jaw axis
TABLE_CLEARANCE = 0.002  # fingertips this far above the table, well under the rim
# the open pads' inner corners stay this far outside the measured rim on the way down (the
# depth points fall short of the rim's outer edge by a few millimetres) and the open pads
# this far inside the full stroke
RIM_CLEARANCE = 0.005
STROKE_MARGIN = 0.002
# the chord's contacts lie at least this far inside the rim's edge: a rim too wide for the
# stroke would be pressed too obliquely to hold
MIN_CHORD_DEPTH = 0.01


def saucer_chord(view: GraspView) -> list[GraspCandidate]:
    """Close across the far chord that the open pads clear, fingertips under the rim."""
    measure, radial = measured_object(view)
    radius = max(measure.length, measure.width) / 2
    half_open = MAX_STROKE / 2 - STROKE_MARGIN
    clear = radius + RIM_CLEARANCE
    # the pads' corners nearest the centre must pass outside the rim: how far out from the
    # centre those corners lie, along the radial, sets the chord
    inner_corner = math.sqrt(max(clear * clear - half_open * half_open, 0.0))
    if radius - inner_corner < MIN_CHORD_DEPTH:
        return []
    point = measure.centre[:2] + radial * (inner_corner + PAD_HALF_WIDTH)
    z = view.table_z + TABLE_CLEARANCE + PAD_HALF_LENGTH
    rotation = frame(np.array([0.0, 0.0, -1.0]), np.array([-radial[1], radial[0], 0.0]))
    return measured_candidates(np.array([point[0], point[1], z]), rotation, MAX_STROKE, "chord", measure)
