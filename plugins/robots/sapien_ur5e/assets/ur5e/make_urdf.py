"""Writes the UR5e + simplified 140 mm gripper URDFs and the planner's SRDF.

Run ``python make_urdf.py`` in this folder after changing a number; the
generated files are committed so that nothing is built at run time.

Kinematics: Universal Robots' published DH parameters for the UR5e.  Every
URDF link frame i is the DH frame i-1 rotated by joint i about its z axis,
so joint i's origin is the fixed part ``Tz(d) Tx(a) Rx(alpha)`` of DH row
i-1 and every arm joint turns about z; ``tool0`` is DH frame 6 (the flange).

Masses: UR's published link masses (ur_description's UR5e physical
parameters); inertias are those of solid cylinders of the drawn size.
Limits: UR5e datasheet, every joint +-360 deg and 180 deg/s except the elbow
(+-180 deg; the physical joint would turn further but the arm hits itself).
Efforts: 150 N m for the size-3 joints (base, shoulder, elbow), 28 N m for
the size-1 wrists.

The gripper is a simplified Robotiq 2F-140: two parallel prismatic jaws
(each 0..70 mm, 140 mm stroke) instead of the real four-bar linkage, so the
fingertips stay at a constant height and move straight.  Each jaw carries a
rubber pad.  The wrist camera is a RealSense D435i-like RGB-D mount.
"""

from __future__ import annotations

import math
from pathlib import Path

HERE = Path(__file__).resolve().parent
NAME = "ur5e_2f140"

# UR5e DH: (d, a, alpha) per joint
DH = [
    (0.1625, 0.0, math.pi / 2),
    (0.0, -0.425, 0.0),
    (0.0, -0.3922, 0.0),
    (0.1333, 0.0, math.pi / 2),
    (0.0997, 0.0, -math.pi / 2),
    (0.0996, 0.0, 0.0),
]
ARM_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]
ARM_LINKS = ["shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link"]
MASSES = {"base_link": 4.0, "shoulder_link": 3.761, "upper_arm_link": 8.058, "forearm_link": 2.846,
          "wrist_1_link": 1.37, "wrist_2_link": 1.3, "wrist_3_link": 0.365}
EFFORT = [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]
VELOCITY = math.pi  # rad/s, every joint (UR5e datasheet: 180 deg/s)
SIM_LIMITS = [2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi]
# mplib 0.1.1 wraps IK solutions into [lower, lower + 2 pi): with -2 pi limits every
# angle would come back negative, so the planning model keeps one turn per joint
PLANNING_LIMITS = [math.pi] * 6

TCP_Z = 0.180  # flange to the centre of the finger pads
FINGER_STROKE = 0.070  # per jaw
GRIPPER_BODY_MASS = 0.925
FINGER_MASS = 0.05

# (link, geometry, xyz, rpy); cylinders are along local z as URDF defines them
ROT_X = (0.0, math.pi / 2, 0.0)  # turns a URDF cylinder to lie along x
ROT_Y = (math.pi / 2, 0.0, 0.0)  # ... along y
GEOMETRY = {
    "base_link": [("cyl", 0.075, 0.09, (0, 0, 0.045), (0, 0, 0))],
    "shoulder_link": [("cyl", 0.06, 0.10, (0, 0, 0.12), (0, 0, 0)),
                      ("cyl", 0.06, 0.13, (0, -0.07, 0.1625), ROT_Y)],
    "upper_arm_link": [("cyl", 0.06, 0.13, (0, 0, 0.07), (0, 0, 0)),
                       ("cyl", 0.045, 0.33, (-0.2125, 0, 0.138), ROT_X),
                       ("cyl", 0.05, 0.15, (-0.425, 0, 0.075), (0, 0, 0))],
    "forearm_link": [("cyl", 0.038, 0.32, (-0.196, 0, 0.007), ROT_X),
                     ("cyl", 0.04, 0.085, (-0.3922, 0, 0.0425), (0, 0, 0))],
    "wrist_1_link": [("cyl", 0.04, 0.09, (0, 0, 0.115), (0, 0, 0))],
    "wrist_2_link": [("cyl", 0.04, 0.09, (0, 0, 0.085), (0, 0, 0))],
    "wrist_3_link": [("cyl", 0.04, 0.045, (0, 0, 0.075), (0, 0, 0))],
}


def _f(values) -> str:
    return " ".join(f"{v:.10g}" for v in values)


def _cylinder_inertia(mass: float, radius: float, length: float) -> tuple[float, float, float]:
    side = mass * (3 * radius**2 + length**2) / 12
    return side, side, mass * radius**2 / 2


def _box_inertia(mass: float, half) -> tuple[float, float, float]:
    x, y, z = (2 * h for h in half)
    return mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12


