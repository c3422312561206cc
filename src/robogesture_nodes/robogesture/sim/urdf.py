"""URDF of the G1 upper body + BrainCo hands: the same model as the MJCF, for ROS tools (TF, RViz).

Generated from ``config/robot.yaml`` through the MJCF generator's body list (``expand_bodies``), so
the two descriptions cannot drift apart; the file is committed (``description/g1_brainco.urdf``,
installed with the package and into ``share/robogesture_nodes/description/``) and a test checks it
equals the generator output and that its forward kinematics match MuJoCo's.

    python -m robogesture.sim.urdf --write     # regenerate after editing robot.yaml
    python -m robogesture.sim.urdf --check     # exit 1 if the committed file is stale

Mapping (docs/ROBOT_MODEL.md, "URDF"): one ``<link>`` per MJCF body, same names; the pelvis is the
root (the MJCF fixes it 0.793 m above the world origin; that transform is not part of the URDF).
Each MJCF hinge becomes a revolute joint named ``<config name>_joint`` (Unitree's G1 convention,
e.g. ``left_shoulder_pitch_joint``) with the body's pos/quat as origin, the same axis and the
robot.yaml limits (lower, upper, velocity, effort); revolute joints are listed in config order. A
body without a hinge (the hand bases) hangs on a fixed joint ``<body>_joint``. Couplings are not
written as ``<mimic>``: every joint is its own DoF, as in the MJCF and on /joint_states.
Geometry: MJCF box half-sizes -> full sizes, cylinder half-length -> length, spheres as they are.
URDF has no capsule: a capsule becomes a cylinder plus a sphere at each end (the same solid), in
both ``<visual>`` and ``<collision>``. Visual-only MJCF geoms (part ``visual``) get a ``<visual>``
only. Inertials are MuJoCo's own: the generated MJCF is compiled and each body's mass, centre of
mass and inertia tensor (in the body frame) are written as they are.
"""

from __future__ import annotations

import copy
import math
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from robogesture.robot import RobotConfig
from robogesture.sim.description import MATERIALS, expand_bodies, generate_mjcf, generated_file_main
from robogesture.sim.description import _fmt as _fmt7

ROBOT_NAME = "g1_brainco"
# a link that the MJCF gives no mass (other than the root) gets this inertial, so that tools which
# drop massless links (Gazebo) keep it; none does today
DEFAULT_MASS = 1e-3
DEFAULT_INERTIA = 1e-7


def urdf_path() -> Path:
    """The committed URDF inside the installed package."""
    return Path(__file__).resolve().parent / "description" / "g1_brainco.urdf"


def _fmt(values) -> str:
    """Numbers as in the MJCF (7 significant digits), with float noise below 1e-12 written as 0."""
    if isinstance(values, (int, float)):
        values = [values]
    return _fmt7([0.0 if abs(float(v)) < 1e-12 else float(v) for v in values])


def joint_name(name: str) -> str:
    """URDF name of a fixed joint for body ``name``; revolute joints use ``cfg.ros_joint_names``."""
    return f"{name}_joint"


# ---------------------------------------------------------------------------------------------- rotations
def quat_to_matrix(q) -> np.ndarray:
    """Rotation matrix of quaternion (w, x, y, z) (normalised first, like MuJoCo does)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_rpy(R: np.ndarray) -> list[float]:
    """URDF roll, pitch, yaw of ``R`` = Rz(yaw) @ Ry(pitch) @ Rx(roll) (fixed axes x, then y, then z).

    At pitch = +-pi/2 (gimbal lock) only roll -/+ yaw is defined: yaw is set to 0 and roll carries it.
    """
    cos_pitch = math.hypot(R[0, 0], R[1, 0])
    pitch = math.atan2(-R[2, 0], cos_pitch)
    if cos_pitch < 1e-9:
        return [math.atan2(-R[1, 2], R[1, 1]), pitch, 0.0]
    return [math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])]


def quat_to_rpy(q) -> list[float]:
    return matrix_to_rpy(quat_to_matrix(q))


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking +z onto unit vector ``direction`` (the shortest one)."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, direction)
    s, c = np.linalg.norm(axis), float(direction @ z)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])  # pi about x
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


# ---------------------------------------------------------------------------------------------- geometry
def _primitives(g: dict) -> list[tuple[str, ET.Element, list[float], list[float]]]:
    """URDF (name, <geometry>, xyz, rpy) pieces for MJCF geom ``g``: one, or three for a capsule."""
    kind, size = g["type"], g["size"]
    if "fromto" in g:
        a, b = np.array(g["fromto"][:3], float), np.array(g["fromto"][3:], float)
        pos, R = (a + b) / 2, _z_to((b - a) / np.linalg.norm(b - a))
        half = float(np.linalg.norm(b - a)) / 2
    else:
        pos = np.array(g.get("pos", [0, 0, 0]), float)
        R = quat_to_matrix(g["quat"]) if "quat" in g else np.eye(3)
        half = float(size[1]) if len(size) > 1 else 0.0
    xyz, rpy = list(pos), matrix_to_rpy(R)
    geometry = ET.Element("geometry")
    if kind == "box":
        ET.SubElement(geometry, "box", size=_fmt([2 * s for s in size]))
    elif kind == "sphere":
        ET.SubElement(geometry, "sphere", radius=_fmt(size[0]))
    elif kind in ("cylinder", "capsule"):
        ET.SubElement(geometry, "cylinder", radius=_fmt(size[0]), length=_fmt(2 * half))
    else:
        raise ValueError(f"geom {g['name']}: unsupported type {kind!r}")
    pieces = [(g["name"], geometry, xyz, rpy)]
    if kind == "capsule":  # URDF has no capsule: cylinder + the two end spheres
        for end, sign in (("end0", -1.0), ("end1", 1.0)):
            sphere = ET.Element("geometry")
            ET.SubElement(sphere, "sphere", radius=_fmt(size[0]))
            pieces.append((f"{g['name']}_{end}", sphere, list(pos + sign * half * R[:, 2]), [0.0, 0.0, 0.0]))
    return pieces


def _origin(parent: ET.Element, xyz, rpy) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))


def _inertials(mjcf: str) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """Body name -> (mass, centre of mass, 3x3 inertia about it in the body frame), from MuJoCo."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(mjcf)
    out = {}
    for b in range(1, m.nbody):
        R = quat_to_matrix(m.body_iquat[b])
        out[m.body(b).name] = (float(m.body_mass[b]), m.body_ipos[b].copy(), R @ np.diag(m.body_inertia[b]) @ R.T)
    return out


