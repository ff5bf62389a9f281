"""Timing of the UR5e motion stack: IK, planning, TOPP, and simulation speed.

    python benchmarks/motion_timing.py [--repeats 20]

Prints wall times per call (IK, planning, TOPP) over a grid of grasp poses
above the dining table, the wall time per simulated second of PD tracking,
and the simulated seconds of a typical pick-and-place: rest -> pre-grasp ->
approach line -> close -> lift line -> place above the non-target area ->
open -> back to rest.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20, help="IK/plan calls to time")
    args = parser.parse_args(argv)

    import gymnasium as gym

    import plugins.robots.sapien_ur5e.world.dining_table_env  # noqa: F401  (registers the env)
    from plugins.robots.sapien_ur5e import ur5e_agent as ua
    from plugins.robots.sapien_ur5e.motion import MotionPlanner
    from plugins.robots.sapien_ur5e.tracking import actuate_gripper, execute_trajectory

    top_down = np.array([0.0, 1.0, 0.0, 0.0])
    planner = MotionPlanner(base_pose=([-0.62, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]))
    planner.add_box("table", [0.45, 0.6, 0.02], ([0.0, 0.0, -0.02], [1.0, 0.0, 0.0, 0.0]))
    rng = np.random.default_rng(0)
    rest = ua.REST_QPOS[:6]
    ik_times, plan_times, topp_times, durations = [], [], [], []
    for _ in range(args.repeats):
        target = [rng.uniform(-0.2, 0.12), rng.uniform(-0.3, 0.3), rng.uniform(0.1, 0.3)]
        started = time.perf_counter()
        goal = planner.ik((target, top_down), seed=rest)
        ik_times.append(time.perf_counter() - started)
        if goal is None:
            continue
        traj = planner.plan_to_qpos(rest, goal)
        plan_times.append(traj.planning_seconds)
        topp_times.append(traj.topp_seconds)
        durations.append(traj.duration)

    def ms(values):
        return f"{1000 * statistics.median(values):7.1f} ms median, {1000 * max(values):7.1f} ms max"

    print(f"IK (collision-checked, up to 12 seeds): {ms(ik_times)}  ({len(plan_times)}/{args.repeats} reachable)")
    print(f"planning (joint line or RRTConnect):    {ms(plan_times)}")
    print(f"TOPP (toppra, 240 Hz samples):          {ms(topp_times)}")
    print(f"rest -> grasp motion duration:          {statistics.median(durations):.2f} s simulated median")

    env = gym.make("DiningTable-v1", robot_uids=ua.AGENT_UID, sim_backend="cpu", render_backend="cpu", obs_mode="none",
                   num_objects=(4, 4), settle_time=1.0)
    env.reset(seed=3)
    agent = env.unwrapped.agent
    agent.rest()
    grasp = ([0.05, 0.1, 0.04], top_down)
    above = ([0.05, 0.1, 0.20], top_down)
    place = ([-0.1, -0.45, 0.20], top_down)
    phases = []
    wall = 0.0
    sim = 0.0

    def run(name, traj=None, gripper=None):
        nonlocal wall, sim
        report = execute_trajectory(env, traj) if traj is not None else actuate_gripper(env, gripper)
        phases.append((name, report.sim_seconds))
        wall += report.wall_seconds
        sim += report.sim_seconds

    run("to pre-grasp", planner.plan_to_pose(agent.arm_qpos(), above))
    run("open", gripper=0.07)
    run("approach line", planner.plan_line(agent.arm_qpos(), grasp, check_collisions=False))
    run("close", gripper=-0.01)
    run("lift line", planner.plan_line(agent.arm_qpos(), above, check_collisions=False))
    run("carry to place", planner.plan_to_pose(agent.arm_qpos(), place))
    run("open", gripper=0.07)
    run("back to rest", planner.plan_to_qpos(agent.arm_qpos(), rest))
    env.close()
    print("pick-and-place phases (simulated s): " + ", ".join(f"{n} {s:.2f}" for n, s in phases))
    print(f"pick-and-place total: {sim:.2f} s simulated, {wall:.2f} s wall "
          f"({wall / sim:.3f} s wall per simulated second, 240 Hz physics, no rendering)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
