"""Grasp strategies on synthetic depth images: side grasps for bowls, top-down for fruit and cutlery, rims, handle ends."""

from __future__ import annotations

import numpy as np
import pytest

from executive.messages import Observation
from plugins.robots.sapien_ur5e.grasp.candidate import PAD_HALF_LENGTH, GraspError, GraspView
from plugins.robots.sapien_ur5e.grasp.chord import saucer_chord
from plugins.robots.sapien_ur5e.grasp.handle_end import HANDLE_END_INSET, handle_end
from plugins.robots.sapien_ur5e.grasp.rim import plate_rim, rim_circle
from plugins.robots.sapien_ur5e.grasp.side import side_band
from plugins.robots.sapien_ur5e.grasp.strategies import grasp_groups
from plugins.robots.sapien_ur5e.grasp.top_down import top_down_centre, top_down_grip
from plugins.robots.sapien_ur5e.grasp.utensil import CUTLERY_FINGERTIP_CLEARANCE

W, H, F = 320, 240, 307.5  # the D435i colour intrinsics at half resolution
K = np.array([[F, 0, W / 2], [0, F, H / 2], [0, 0, 1.0]])
EYE = np.array([-0.22, 0.0, 0.62])  # the wrist camera's observation pose
TARGET = np.array([0.03, 0.0, 0.0])


def camera_pose(eye=EYE, target=TARGET) -> np.ndarray:
    """World-from-camera, OpenCV axes (x right, y down, z forward)."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    T = np.eye(4)
    T[:3, :3] = np.stack([right, down, forward], axis=1)
    T[:3, 3] = eye
    return T


def render(surface_points: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """Depth (mm) of the table plane z = 0 plus a point-sampled surface (z-buffer); the surface's box."""
    us, vs = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    rays = np.stack([(us - K[0, 2]) / F, (vs - K[1, 2]) / F, np.ones_like(us)], axis=-1)
    world_dirs = rays @ pose[:3, :3].T
    t = -pose[2, 3] / world_dirs[..., 2]  # ray length factor to the table plane
    depth = t.copy()  # camera z of the plane hit equals t (rays have unit z)
    cam = (surface_points - pose[:3, 3]) @ pose[:3, :3]
    u = np.floor(cam[:, 0] / cam[:, 2] * F + K[0, 2]).astype(int)
    v = np.floor(cam[:, 1] / cam[:, 2] * F + K[1, 2]).astype(int)
    ok = (u >= 0) & (u < W) & (v >= 0) & (v < H)
    u, v, z = u[ok], v[ok], cam[ok, 2]
    order = np.argsort(-z)  # far first, near overwrites
    object_depth = np.full((H, W), np.inf)
    object_depth[v[order], u[order]] = z[order]
    mask = object_depth < depth
    depth = np.where(mask, object_depth, depth)
    ys, xs = np.nonzero(mask)
    bbox = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    return np.round(depth * 1000).astype(np.uint16), bbox


def lathe(radius_of_z, z0: float, z1: float, centre, step: float = 0.0008) -> np.ndarray:
    zs = np.arange(z0, z1, step)
    out = []
    for z in zs:
        r = radius_of_z(z)
        n = max(8, int(2 * np.pi * r / step))
        a = np.linspace(0, 2 * np.pi, n, endpoint=False)
        out.append(np.stack([centre[0] + r * np.cos(a), centre[1] + r * np.sin(a), np.full(n, z)], axis=1))
    return np.concatenate(out)


def bowl_points(centre=(0.05, 0.05), rim=0.07, foot=0.03, height=0.065, wall=0.004) -> np.ndarray:
    outer = lathe(lambda z: foot + (rim - foot) * z / height, 0.0, height, centre)
    inner = lathe(lambda z: foot - wall + (rim - foot) * z / height, 0.006, height, centre)
    return np.concatenate([outer, inner])


def sphere_points(centre=(0.0, -0.1), radius=0.04) -> np.ndarray:
    return lathe(lambda z: np.sqrt(max(radius**2 - (z - radius) ** 2, 0.0)), 0.0, 2 * radius, centre)