def _inertial(mass: float, xyz, inertia) -> str:
    ixx, iyy, izz = inertia
    return (f'    <inertial><origin xyz="{_f(xyz)}" rpy="0 0 0"/><mass value="{mass:.6g}"/>'
            f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{iyy:.6g}" iyz="0" izz="{izz:.6g}"/></inertial>\n')


def _shape(kind: str, size, xyz, rpy, material: str) -> str:
    geometry = (f'<cylinder radius="{size[0]:.6g}" length="{size[1]:.6g}"/>' if kind == "cyl"
                else f'<box size="{_f(2 * h for h in size)}"/>')
    origin = f'<origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>'
    return (f'    <visual>{origin}<geometry>{geometry}</geometry><material name="{material}"/></visual>\n'
            f'    <collision>{origin}<geometry>{geometry}</geometry></collision>\n')


def _arm_link(name: str) -> str:
    shapes = GEOMETRY[name]
    # mass on the biggest piece: a good enough centre of mass for PD tracking with gravity compensated
    big = max(shapes, key=lambda s: s[1] ** 2 * s[2])
    out = f'  <link name="{name}">\n'
    side, _, axial = _cylinder_inertia(MASSES[name], big[1], big[2])
    inertia = {ROT_X: (axial, side, side), ROT_Y: (side, axial, side)}.get(big[4], (side, side, axial))
    out += _inertial(MASSES[name], big[3], inertia)
    for _, r, length, xyz, rpy in shapes:
        out += _shape("cyl", (r, length), xyz, rpy, "ur_grey" if name != "wrist_3_link" else "ur_dark")
    return out + "  </link>\n"


def _joint(name: str, kind: str, parent: str, child: str, xyz, rpy, axis=None, limit=None) -> str:
    out = f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/><child link="{child}"/>\n'
    out += f'    <origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>\n'
    if axis is not None:
        out += f'    <axis xyz="{_f(axis)}"/>\n'
    if limit is not None:
        lower, upper, effort, velocity = limit
        out += f'    <limit lower="{lower:.8g}" upper="{upper:.8g}" effort="{effort:g}" velocity="{velocity:.8g}"/>\n'
    return out + "  </joint>\n"


def urdf(limits) -> str:
    out = [f'<?xml version="1.0"?>\n<!-- generated by make_urdf.py: UR5e (UR DH kinematics, primitive geometry) with a\n'
           f'     simplified two-jaw prismatic model of the Robotiq 2F-140 (140 mm stroke) and a D435i-like wrist camera -->\n'
           f'<robot name="{NAME}">\n',
           '  <material name="ur_grey"><color rgba="0.75 0.77 0.8 1"/></material>\n',
           '  <material name="ur_dark"><color rgba="0.2 0.22 0.25 1"/></material>\n',
           '  <material name="gripper_black"><color rgba="0.12 0.12 0.12 1"/></material>\n',
           '  <material name="pad_rubber"><color rgba="0.05 0.05 0.05 1"/></material>\n',
           '  <material name="camera_grey"><color rgba="0.3 0.3 0.32 1"/></material>\n']
    out.append(_arm_link("base_link"))
    parent = "base_link"
    previous = (0.0, 0.0, 0.0)  # the fixed part of the previous DH row: d, a, alpha
    for k, (joint, link) in enumerate(zip(ARM_JOINTS, ARM_LINKS)):
        out.append(_arm_link(link))
        d, a, alpha = previous
        out.append(_joint(joint, "revolute", parent, link, (a, 0, d), (alpha, 0, 0), (0, 0, 1),
                          (-limits[k], limits[k], EFFORT[k], VELOCITY)))
        parent, previous = link, DH[k]
    d, a, alpha = previous
    out.append('  <link name="tool0"/>\n')
    out.append(_joint("flange_joint", "fixed", parent, "tool0", (a, 0, d), (alpha, 0, 0)))

    # gripper body: coupling and housing; the jaws close along the flange's y axis
    body_half = (0.035, 0.075, 0.055)
    body = '  <link name="gripper_base">\n'
    body += _inertial(GRIPPER_BODY_MASS, (0, 0, 0.07), _box_inertia(GRIPPER_BODY_MASS, body_half))
    body += _shape("cyl", (0.04, 0.015), (0, 0, 0.0075), (0, 0, 0), "gripper_black")
    body += _shape("box", body_half, (0, 0, 0.015 + body_half[2]), (0, 0, 0), "gripper_black")
    out.append(body + "  </link>\n")
    out.append(_joint("gripper_mount_joint", "fixed", "tool0", "gripper_base", (0, 0, 0), (0, 0, 0)))
    finger_top = 0.015 + 2 * body_half[2]  # 0.125
    finger_len = 0.08
    pad_len = 0.05
    for side, sign in (("left", 1.0), ("right", -1.0)):
        # finger frame at the pad's gripping face; q = 0: faces meet on the tool axis
        finger_half = (0.011, 0.007, finger_len / 2)
        pad_half = (0.011, 0.002, pad_len / 2)
        link = f'  <link name="{side}_finger">\n'
        link += _inertial(FINGER_MASS, (0, sign * 0.009, finger_top + finger_len / 2), _box_inertia(FINGER_MASS, finger_half))
        link += _shape("box", finger_half, (0, sign * (0.004 + finger_half[1]), finger_top + finger_len / 2), (0, 0, 0), "gripper_black")
        out.append(link + "  </link>\n")
        pad = f'  <link name="{side}_pad">\n'
        pad += _inertial(0.005, (0, sign * pad_half[1], TCP_Z), _box_inertia(0.005, pad_half))
        pad += _shape("box", pad_half, (0, sign * pad_half[1], TCP_Z), (0, 0, 0), "pad_rubber")
        out.append(pad + "  </link>\n")
        out.append(_joint(f"{side}_finger_joint", "prismatic", "gripper_base", f"{side}_finger", (0, 0, 0), (0, 0, 0),
                          (0, sign, 0), (0.0, FINGER_STROKE, 100.0, 0.15)))
        out.append(_joint(f"{side}_pad_joint", "fixed", f"{side}_finger", f"{side}_pad", (0, 0, 0), (0, 0, 0)))
    out.append('  <link name="tcp"/>\n')
    out.append(_joint("tcp_joint", "fixed", "gripper_base", "tcp", (0, 0, TCP_Z), (0, 0, 0)))

    # D435i on the gripper's -x side, looking along the approach (flange z) axis.
    # camera_link uses SAPIEN's camera axes (x forward, y left, z up); the
    # optical frame below it is OpenCV's (x right, y down, z forward).
    housing = '  <link name="camera_link">\n'
    housing += _inertial(0.072, (0, 0, 0), _box_inertia(0.072, (0.0125, 0.045, 0.0125)))
    housing += _shape("box", (0.0125, 0.045, 0.0125), (-0.0125, 0, 0), (0, 0, 0), "camera_grey")
    out.append(housing + "  </link>\n")
    out.append(_joint("camera_mount_joint", "fixed", "tool0", "camera_link", (-0.0625, 0, 0.06), (0, -math.pi / 2, 0)))
    out.append('  <link name="camera_color_optical_frame"/>\n')
    out.append(_joint("camera_optical_joint", "fixed", "camera_link", "camera_color_optical_frame", (0, 0, 0),
                      (-math.pi / 2, 0, -math.pi / 2)))
    out.append("</robot>\n")
    return "".join(out)


def srdf() -> str:
    """Link pairs the planner never checks: neighbours on the chain and parts of one rigid gripper."""
    chain = ["base_link"] + ARM_LINKS
    pairs = [(chain[k], chain[k + 1], "Adjacent") for k in range(len(chain) - 1)]
    pairs += [("base_link", "upper_arm_link", "Never"), ("wrist_1_link", "wrist_3_link", "Never"),
              ("wrist_2_link", "wrist_3_link", "Adjacent"), ("wrist_1_link", "wrist_2_link", "Adjacent")]
    gripper = ["wrist_3_link", "gripper_base", "left_finger", "right_finger", "left_pad", "right_pad", "camera_link"]
    for i in range(len(gripper)):
        for j in range(i + 1, len(gripper)):
            pairs.append((gripper[i], gripper[j], "Adjacent"))
    for link in ("wrist_2_link", "wrist_1_link"):
        pairs.append((link, "gripper_base", "Never"))
        pairs.append((link, "camera_link", "Never"))
    seen = set()
    lines = [f'<?xml version="1.0"?>\n<!-- generated by make_urdf.py: collision pairs the mplib planner ignores -->\n<robot name="{NAME}">\n']
    for a, b, reason in pairs:
        key = tuple(sorted((a, b)))
        if key in seen:
            continue
        seen.add(key)
        lines.append(f'  <disable_collisions link1="{a}" link2="{b}" reason="{reason}"/>\n')
    lines.append("</robot>\n")
    return "".join(lines)


def main() -> None:
    (HERE / f"{NAME}.urdf").write_text(urdf(SIM_LIMITS))
    (HERE / f"{NAME}_planning.urdf").write_text(urdf(PLANNING_LIMITS))
    # not "<name>.srdf": SAPIEN's URDF loader would read it for the simulated robot too
    (HERE / f"{NAME}_mplib.srdf").write_text(srdf())


if __name__ == "__main__":
    main()
