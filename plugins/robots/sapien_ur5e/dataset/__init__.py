"""The dining-table dataset: generated scenes as a COCO-style split, and the ``executive dataset`` commands.

Generation needs the world (:mod:`..world`) only, no robot.  Submodules are imported on demand:
importing this package loads no simulator.
"""