def spoon_points(centre=(0.05, 0.15), yaw=0.6, length=0.17, width=0.02, thickness=0.006, step=0.0008) -> np.ndarray:
    s, t, z = np.meshgrid(np.arange(-length / 2, length / 2, step), np.arange(-width / 2, width / 2, step), [thickness])
    axis = np.array([np.cos(yaw), np.sin(yaw)])
    normal = np.array([-axis[1], axis[0]])
    xy = centre + s.reshape(-1, 1) * axis + t.reshape(-1, 1) * normal
    return np.concatenate([xy, z.reshape(-1, 1)], axis=1)


def project(pose: np.ndarray, point: np.ndarray) -> np.ndarray:
    cam = (point - pose[:3, 3]) @ pose[:3, :3]
    return np.array([cam[0] / cam[2] * F + K[0, 2], cam[1] / cam[2] * F + K[1, 2]])


def inside(bbox, uv, margin=0.0) -> bool:
    return bbox[0] - margin <= uv[0] <= bbox[2] + margin and bbox[1] - margin <= uv[1] <= bbox[3] + margin


def grasp(strategy, depth, pose, bbox, category, **kwargs):
    """The first candidate of ``strategy`` for the object in ``bbox``."""
    return strategy(GraspView(category, bbox, depth, K, pose, **kwargs))[0]


def test_bowl_is_taken_from_the_side_with_the_gripper_horizontal():
    pose = camera_pose()
    depth, bbox = render(bowl_points(), pose)
    g = grasp(side_band, depth, pose, bbox, "bowl")
    assert g.kind == "side"
    assert abs(g.approach[2]) < 1e-6 and abs(g.rotation[2, 1]) < 1e-6
    assert np.allclose(g.approach, g.rotation[:, 2])
    # approaching away from the robot's base at x = -0.62
    assert np.dot(g.approach[:2], np.array([0.05, 0.05]) - [-0.62, 0.0]) > 0
    assert 0.04 <= g.position[2] <= 0.065
    assert np.linalg.norm(g.position[:2] - [0.05, 0.05]) < 0.015
    assert g.object_width < 0.13 and g.opening <= 0.14
    assert inside(bbox, project(pose, g.position))
    assert g.top_z == pytest.approx(0.065, abs=0.005)


def test_side_approach_to_a_nested_bowl_is_reported_blocked_by_the_outer_bowl():
    """The fingers of a horizontal approach to the inner bowl would run into the outer bowl's wall."""
    pose = camera_pose()
    centre = (0.05, 0.05)
    outer = bowl_points(centre=centre, rim=0.085, foot=0.045, height=0.07)
    inner = bowl_points(centre=centre, rim=0.062, foot=0.03, height=0.055) + np.array([0.0, 0.0, 0.012])
    depth, _ = render(np.concatenate([outer, inner]), pose)
    _, inner_box = render(inner, pose)
    assert not grasp(side_band, depth, pose, inner_box, "bowl").path_clear
    alone, alone_box = render(bowl_points(centre=centre), pose)
    assert grasp(side_band, alone, pose, alone_box, "bowl").path_clear


def test_a_blocked_side_approach_gives_way_to_the_rim_pinch_on_every_other_attempt(monkeypatch):
    from plugins.robots.sapien_ur5e.grasp import strategies
    from plugins.robots.sapien_ur5e.grasp.candidate import GraspCandidate, frame

    def candidate(kind, path_clear=True):
        rotation = frame(np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0]))
        return GraspCandidate(np.zeros(3), rotation, rotation[:, 2], 0.05, kind, 0.0, 0.05, path_clear=path_clear)

    monkeypatch.setitem(strategies.STRATEGIES, "side_band", lambda view: [candidate("side", path_clear=False)])
    monkeypatch.setitem(strategies.STRATEGIES, "rim_pinch", lambda view: [candidate("rim")])
    table, _ = render(sphere_points(), camera_pose())
    view = GraspView("bowl", (0, 0, 20, 20), table, K, camera_pose())  # nothing but table in the box
    assert [g[0].kind for g in grasp_groups(view, attempt=0)] == ["rim", "side"]
    assert [g[0].kind for g in grasp_groups(view, attempt=1)] == ["side", "rim"]
    # a strategy that finds nothing leaves the others; with none left the reasons come back
    monkeypatch.setitem(strategies.STRATEGIES, "side_band", lambda view: side_band(view))
    assert [g[0].kind for g in grasp_groups(view)] == ["rim"]
    monkeypatch.setitem(strategies.STRATEGIES, "rim_pinch", lambda view: [])
    with pytest.raises(GraspError, match="depth points above the table"):
        grasp_groups(view)


