"""The robot's start imports ManiSkill without its task zoo and defers pyplot (world/lean_imports.py)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("mani_skill")

REPO = Path(__file__).resolve().parent.parent

PROBE = """
import importlib, json, sys
importlib.import_module(sys.argv[1])  # what the robot's start imports first
import plugins.robots.sapien_ur5e.robot_world as robot_world
pyplot = sys.modules.get("matplotlib.pyplot")
deferred = pyplot is not None and "figure" not in vars(pyplot)
env = robot_world.make_env(num_objects=(1, 1), settle_time=0.1)
env.reset(seed=0)
import matplotlib.pyplot as plt
figure = plt.figure()
print(json.dumps({
    "tasks": sorted(k for k in sys.modules if k.startswith("mani_skill.envs.tasks")),
    "pyplot_deferred": deferred,
    "objects": len(env.objects),
    "figure": type(figure).__name__,
}))
"""


def _probe(extra_env: dict, first: str = "plugins.robots.sapien_ur5e.robot_world") -> dict:
    env = {**os.environ, **extra_env}
    out = subprocess.run([sys.executable, "-c", PROBE, first], cwd=REPO, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("first", ["plugins.robots.sapien_ur5e.robot_world", "plugins.robots.sapien_ur5e.arm"])
def test_the_robots_world_builds_without_maniskills_tasks_and_pyplot_loads_when_used(first):
    # the arm's module comes first in the robot's start (its motion planner imports mplib and toppra)
    lean = _probe({}, first)
    assert lean["tasks"] == []  # none of the 57 tasks ManiSkill ships
    assert lean["pyplot_deferred"]  # imported by urchin and pytorch_kinematics, not yet loaded
    assert lean["objects"] == 1 and lean["figure"] == "Figure"  # the world works; pyplot draws when asked


def test_the_whole_maniskill_is_imported_where_asked_for():
    full = _probe({"TABLETOP_FULL_MANISKILL": "1"})
    assert len(full["tasks"]) > 10 and not full["pyplot_deferred"]
    assert full["objects"] == 1
