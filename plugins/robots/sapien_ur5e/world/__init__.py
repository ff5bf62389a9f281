"""The dining-table world, without a robot: tableware, scene plans, the ManiSkill env, physics labels, views.

The dataset generator (:mod:`..dataset`) and the robot (:mod:`..robot_world`) build on it; nothing
here imports either.  Submodules are imported on demand: importing this package loads no simulator.
"""