def test_wide_bowl_is_reported_as_not_fitting():
    pose = camera_pose()
    depth, bbox = render(bowl_points(rim=0.09, foot=0.07, height=0.06), pose)
    with pytest.raises(GraspError, match="more than the jaws open"):
        side_band(GraspView("bowl", bbox, depth, K, pose))


def test_apple_is_taken_top_down_at_its_centre():
    pose = camera_pose()
    depth, bbox = render(sphere_points(), pose)
    obs = Observation(rgb=np.zeros((H, W, 3), np.uint8), depth=depth, intrinsics=K, camera_pose=pose)
    g = top_down_centre(GraspView.of(obs, "apple", bbox))[0]
    assert g.kind == "top_down"
    assert g.approach == pytest.approx([0.0, 0.0, -1.0], abs=1e-6)
    # only the camera-facing half of the apple is seen, yet the centre comes out within ~1 cm
    assert np.linalg.norm(g.position[:2] - [0.0, -0.1]) < 0.012
    assert 0.03 <= g.position[2] <= 0.06
    assert 0.07 <= g.opening <= 0.14
    assert g.top_z == pytest.approx(0.08, abs=0.005)
    assert inside(bbox, project(pose, g.position))


def test_spoon_is_closed_on_across_its_principal_axis():
    pose = camera_pose()
    yaw = 0.6
    depth, bbox = render(spoon_points(yaw=yaw), pose)
    g = grasp(top_down_centre, depth, pose, bbox, "spoon")
    assert g.kind == "top_down"
    axis = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    assert abs(np.dot(g.rotation[:, 1], axis)) < 0.1
    assert g.opening < 0.06
    assert g.position[2] == pytest.approx(0.031, abs=0.002)  # fingertips just above the table
    assert inside(bbox, project(pose, g.position))


def test_plate_is_taken_at_its_rim_nearest_the_robot():
    pose = camera_pose()
    centre = (0.05, 0.0)
    plate = np.concatenate([lathe(lambda z: 0.13, 0.0, 0.02, centre), lathe(lambda z: 0.13 - 0.4 * (0.02 - z), 0.005, 0.02, centre, step=0.001)])
    disc = lathe(lambda z: 0.09, 0.005, 0.006, centre)
    depth, bbox = render(np.concatenate([plate, disc]), pose)
    g = grasp(plate_rim, depth, pose, bbox, "plate")
    assert g.kind == "rim"
    assert g.position[0] < centre[0] - 0.08  # the near rim, towards the robot at x = -0.62
    assert g.approach == pytest.approx([0.0, 0.0, -1.0], abs=1e-6)


def test_a_box_with_only_table_in_it_is_rejected():
    pose = camera_pose()
    depth, _ = render(sphere_points(), pose)
    with pytest.raises(GraspError):
        top_down_centre(GraspView("apple", (0, 0, 20, 20), depth, K, pose))


def plate_points(centre=(0.05, 0.0), lift=0.0) -> np.ndarray:
    plate = np.concatenate([lathe(lambda z: 0.13, 0.0, 0.02, centre),
                            lathe(lambda z: 0.13 - 0.4 * (0.02 - z), 0.005, 0.02, centre, step=0.001),
                            lathe(lambda z: 0.09, 0.005, 0.006, centre)])
    return plate + np.array([0.0, 0.0, lift])


