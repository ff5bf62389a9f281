"""The robot's scene options: how many objects, drawn from which set and categories, and what a reset may ask for.

The constructor's options are the robot's defaults (``objects``, ``scene_set``,
``clutter_probability``, ``include``); a reset's ``SceneSpec.options`` may override ``objects``,
``scene_set``, ``categories`` and ``include``, hand over a ``plan``, or ask for one ``isolated``
object (calibration).  :meth:`SceneOptions.for_reset` turns them into the sampler config and the
plan the env's reset takes.  Numpy and scipy only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from executive.messages import SceneSpec
from executive.plugins import PluginError

from .world.scene_sampler import SCENE_SETS, PlacedObject, ScenePlan, SceneSamplerConfig, sample_scene
from .world.tableware import CATEGORIES, CUTLERY, make_object

__all__ = ["SceneOptions", "category_list", "isolated_plan", "parse_object_range", "scene_set"]


def parse_object_range(value: Any) -> tuple[int, int]:
    """``"3-6"`` / ``4`` / ``[3, 6]`` -> ``(3, 6)``."""
    if isinstance(value, bool):
        raise PluginError(f"objects must be a count or a range like 3-6, got {value!r}")
    if isinstance(value, int):
        low = high = value
    elif isinstance(value, str) and "-" in value:
        low_text, _, high_text = value.partition("-")
        try:
            low, high = int(low_text), int(high_text)
        except ValueError:
            raise PluginError(f"objects must be a count or a range like 3-6, got {value!r}") from None
    elif isinstance(value, str) and value.strip().isdigit():
        low = high = int(value)
    elif isinstance(value, (list, tuple)) and len(value) == 2:
        low, high = int(value[0]), int(value[1])
    else:
        raise PluginError(f"objects must be a count or a range like 3-6, got {value!r}")
    if not 1 <= low <= high <= 12:
        raise PluginError(f"objects range must lie within 1-12, got {low}-{high}")
    return low, high


def category_list(value: Any) -> list[str]:
    """``"bowl,apple"`` / ``["bowl", "apple"]`` / None -> category names (ids are not categories)."""
    if value is None or value == "":
        return []
    items = value.replace(";", ",").split(",") if isinstance(value, str) else list(value)
    return [str(i).strip() for i in items if str(i).strip() and not str(i).strip().lstrip("-").isdigit()]


def scene_set(name: str) -> dict:
    """The scene sampler's set ``name`` (categories, pattern weights), or a clear error."""
    if name not in SCENE_SETS:
        raise PluginError(f"unknown scene_set {name!r} (one of {', '.join(SCENE_SETS)})")
    return SCENE_SETS[name]


def isolated_plan(category: str, seed: int, x_range=(-0.15, 0.1), y_range=(-0.2, 0.2)) -> ScenePlan:
    """One instance of ``category`` alone on the table at a seeded place and heading (calibration)."""
    rng = np.random.default_rng(seed)
    model = make_object(category, rng)
    yaw = rng.uniform(-np.pi, np.pi) if category in CUTLERY or category in ("banana", "bread", "mug") else 0.0
    quaternion = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
    position = np.array([rng.uniform(*x_range), rng.uniform(*y_range), 0.004])
    return ScenePlan(objects=[PlacedObject(model, position, quaternion)], mode="orderly", seed=seed, patterns=["single"])


@dataclass
class SceneOptions:
    """The robot's own scene options, checked; every reset starts from them."""

    object_range: tuple[int, int] = (3, 6)
    scene_set: str = "random"
    clutter_probability: float = 0.0
    include: list[str] = field(default_factory=list)  # categories every scene must have

    @classmethod
    def parse(cls, objects: Any, scene_set_name: str, clutter_probability: float, include: Any) -> "SceneOptions":
        object_range = parse_object_range(objects)
        scene_set(scene_set_name)
        return cls(object_range, scene_set_name, float(clutter_probability), category_list(include))

    def for_reset(self, spec: SceneSpec) -> tuple[SceneSamplerConfig, ScenePlan | None]:
        """The sampler config of ``spec``'s scene, and its plan where the options fix one."""
        options = dict(spec.options)
        plan = options.pop("plan", None)
        if "isolated" in options:
            plan = isolated_plan(str(options.pop("isolated")), spec.seed)
        low, high = parse_object_range(options.pop("objects", list(self.object_range)))
        drawn_from = scene_set(str(options.pop("scene_set", self.scene_set)))
        # every reset starts from the set's categories: an earlier reset's choice does not stick
        categories = tuple(options.pop("categories", drawn_from.get("categories", CATEGORIES)))
        unknown = [c for c in categories if c not in CATEGORIES]
        if unknown or not categories:
            raise PluginError(f"unknown categories: {', '.join(unknown) or 'none given'}")
        include = category_list(options.pop("include", None)) or self.include
        if options:
            raise PluginError(f"unknown scene options: {', '.join(sorted(options))} "
                              "(known: objects, scene_set, categories, include, isolated)")
        config = SceneSamplerConfig(num_objects=(low, high), clutter_probability=self.clutter_probability,
                                    categories=categories, pattern_weights=drawn_from.get("pattern_weights"))
        if plan is None and include:
            plan = plan_including(spec.seed, include, config)
        return config, plan


def plan_including(seed: int, include: list[str], config: SceneSamplerConfig) -> ScenePlan:
    """The first scene plan, from ``seed`` on through derived seeds, that has every ``include`` category."""
    unknown = [c for c in include if c not in config.categories]
    if unknown:
        raise PluginError(f"cannot include {', '.join(unknown)}: not among the scene categories")
    for attempt in range(500):
        draw = int(seed) if attempt == 0 else int(seed) * 1000 + attempt
        plan = sample_scene(np.random.default_rng(draw), config, seed=draw)
        present = {o.category for o in plan.objects}
        if all(c in present for c in include):
            return plan
    raise PluginError(f"no scene of {config.num_objects[0]}-{config.num_objects[1]} objects with "
                      f"{', '.join(include)} in 500 draws from seed {seed}")
