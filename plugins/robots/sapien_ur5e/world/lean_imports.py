"""ManiSkill's building blocks without its task zoo, and matplotlib's pyplot only once something draws.

Part of the robot's start-up time is imports nothing here uses:

- ``import mani_skill`` ends in ``from .envs import *``, which imports every task and scene
  builder ManiSkill ships.  This plugin subclasses ``BaseEnv`` and
  uses ManiSkill's agents, controllers, sensors and building utilities, all submodules that
  import without the ``mani_skill.envs`` package's own ``__init__``.
- urchin's URDF loader (inside SAPIEN) and pytorch_kinematics (inside ManiSkill's controllers)
  import ``matplotlib.pyplot`` at import time and never draw on the robot's path.

:func:`prepare` registers an empty ``mani_skill.envs`` package (its submodules still import
from its directory) and a stand-in ``matplotlib.pyplot`` (:func:`executive.deferred_imports.defer`) that imports the
real one at its first use (as when a report draws a plot).  It runs when this module is first imported, which the
modules that import ManiSkill do first, and does nothing where ManiSkill is already imported or
``TABLETOP_FULL_MANISKILL`` is set.  The price: ManiSkill's own tasks are not registered in
this process (``gym.make("PickCube-v1")`` would not find them); every env this project makes
registers itself.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import types

from executive.deferred_imports import defer

__all__ = ["prepare"]


def prepare() -> None:
    """Skip ManiSkill's task zoo and defer pyplot, once, before ManiSkill is first imported."""
    if "mani_skill" in sys.modules or os.environ.get("TABLETOP_FULL_MANISKILL"):
        return
    spec = importlib.util.find_spec("mani_skill")
    if spec is None or not spec.submodule_search_locations:
        return  # not installed: the real import raises its own error
    envs_dir = os.path.join(list(spec.submodule_search_locations)[0], "envs")
    envs = types.ModuleType("mani_skill.envs", "ManiSkill's envs package without its task registrations")
    envs.__path__ = [envs_dir]
    envs.__package__ = "mani_skill.envs"
    sys.modules["mani_skill.envs"] = envs
    defer("matplotlib.pyplot")


prepare()  # on import: the modules that import ManiSkill import this module first