def test_plate_rim_grasp_takes_the_bottom_rim_of_a_stack():
    pose = camera_pose()
    depth, bbox = render(plate_points(), pose)
    single = grasp(plate_rim, depth, pose, bbox, "plate")
    assert single.position[2] == pytest.approx(0.031, abs=0.002)  # one plate: fingertips 6 mm above the table
    stack = np.concatenate([plate_points(), plate_points(lift=0.012), plate_points(lift=0.024)])
    depth, bbox = render(stack, pose)
    bottom = grasp(plate_rim, depth, pose, bbox, "plate")
    assert bottom.top_z == pytest.approx(0.044, abs=0.003)
    # grasping a stack's lowest plate carries the stack: the fingertips go to the bottom rim
    assert bottom.position[2] == pytest.approx(single.position[2], abs=0.002)


def knife_points(centre=(0.0, 0.12), yaw=0.4, step=0.0008) -> np.ndarray:
    """A thick handle on the negative half of the axis, a thinner, wider blade on the positive half."""
    axis = np.array([np.cos(yaw), np.sin(yaw)])
    normal = np.array([-axis[1], axis[0]])
    parts = []
    for s0, s1, width, thickness in ((-0.11, -0.01, 0.014, 0.010), (-0.01, 0.11, 0.02, 0.0045)):
        s, t = np.meshgrid(np.arange(s0, s1, step), np.arange(-width / 2, width / 2, step))
        xy = np.asarray(centre) + s.reshape(-1, 1) * axis + t.reshape(-1, 1) * normal
        parts.append(np.concatenate([xy, np.full((len(xy), 1), thickness)], axis=1))
    return np.concatenate(parts)


def test_cutlery_grasp_puts_the_fingertips_at_the_table_at_the_volume_centroid():
    pose = camera_pose()
    centre, yaw = np.array([0.0, 0.12]), 0.4
    depth, bbox = render(knife_points(centre, yaw), pose)
    g = grasp(top_down_grip, depth, pose, bbox, "knife")
    # fingertips at (half a millimetre into) the table: pads that stop above it ride over a 4 mm handle
    assert CUTLERY_FINGERTIP_CLEARANCE <= 0.0
    assert g.position[2] - PAD_HALF_LENGTH == pytest.approx(CUTLERY_FINGERTIP_CLEARANCE, abs=0.002)
    axis = np.array([np.cos(yaw), np.sin(yaw)])
    assert abs(float(np.dot(g.rotation[:2, 1], axis))) < 0.1  # jaws close across the utensil
    # the heavier handle pulls the grip off the footprint's middle towards itself
    along = float(np.dot(g.position[:2] - centre, axis))
    assert -0.03 < along < -0.005
    across = float(np.dot(g.position[:2] - centre, [-axis[1], axis[0]]))
    assert abs(across) < 0.006


def _fruit_in_a_bowl(category: str, offset=(0.0, 0.0), rim=0.07, height=0.05):
    pose = camera_pose()
    centre = np.array([0.05, 0.05])
    fruit = sphere_points(centre=centre + np.asarray(offset), radius=0.035) + np.array([0.0, 0.0, 0.006])
    scene = np.concatenate([bowl_points(centre=tuple(centre), rim=rim, height=height), fruit])
    depth, _ = render(scene, pose)
    _, fruit_box = render(fruit, pose)
    return grasp(top_down_centre, depth, pose, fruit_box, category), centre + np.asarray(offset)


def test_apple_in_a_bowl_is_grasped_alone_with_the_pads_down_to_its_widest_part():
    """The box's corners show the bowl: the jaws open for the apple, not the bowl, and the pads
    go down past the rim to near the apple's equator (z = 0.041): pads stopping above it touch the
    apple with their lower edges and squeeze it out of the grip as it lifts."""
    g, centre = _fruit_in_a_bowl("apple")
    assert np.linalg.norm(g.position[:2] - centre) < 0.012
    assert g.opening < 0.11  # the apple's 70 mm and the jaw margin, not the bowl's width
    fingertips = g.position[2] - 0.025
    assert 0.041 - 0.006 <= fingertips <= 0.076 - 0.034  # about 35 mm under the top, not to the bowl's floor


