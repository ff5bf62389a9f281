"""The simulated UR5e robot and its dining-table world (SAPIEN 3 / ManiSkill 3).

World parts (no robot needed):

- :mod:`.tableware`: 15 procedural categories of tableware and fruit
- :mod:`.scene_sampler`: scene plans (Poisson-disk containers, stacking patterns, clutter)
- :mod:`.dining_table_env`: the ``DiningTable-v1`` ManiSkill env (``robot_uids="none"`` by default)
- :mod:`.physics_labels`: REGRAD removal test (support) and lift test (stable / weak)
- :mod:`.rendering`: RGB, depth (mm) and segmentation views with camera parameters
- :mod:`.dataset_writer`, :mod:`.dataset`, :mod:`.dataset_commands`: the COCO-style
  dataset on disk, its torch Dataset and the ``executive dataset`` commands

Submodules are imported on demand: importing this package loads no simulator.
"""

from pathlib import Path

# The robot's measured capabilities (grasp, carry, drag per category), written by `executive
# calibrate grasps --install` and read by the planners that model this robot.
CAPABILITIES_FILE = Path(__file__).resolve().parent / "grasp_success_rates.json"