def _inertia_attrs(inertia: np.ndarray) -> dict[str, str]:
    """ixx .. izz, with rounding noise of the principal-axes round trip written as 0."""
    tiny = 1e-9 * float(np.trace(inertia))
    names = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2), "izz": (2, 2)}
    return {k: _fmt(0.0 if abs(inertia[i, j]) <= tiny else inertia[i, j]) for k, (i, j) in names.items()}


# ---------------------------------------------------------------------------------------------- URDF
def generate_urdf(cfg: RobotConfig) -> str:
    """The URDF text for ``cfg`` (deterministic: same config and MuJoCo version, same bytes)."""
    bodies = expand_bodies(cfg)
    by_joint = {b["joint"]: b for b in bodies if "joint" in b}
    missing = [j for j in cfg.joint_names if j not in by_joint]
    if missing:
        raise ValueError(f"description has no body for joints {missing}")
    roots = [b["name"] for b in bodies if b["parent"] == "world"]
    if len(roots) != 1:
        raise ValueError(f"a URDF needs exactly one body on the world, got {roots}")
    inertials = _inertials(generate_mjcf(cfg))

    robot = ET.Element("robot", name=ROBOT_NAME)
    for mname, (rgba, _spec, _shin) in MATERIALS.items():
        ET.SubElement(ET.SubElement(robot, "material", name=mname), "color", rgba=rgba)

    for body in bodies:
        link = ET.SubElement(robot, "link", name=body["name"])
        mass, com, inertia = inertials[body["name"]]
        if mass > 0:
            inertial = ET.SubElement(link, "inertial")
            _origin(inertial, com, [0, 0, 0])
            ET.SubElement(inertial, "mass", value=_fmt(mass))
            ET.SubElement(inertial, "inertia", _inertia_attrs(inertia))
        elif body["name"] not in roots:
            link.append(ET.Comment(" massless in the MJCF: a small default inertial "))
            inertial = ET.SubElement(link, "inertial")
            _origin(inertial, [0, 0, 0], [0, 0, 0])
            ET.SubElement(inertial, "mass", value=_fmt(DEFAULT_MASS))
            ET.SubElement(inertial, "inertia", _inertia_attrs(np.eye(3) * DEFAULT_INERTIA))
        # the root (pelvis) is fixed and massless: no inertial (KDL warns about one on the root link)
        for g in body.get("geoms", []):
            for name, geometry, xyz, rpy in _primitives(g):
                visual = ET.SubElement(link, "visual", name=name)
                _origin(visual, xyz, rpy)
                visual.append(geometry)
                ET.SubElement(visual, "material", name=g.get("mat", "white"))
                if g["part"] != "visual":
                    collision = ET.SubElement(link, "collision", name=name)
                    _origin(collision, xyz, rpy)
                    collision.append(copy.deepcopy(geometry))

    def joint(body: dict, name: str, kind: str) -> ET.Element:
        el = ET.SubElement(robot, "joint", name=name, type=kind)
        _origin(el, body.get("pos", [0, 0, 0]), quat_to_rpy(body["quat"]) if "quat" in body else [0, 0, 0])
        ET.SubElement(el, "parent", link=body["parent"])
        ET.SubElement(el, "child", link=body["name"])
        return el

    for i, name in enumerate(cfg.joint_names):  # revolute joints in config (action-vector) order
        el = joint(by_joint[name], cfg.ros_joint_names[i], "revolute")
        ET.SubElement(el, "axis", xyz=_fmt(by_joint[name].get("axis", [0, 0, 1])))
        ET.SubElement(
            el,
            "limit",
            lower=_fmt(cfg.lower[i]),
            upper=_fmt(cfg.upper[i]),
            effort=_fmt(cfg.effort[i]),
            velocity=_fmt(cfg.vel_limit[i]),
        )
    for body in bodies:
        if "joint" not in body and body["name"] not in roots:
            joint(body, joint_name(body["name"]), "fixed")

    ET.indent(robot, space="  ")
    header = (
        '<?xml version="1.0"?>\n'
        # no double hyphen inside an XML comment: "python -m robogesture.sim.urdf --write" is not allowed
        "<!-- GENERATED by robogesture.sim.urdf (write mode) from config/robot.yaml: the same bodies as the\n"
        "     MJCF g1_brainco.xml. Do not edit by hand: edit robot.yaml and regenerate (see\n"
        "     docs/ROBOT_MODEL.md). Root: pelvis (0.793 m above the floor in the MJCF). URDF has no capsule:\n"
        "     each MJCF capsule is a cylinder plus two end spheres (<name>, <name>_end0, <name>_end1). -->\n"
    )
    return header + ET.tostring(robot, encoding="unicode") + "\n"


def main(argv: list[str] | None = None) -> int:
    return generated_file_main("python -m robogesture.sim.urdf", "URDF", generate_urdf, urdf_path(), argv)


if __name__ == "__main__":
    sys.exit(main())