def test_a_lemon_lying_in_a_bowl_keeps_the_pads_above_the_rim():
    """A lying lemon is widest higher up than an upright apple: its pads stop at the rim."""
    g, _ = _fruit_in_a_bowl("lemon")
    fingertips = g.position[2] - 0.025
    assert fingertips >= 0.05  # above the rim
    assert fingertips < 0.076 - 0.01  # and still below the top


def test_an_apple_against_a_bowls_wall_is_gripped_along_the_wall():
    """The apple leans on the wall towards +x; jaws closing along x would bring a finger down on
    that wall, along y both fingers find room beside the apple and go lower."""
    g, centre = _fruit_in_a_bowl("apple", offset=(0.03, 0.0), rim=0.09, height=0.06)
    closing = g.rotation[:, 1]
    assert abs(closing[1]) > np.cos(np.radians(35.0))
    assert abs(closing[2]) < 1e-6


def test_apple_on_the_table_keeps_the_grip_at_its_middle():
    pose = camera_pose()
    depth, bbox = render(sphere_points(), pose)
    g = grasp(top_down_centre, depth, pose, bbox, "apple")
    # nothing stands around it: the fingertips go below the equator (z = 0.04)
    assert g.position[2] - 0.025 < 0.04


def test_the_robots_own_gripper_in_the_box_is_no_part_of_the_object():
    """At the bottom of the wrist camera's image the robot sees its own fingers, half a metre up."""
    pose = camera_pose()
    centre = (0.05, 0.0)
    depth, bbox = render(plate_points(centre), pose)
    reference = grasp(plate_rim, depth, pose, bbox, "plate")
    fingers = np.stack(np.meshgrid(np.arange(-0.02, 0.02, 0.002), np.arange(-0.02, 0.02, 0.002), [0.0]), -1).reshape(-1, 3)
    fingers += np.array([-0.12, 0.0, 0.45])
    depth_with, _ = render(np.concatenate([plate_points(centre), fingers]), pose)
    assert inside(bbox, project(pose, np.array([-0.12, 0.0, 0.45])))
    g = grasp(plate_rim, depth_with, pose, bbox, "plate")
    assert g.top_z == pytest.approx(reference.top_z, abs=0.003)
    assert g.position[2] == pytest.approx(reference.position[2], abs=0.002)


def plate_with_floor(centre=(0.05, 0.0), lift=0.0, step=0.002) -> np.ndarray:
    xy = np.stack(np.meshgrid(np.arange(-0.09, 0.09, step), np.arange(-0.09, 0.09, step)), -1).reshape(-1, 2)
    xy = xy[np.linalg.norm(xy, axis=1) < 0.09] + np.asarray(centre)
    floor = np.concatenate([xy, np.full((len(xy), 1), 0.006 + lift)], axis=1)
    return np.concatenate([plate_points(centre, lift), floor])


def _default_grip_force() -> float:
    return pytest.importorskip("plugins.robots.sapien_ur5e.ur5e_agent").GRIPPER_FORCE


def test_top_plate_of_a_stack_is_pinched_above_the_plate_under_it_when_nothing_is_carried():
    pose = camera_pose()
    stack = np.concatenate([plate_with_floor(), plate_with_floor(lift=0.012)])
    depth, bbox = render(stack, pose)
    carried = grasp(plate_rim, depth, pose, bbox, "plate", carries=True)
    alone = grasp(plate_rim, depth, pose, bbox, "plate", carries=False)
    top = carried.top_z
    assert top == pytest.approx(0.032, abs=0.003)
    assert carried.position[2] == pytest.approx(0.031, abs=0.002)  # the bottom rim: the stack comes along
    # fingertips above the lower plate's rim (12 mm under the top), below the top plate's
    assert top - 0.012 < alone.position[2] - 0.025 < top
    # the top plate's sloped wall alone is pinched lightly; the stack with the gripper's default
    assert alone.grip_force is not None and alone.grip_force < _default_grip_force() and carried.grip_force is None
    # a lone plate keeps its low rim grasp whatever the action carries: its floor is a plate's floor
    depth, bbox = render(plate_with_floor(), pose)
    lone = grasp(plate_rim, depth, pose, bbox, "plate", carries=False)
    assert lone.position[2] == pytest.approx(0.031, abs=0.002)


