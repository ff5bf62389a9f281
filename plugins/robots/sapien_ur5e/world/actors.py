"""Procedural tableware models (:mod:`.tableware`) as SAPIEN actors: convex collision pieces, a smooth mesh."""

from __future__ import annotations

from . import lean_imports  # noqa: F401  (first: ManiSkill loads without its task zoo)

import numpy as np
import sapien
import sapien.physx as physx
from mani_skill.utils.building.actor_builder import ActorBuilder

from .tableware import CUTLERY, ObjectModel

__all__ = ["build_actor"]


def _vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    v = vertices.astype(np.float64)
    face = np.cross(v[triangles[:, 1]] - v[triangles[:, 0]], v[triangles[:, 2]] - v[triangles[:, 0]])
    normals = np.zeros_like(v)
    for k in range(3):
        np.add.at(normals, triangles[:, k], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return (normals / np.maximum(length, 1e-12)).astype(np.float32)


def build_actor(scene, model: ObjectModel, name: str, pose, body_type: str = "dynamic"):
    """Build ``model`` as one ManiSkill actor in ``scene`` (a ManiSkillScene).

    Collision: every convex piece as a PhysX convex mesh; visual: the smooth
    triangle mesh.  Mass follows from the pieces' volume and density.
    """
    material = physx.PhysxMaterial(model.friction, model.friction * 0.85, 0.0)

    class _ProceduralBuilder(ActorBuilder):
        # ManiSkill's builder only cooks convex meshes from files; these pieces
        # exist only in memory, so attach them after the standard shapes.
        def build_physx_component(self, link_parent=None):
            component = super().build_physx_component(link_parent)
            for piece in model.pieces:
                shape = physx.PhysxCollisionShapeConvexMesh(
                    vertices=np.ascontiguousarray(piece, dtype=np.float32), scale=np.ones(3, dtype=np.float32), material=material
                )
                shape.set_density(model.density)
                shape.set_collision_groups(self.collision_groups)
                component.attach(shape)
            return component

    builder = _ProceduralBuilder()
    builder.set_scene(scene)
    if scene.can_render():
        render_material = sapien.render.RenderMaterial(base_color=list(model.color), roughness=0.5, metallic=0.6 if model.category in CUTLERY else 0.0)
        # both windings with their own normals: shells are seen from inside
        # and outside, and lathe caps are not consistently oriented
        n = len(model.vertices)
        normals = _vertex_normals(model.vertices, model.triangles)
        mesh = sapien.render.RenderShapeTriangleMesh(
            vertices=np.concatenate([model.vertices, model.vertices]),
            triangles=np.concatenate([model.triangles, model.triangles[:, ::-1] + n]).astype(np.uint32),
            normals=np.concatenate([normals, -normals]),
            uvs=np.zeros((2 * n, 2), dtype=np.float32), material=render_material,
        )
        builder._procedural_shapes.append(mesh)
    builder.initial_pose = pose
    builder.set_physx_body_type(body_type)
    return builder.build(name=name)
