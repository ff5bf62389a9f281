"""Grasps from a detection box and the depth image, no ground truth: one protocol, one module per approach.

- :mod:`.candidate`: the protocol -- :class:`~.candidate.GraspView` in, :class:`~.candidate.GraspCandidate` out
- :mod:`.points`: the object's depth points, measured or above its support level
- :mod:`.side`, :mod:`.rim`, :mod:`.top_down`, :mod:`.handle_end`: the approaches
  (:mod:`.utensil`: where along a utensil to hold it)
- :mod:`.strategies`: which approaches each category tries, in which order
"""