def knife_leaning_into_bowl(bowl_centre=(0.1, 0.0), step=0.0008):
    """A knife from the table (x < -0.02) up over the rim of a bowl at ``bowl_centre``, along +x; (knife, bowl) points."""
    s, t = np.meshgrid(np.arange(-0.1, 0.09, step), np.arange(-0.008, 0.008, step))
    s, t = s.reshape(-1), t.reshape(-1)
    rise = np.clip(s + 0.02, 0.0, None) * (0.07 / 0.09)  # flat on the table until x = -0.02, then up to the rim
    knife = np.stack([s, t, 0.004 + rise], axis=1)
    return knife, bowl_points(centre=bowl_centre, rim=0.07, height=0.065)


def test_leaning_knife_is_gripped_where_the_pads_land_on_the_table_not_at_the_bowl():
    pose = camera_pose()
    knife, bowl = knife_leaning_into_bowl()
    depth, _ = render(np.concatenate([knife, bowl]), pose)
    _, bbox = render(knife, pose)
    g = grasp(top_down_grip, depth, pose, bbox, "knife")
    # far from the bowl's rim (x = 0.03), where the knife lies on the table: fingertips at the table
    assert g.position[0] < 0.0
    assert g.position[2] - PAD_HALF_LENGTH == pytest.approx(0.0, abs=0.003)
    assert abs(float(np.dot(g.rotation[:2, 1], [1.0, 0.0]))) < 0.15  # jaws across the knife


def spoon_leaning_in_bowl(bowl_centre=(0.1, 0.0), tilt_deg=30.0, length=0.19, step=0.0008):
    """A utensil with its head on a bowl's floor and its handle rising along +x past the rim into the air.

    Returns (utensil points, bowl points, the handle's high end on its upper surface, face normal)."""
    tilt = np.radians(tilt_deg)
    direction = np.array([np.cos(tilt), 0.0, np.sin(tilt)])
    face = np.array([-np.sin(tilt), 0.0, np.cos(tilt)])
    low_end = np.array([bowl_centre[0] - 0.03, bowl_centre[1], 0.012])
    s, t = np.meshgrid(np.arange(0.0, length, step), np.arange(-0.007, 0.007, step))
    s, t = s.reshape(-1, 1), t.reshape(-1, 1)
    utensil = low_end + s * direction + t * np.array([0.0, 1.0, 0.0])
    return utensil, bowl_points(centre=bowl_centre, rim=0.07, height=0.065), low_end + length * direction, face


def test_a_utensil_leaning_in_a_bowl_is_pinched_across_its_faces_at_its_raised_end():
    pose = camera_pose(eye=np.array([-0.32, 0.0, 0.62]))
    utensil, bowl, high_end, face = spoon_leaning_in_bowl(bowl_centre=(-0.05, 0.0))
    depth, _ = render(np.concatenate([utensil, bowl]), pose)
    _, bbox = render(utensil, pose)
    candidates = handle_end(GraspView("spoon", bbox, depth, K, pose))
    assert candidates and all(c.kind == "handle_end" for c in candidates)
    direction = np.array([np.cos(np.radians(30)), 0.0, np.sin(np.radians(30))])
    expected = high_end - direction * HANDLE_END_INSET
    for c in candidates:
        # on the handle near its end (the mid-plane lies a hair under the seen surface)
        assert np.linalg.norm(c.position - expected) < 0.008
        # the jaws close along the faces' normal; every approach runs square to it
        assert abs(float(c.rotation[:, 1] @ face)) > 0.97
        assert abs(float(c.approach @ face)) < 0.1
    # the first comes in along the handle from its end, downwards
    assert float(candidates[0].approach @ direction) < -0.97


def test_a_utensil_whose_end_rests_on_a_rim_gets_no_handle_end_grasp():
    pose = camera_pose()
    knife, bowl = knife_leaning_into_bowl()
    # the end lies on the rim itself, not above the bowl's inside
    knife = knife[knife[:, 0] < 0.045]
    depth, _ = render(np.concatenate([knife, bowl]), pose)
    _, bbox = render(knife, pose)
    assert handle_end(GraspView("knife", bbox, depth, K, pose)) == []
    # and a plate has no handle
    with pytest.raises(GraspError, match="cutlery"):
        handle_end(GraspView("plate", bbox, depth, K, pose))


