"""The simulated UR5e robot and its dining-table world (SAPIEN 3 / ManiSkill 3).

- :mod:`.world`: the dining table without a robot (tableware, scene plans, the ``DiningTable-v1``
  env, physics labels, rendering, the wrist camera's optics)
- :mod:`.dataset`: the COCO-style dataset generated from the world and the ``executive dataset``
  commands (no robot)
- the robot: :mod:`.robot_plugin` (the plugin's verbs), delegating to :mod:`.scene_options`,
  :mod:`.camera` (frames, the wide look), :mod:`.grasp` (grasps from depth), :mod:`.retries`,
  :mod:`.arm` (its moves), :mod:`.outcome` (what a grasp did) and :mod:`.step_report`; beneath
  them :mod:`.robot_world` (the table with the arm and the drop-off bins), :mod:`.ur5e_agent`,
  :mod:`.motion` and :mod:`.tracking`

Submodules are imported on demand: importing this package loads no simulator.
"""

from pathlib import Path

# The categories this robot's world can build and its grasps know (executive.vocabulary gives their
# kinds); the order is the dataset's category ids, which the trained detector depends on.
SIMULATED_CATEGORIES = (
    "plate", "bowl", "mug", "cup", "spoon", "fork", "knife",
    "apple", "banana", "orange", "lemon", "pear",
    "saucer", "glass", "bread",
)

# The robot's measured capabilities (grasp, carry, drag per category), written by `executive
# calibrate grasps --install` and read by the planners that model this robot.
CAPABILITIES_FILE = Path(__file__).resolve().parent / "grasp_success_rates.json"
