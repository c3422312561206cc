"""The URDF: committed = generator output, joint names and limits = robot.yaml, FK = MuJoCo's."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from robogesture.robot import RobotConfig
from robogesture.sim import urdf

FK_RANDOM_POSES = 20  # random poses within limits, plus the zero and rest poses
FK_TOL = 1e-3  # m


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


@pytest.fixture(scope="module")
def root() -> ET.Element:
    return ET.parse(urdf.urdf_path()).getroot()


@pytest.fixture(scope="module")
def robot(cfg):
    return cfg.mujoco_model()


def test_committed_urdf_is_generator_output(cfg):
    assert urdf.urdf_path().is_file()
    assert urdf.urdf_path().read_text() == urdf.generate_urdf(cfg), (
        "committed URDF is stale: run python -m robogesture.sim.urdf --write"
    )


def test_joint_names_and_limits_match_config(cfg, root):
    assert root.tag == "robot" and root.get("name") == "g1_brainco"
    revolute = [j for j in root.findall("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in revolute] == list(cfg.ros_joint_names)
    assert cfg.ros_joint_names[3] == cfg.joint_names[3] + "_joint"  # Unitree's names, robot.yaml ros_joint_suffix
    for i, j in enumerate(revolute):
        lim = j.find("limit")
        got = [float(lim.get(k)) for k in ("lower", "upper", "velocity", "effort")]
        assert got == [cfg.lower[i], cfg.upper[i], cfg.vel_limit[i], cfg.effort[i]], j.get("name")
    others = {j.get("type") for j in root.findall("joint")} - {"revolute"}
    assert others <= {"fixed"}


def test_same_tree_and_masses_as_mjcf(root, robot):
    m = robot.model
    links = [link.get("name") for link in root.findall("link")]
    assert links == [m.body(b).name for b in range(1, m.nbody)]
    parent = {j.find("child").get("link"): j.find("parent").get("link") for j in root.findall("joint")}
    assert set(parent) == set(links) - {"pelvis"}  # one joint per link but the root: a tree
    for b in range(2, m.nbody):
        assert parent[m.body(b).name] == m.body(m.body_parentid[b]).name
    for link in root.findall("link"):
        mass = link.find("inertial/mass")
        assert (0.0 if mass is None else float(mass.get("value"))) == pytest.approx(m.body(link.get("name")).mass[0])
    # every MJCF collision geom (geom_user 1-3) has a URDF collision element of the same name
    collisions = {c.get("name") for c in root.iter("collision")}
    checked = {m.geom(g).name for g in range(m.ngeom) if m.geom_user[g, 0] > 0}
    assert checked <= collisions


# ------------------------------------------------------------------------------------ forward kinematics
def rpy_matrix(rpy) -> np.ndarray:
    """URDF rpy: Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    r, p, y = rpy
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def axis_angle(axis, angle) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def urdf_fk(root: ET.Element, q: dict[str, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Link name -> (position, rotation) in the root link's frame, for joint angles ``q`` (by URDF name)."""

    def vec(el, key):
        return np.array([float(v) for v in el.get(key, "0 0 0").split()])

    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def frame(link: str):
        if link not in frames:
            j = by_child.get(link)
            if j is None:  # the root
                frames[link] = (np.zeros(3), np.eye(3))
            else:
                p_parent, R_parent = frame(j.find("parent").get("link"))
                origin = j.find("origin")
                p = p_parent + R_parent @ vec(origin, "xyz")
                R = R_parent @ rpy_matrix(vec(origin, "rpy"))
                if j.get("type") == "revolute":
                    R = R @ axis_angle(vec(j.find("axis"), "xyz"), q[j.get("name")])
                frames[link] = (p, R)
        return frames[link]

    for link in root.findall("link"):
        frame(link.get("name"))
    return frames


def test_fk_matches_mujoco(cfg, root, robot):
    """Every link frame (and the fingertip / palm sites on them) in the pelvis frame, URDF vs MuJoCo."""
    m, d = robot.model, mujoco.MjData(robot.model)
    rng = np.random.default_rng(0)
    poses = [np.zeros(cfg.dim), cfg.rest.copy()] + [rng.uniform(cfg.lower, cfg.upper) for _ in range(FK_RANDOM_POSES)]
    hands = [f"{s}_hand_base" for s in ("left", "right")]
    tips = [m.site(s).name for s in range(m.nsite) if m.site(s).name.endswith("_fingertip")]
    tip_links = {m.body(m.site_bodyid[s]).name for s in range(m.nsite) if m.site(s).name.endswith("_fingertip")}
    assert len(tips) == 10 and len(tip_links) == 10
    worst = {"hand/palm": 0.0, "fingertip bodies": 0.0, "fingertip sites": 0.0, "all links": 0.0}
    worst_rot = 0.0
    for q in poses:
        robot.set_q(d, q)
        mujoco.mj_kinematics(m, d)
        p0, R0 = d.body("pelvis").xpos, d.body("pelvis").xmat.reshape(3, 3)
        fk = urdf_fk(root, dict(zip(cfg.ros_joint_names, q)))
        for b in range(1, m.nbody):
            name = m.body(b).name
            p_mj = R0.T @ (d.xpos[b] - p0)
            R_mj = R0.T @ d.xmat[b].reshape(3, 3)
            p, R = fk[name]
            err = float(np.linalg.norm(p - p_mj))
            assert err < FK_TOL, f"{name}: URDF {p} vs MuJoCo {p_mj} ({err * 1e3:.3f} mm)"
            worst["all links"] = max(worst["all links"], err)
            if name in hands:
                worst["hand/palm"] = max(worst["hand/palm"], err)
            if name in tip_links:
                worst["fingertip bodies"] = max(worst["fingertip bodies"], err)
            angle = np.arccos(np.clip((np.trace(R.T @ R_mj) - 1) / 2, -1, 1))
            worst_rot = max(worst_rot, angle)
            assert angle < 1e-4, f"{name}: orientation differs by {angle:.2e} rad"
        for s in tips + [f"{side}_palm_center" for side in ("left", "right")]:
            p, R = fk[m.body(m.site(s).bodyid[0]).name]
            p_site = p + R @ m.site(s).pos
            err = float(np.linalg.norm(p_site - R0.T @ (d.site(s).xpos - p0)))
            assert err < FK_TOL, f"site {s}: {err * 1e3:.3f} mm"
            key = "fingertip sites" if s in tips else "hand/palm"
            worst[key] = max(worst[key], err)
    errors = ", ".join(f"{k} {v * 1e3:.2e}" for k, v in worst.items())
    print(
        f"URDF vs MuJoCo FK over {len(poses)} poses: max position error (mm) {errors}; "
        f"max rotation error {worst_rot:.2e} rad"
    )


def test_capsule_is_cylinder_plus_end_spheres(root):
    link = root.find("link[@name='left_elbow_link']")
    parts = {c.get("name"): c for c in link.findall("collision")}
    assert {"left_forearm", "left_forearm_end0", "left_forearm_end1"} <= set(parts)
    length = float(parts["left_forearm"].find("geometry/cylinder").get("length"))
    assert length == pytest.approx(np.linalg.norm([0.1, 0.00188791, -0.01]), abs=1e-6)
    end1 = np.array([float(v) for v in parts["left_forearm_end1"].find("origin").get("xyz").split()])
    assert end1 == pytest.approx([0.1, 0.00188791, -0.01], abs=1e-6)
    assert float(parts["left_forearm_end0"].find("geometry/sphere").get("radius")) == 0.03
    box = root.find("link[@name='left_hand_base']/collision[@name='left_palm']/geometry/box")
    assert [float(v) for v in box.get("size").split()] == pytest.approx([0.132, 0.029, 0.078])


def test_quat_to_rpy_round_trip():
    rng = np.random.default_rng(3)
    quats = list(rng.normal(size=(50, 4)))
    s = np.sqrt(0.5)
    quats += [[s, 0, s, 0], [s, 0, -s, 0], [0.5, 0.5, 0.5, 0.5], [0.5, -0.5, -0.5, 0.5], [0, 0, 0, 1], [1, 0, 0, 0]]
    for q in quats:  # includes pitch = +-pi/2 (gimbal lock)
        assert rpy_matrix(urdf.quat_to_rpy(q)) == pytest.approx(urdf.quat_to_matrix(q), abs=1e-9), q