def test_a_rim_circle_comes_from_the_visible_arc_of_a_cut_off_bowl():
    angles = np.radians(np.linspace(-60, 60, 200))  # only a third of the rim in sight
    ring = np.stack([0.02 + 0.075 * np.cos(angles), -0.01 + 0.075 * np.sin(angles), np.full(200, 0.064)], axis=1)
    inside = np.array([[0.02, -0.01, 0.01]])
    centre, radius = rim_circle(np.concatenate([ring, inside]), top_z=0.065)
    assert np.allclose(centre, [0.02, -0.01], atol=0.002) and radius == pytest.approx(0.075, abs=0.002)
    assert rim_circle(inside, top_z=0.065) is None


def test_a_box_is_cut_off_by_the_image_border_or_by_the_fingers_just_outside_it():
    from plugins.robots.sapien_ur5e.grasp.candidate import GraspView
    from plugins.robots.sapien_ur5e.grasp.points import cut_off

    def view(bbox, near=None):
        depth = np.full((480, 640), 590, np.uint16)  # the table
        depth[200:260, 300:360] = 540  # an apple
        if near is not None:
            rows, cols = near
            depth[rows, cols] = 140  # a finger, 14 cm from the camera
        return GraspView("apple", bbox, depth, np.eye(3), np.eye(4))

    assert cut_off(view((0.0, 200.0, 60.0, 260.0)))  # at the image's border
    assert not cut_off(view((300.0, 200.0, 360.0, 260.0)))
    assert cut_off(view((300.0, 200.0, 360.0, 260.0), near=(slice(260, 300), slice(280, 400))))  # the fingers below it
    assert not cut_off(view((300.0, 200.0, 360.0, 260.0), near=(slice(300, 480), slice(280, 400))))  # farther off
    assert not cut_off(view((300.0, 200.0, 360.0, 260.0), near=(slice(210, 220), slice(320, 330))))  # inside: its own top


def test_a_side_grasp_holds_the_body_under_a_handle_standing_up_out_of_it():
    # a mug-like vessel 8 cm high with a spoon's handle rising 4 cm above its rim: the jaws
    # go to the body, not to the height band the handle and the rim share
    pose = camera_pose()
    vessel = lathe(lambda z: 0.038, 0.0, 0.08, (0.05, 0.05))
    s = np.arange(0.0, 0.05, 0.0008)
    handle = np.concatenate([np.stack([np.full_like(s, 0.05 + dx), np.full_like(s, 0.03 + dy), 0.07 + s], axis=1)
                             for dx in np.arange(-0.006, 0.006, 0.0008) for dy in (-0.002, 0.0, 0.002)])
    depth, bbox = render(np.concatenate([vessel, handle]), pose)
    g = grasp(side_band, depth, pose, bbox, "mug")
    assert g.kind == "side"
    assert g.top_z > 0.1  # the box's top is the handle's
    assert g.position[2] <= 0.08 - 0.012 + 1e-6


def test_every_grasp_table_gives_every_category_known_strategies():
    from plugins.robots.sapien_ur5e.grasp.strategies import GRASP_TABLES, STRATEGIES
    from plugins.robots.sapien_ur5e.world.tableware import CATEGORIES

    for table in GRASP_TABLES.values():
        assert set(table.rows) == set(CATEGORIES)
        assert all(row and set(row) <= set(STRATEGIES) for row in table.rows.values())


def saucer_points(centre=(0.05, 0.0), rim=0.078, base=0.048, height=0.016) -> np.ndarray:
    outer = lathe(lambda z: base + (rim - base) * z / height, 0.0, height, centre)
    floor = lathe(lambda z: base - 0.005, 0.005, 0.006, centre)
    return np.concatenate([outer, floor])


def test_saucer_is_taken_across_its_far_chord_with_the_pads_outside_the_rim():
    pose = camera_pose()
    centre = np.array([0.05, 0.0])
    depth, bbox = render(saucer_points(tuple(centre)), pose)
    g = grasp(saucer_chord, depth, pose, bbox, "saucer", carries=False)
    assert g.kind == "chord"
    assert g.opening == pytest.approx(0.14)
    assert g.position[0] > centre[0] + 0.03  # beyond the centre, away from the robot at x = -0.62
    assert abs(g.rotation[0, 1]) < 0.1  # the jaws close along the rim's tangent there
    # the open pads' corners nearest the centre pass outside the rim
    corner = g.position[:2] + 0.07 * np.abs(g.rotation[:2, 1]) - 0.011 * np.array([1.0, 0.0])
    assert np.linalg.norm(corner - centre) > 0.078
    assert g.position[2] == pytest.approx(0.027, abs=0.002)  # fingertips under the rim
    # the oblique contacts: a light squeeze, the default one pushes the saucer out of the jaws
    assert g.grip_force is not None and g.grip_force < _default_grip_force()


def test_a_loaded_saucer_gets_the_same_chord_and_a_rim_much_wider_than_the_stroke_none():
    pose = camera_pose()
    depth, bbox = render(saucer_points(), pose)
    loaded = saucer_chord(GraspView("saucer", bbox, depth, K, pose, carries=True))
    alone = saucer_chord(GraspView("saucer", bbox, depth, K, pose, carries=False))
    # the pads come down outside the rim, clear of a cup standing on it, and the rim pinch
    # took the cup alone off the saucer
    assert loaded and np.allclose(loaded[0].position, alone[0].position)
    depth, bbox = render(saucer_points(rim=0.1, base=0.06), pose)
    assert saucer_chord(GraspView("saucer", bbox, depth, K, pose, carries=False)) == []


def test_a_saucer_the_image_cuts_off_is_taken_at_the_chord_its_visible_rim_arc_gives(monkeypatch):
    from plugins.robots.sapien_ur5e.grasp import chord

    pose = camera_pose()
    depth, bbox = render(saucer_points(), pose)
    whole = grasp(saucer_chord, depth, pose, bbox, "saucer", carries=False)
    # the image ends a third of the way into the saucer's box (cropping rows keeps the intrinsics)
    rows = bbox[1] + (bbox[3] - bbox[1]) // 3
    cut = grasp(saucer_chord, depth[:rows], pose, (bbox[0], bbox[1], bbox[2], rows), "saucer", carries=False)
    assert abs(float(cut.rotation[:2, 1] @ whole.rotation[:2, 1])) > 0.99  # the same chord's direction
    # with the whole saucer's clearance the arc gives the whole saucer's chord; with its own
    # (the arc's radius is nearer the rim's edge than a whole saucer's footprint) one nearer the centre
    monkeypatch.setattr(chord, "RIM_CLEARANCE_CUT_OFF", chord.RIM_CLEARANCE)
    same = grasp(saucer_chord, depth[:rows], pose, (bbox[0], bbox[1], bbox[2], rows), "saucer", carries=False)
    assert np.linalg.norm(same.position[:2] - whole.position[:2]) < 0.006
    centre = np.array([0.05, 0.0])  # saucer_points()'s
    assert np.linalg.norm(cut.position[:2] - centre) < np.linalg.norm(same.position[:2] - centre) - 0.005


def test_a_lemon_or_bread_lying_on_the_table_is_pinched_higher_than_an_upright_apple():
    """Pads as deep as an upright fruit's meet a lying body low on its flank and squeeze it out
    sideways as they close: lemons and rolls of bread are taken higher up, still under their top."""
    pose = camera_pose()
    depth, bbox = render(sphere_points(), pose)
    apple = grasp(top_down_centre, depth, pose, bbox, "apple")
    for category in ("lemon", "bread"):
        lying = grasp(top_down_centre, depth, pose, bbox, category)
        assert lying.position[2] - apple.position[2] > 0.009
        assert lying.position[2] - 0.025 < lying.top_z - 0.01  # the pads still reach below the top
        assert np.allclose(lying.position[:2], apple.position[:2])
