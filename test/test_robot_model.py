"""The robot description: config <-> MJCF agreement, physics sanity, independent FK, collision set."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from robogesture.collision import CollisionGroup, CollisionModel
from robogesture.robot import RobotConfig, RobotConfigError
from robogesture.sim import description

ARM = ["shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw"]
HAND = [
    "thumb_metacarpal",
    "thumb_proximal",
    "thumb_distal",
    "thumb_tip",
    "index_proximal",
    "index_distal",
    "middle_proximal",
    "middle_distal",
    "ring_proximal",
    "ring_distal",
    "pinky_proximal",
    "pinky_distal",
]
EXPECTED_ORDER = (
    ["waist_yaw", "waist_roll", "waist_pitch"]
    + [f"left_{j}" for j in ARM]
    + [f"right_{j}" for j in ARM]
    + [f"left_{j}" for j in HAND]
    + [f"right_{j}" for j in HAND]
)


@pytest.fixture(scope="module")
def cfg() -> RobotConfig:
    return RobotConfig.load()


@pytest.fixture(scope="module")
def robot(cfg):
    return cfg.mujoco_model()


@pytest.fixture(scope="module")
def collision(cfg, robot) -> CollisionModel:
    return CollisionModel(cfg, robot)


def pose(cfg, base=None, **joints) -> np.ndarray:
    q = (cfg.rest if base is None else base).copy()
    for name, value in joints.items():
        q[cfg.index(name)] = value
    return q


# ------------------------------------------------------------------------------------ config <-> MJCF
def test_joint_order_and_groups(cfg):
    assert list(cfg.joint_names) == EXPECTED_ORDER
    assert cfg.dim == 41
    assert list(cfg.upper_body_indices) == list(range(17))
    assert list(cfg.hand_indices) == list(range(17, 41))
    assert [cfg.groups[i] for i in cfg.indices("left_hand")] == ["left_hand"] * 12


def test_facts_limits_in_config(cfg):
    # a few values typed from the facts table
    assert cfg.lower[cfg.index("left_shoulder_roll")] == -1.5882
    assert cfg.upper[cfg.index("left_shoulder_roll")] == 2.2515
    assert (cfg.lower[cfg.index("right_shoulder_roll")], cfg.upper[cfg.index("right_shoulder_roll")]) == (
        -2.2515,
        1.5882,
    )
    assert cfg.vel_limit[cfg.index("left_wrist_yaw")] == 22
    assert cfg.effort[cfg.index("waist_yaw")] == 88
    assert cfg.upper[cfg.index("left_index_distal")] == 1.693
    # right arm: roll/yaw (x/z axes) mirrored, pitch (y) identical, everything else equal
    for j in ARM:
        li, ri = cfg.index(f"left_{j}"), cfg.index(f"right_{j}")
        if j.endswith(("roll", "yaw")):
            assert (cfg.lower[ri], cfg.upper[ri]) == (-cfg.upper[li], -cfg.lower[li])
            assert cfg.rest[ri] == -cfg.rest[li]
        else:
            assert (cfg.lower[ri], cfg.upper[ri], cfg.rest[ri]) == (cfg.lower[li], cfg.upper[li], cfg.rest[li])
        for arr in (cfg.vel_limit, cfg.effort, cfg.kp, cfg.kd):
            assert arr[ri] == arr[li]
    for j in HAND:  # positive = closing on both hands: identical tables
        li, ri = cfg.index(f"left_{j}"), cfg.index(f"right_{j}")
        for arr in (cfg.lower, cfg.upper, cfg.rest, cfg.vel_limit, cfg.kp, cfg.kd, cfg.effort):
            assert arr[ri] == arr[li]


def test_mjcf_matches_config(cfg, robot):
    m = robot.model
    assert m.nq == m.nv == m.nu == 41
    # actuators in config order, named like the joints, driving them, ctrlrange = effort
    assert [m.actuator(i).name for i in range(m.nu)] == list(cfg.joint_names)
    for i, name in enumerate(cfg.joint_names):
        jid = robot.joint_ids[i]
        assert m.joint(jid).name == name
        assert m.actuator_trnid[i, 0] == jid
        np.testing.assert_allclose(m.jnt_range[jid], [cfg.lower[i], cfg.upper[i]], atol=1e-6)
        assert m.jnt_limited[jid]
        np.testing.assert_allclose(m.actuator_ctrlrange[i], [-cfg.effort[i], cfg.effort[i]], atol=1e-6)
        np.testing.assert_allclose(m.jnt_actfrcrange[jid], [-cfg.effort[i], cfg.effort[i]], atol=1e-6)
        vel, kp, kd, rest = m.jnt_user[jid]
        np.testing.assert_allclose(
            [vel, kp, kd, rest], [cfg.vel_limit[i], cfg.kp[i], cfg.kd[i], cfg.rest[i]], atol=1e-6
        )
    assert m.opt.timestep == pytest.approx(0.002)
    # fixed base: no free joint
    assert not np.any(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE)
    # MuJoCo's own contact generation never fires on the robot
    assert not np.any(m.geom_contype) and not np.any(m.geom_conaffinity)


def test_committed_mjcf_is_generator_output(cfg):
    assert description.model_path().is_file()
    assert description.model_path().read_text() == description.generate_mjcf(cfg), (
        "committed MJCF is stale: run python -m robogesture.sim.description --write"
    )


def test_loads_and_simulates_without_warnings(cfg, capfd):
    model = mujoco.MjModel.from_xml_path(str(description.model_path()))
    out, err = capfd.readouterr()
    assert "warning" not in (out + err).lower()
    robot = cfg.mujoco_model()
    m, d = robot.model, mujoco.MjData(robot.model)
    assert model.nbody == m.nbody
    robot.set_q(d, cfg.rest)
    for _ in range(500):  # 1 s of PD hold at rest with full gains
        q, dq = d.qpos[robot.qpos_index], d.qvel[robot.dof_index]
        d.ctrl[:] = np.clip(cfg.kp * (cfg.rest - q) - cfg.kd * dq, -cfg.effort, cfg.effort)
        mujoco.mj_step(m, d)
    assert all(d.warning[i].number == 0 for i in range(len(d.warning)))
    assert np.all(np.isfinite(d.qpos))


def test_pd_tracking_30fps_targets(cfg, robot):
    """Config gains (plus gravity feed-forward) track a gesture-like 30 fps trajectory at 500 Hz."""
    m, d = robot.model, mujoco.MjData(robot.model)
    t = np.arange(0, 2, 1 / 30)
    hand = np.isin(np.arange(cfg.dim), cfg.hand_indices)
    # every joint at once: arms/waist 0.25 rad at 0.5 Hz, fingers 0.3-0.7 rad at 0.5 Hz
    amp = np.where(hand, np.maximum(0.3, 0.25 * (cfg.upper - cfg.lower)), 0.25)
    amp = np.minimum(amp, np.minimum(cfg.rest - cfg.lower, cfg.upper - cfg.rest) + np.where(hand, 0.3, 0.0))
    phase = np.random.default_rng(0).uniform(0, 2 * np.pi, cfg.dim)
    Q = cfg.clip(cfg.rest + amp * (np.sin(2 * np.pi * 0.5 * t[:, None] + phase) - np.sin(phase)))
    robot.set_q(d, Q[0])
    mujoco.mj_forward(m, d)
    errs = []
    steps_per_frame = int(round(1 / 30 / m.opt.timestep))
    for k in range(len(t) - 1):
        dqt = (Q[k + 1] - Q[k]) * 30
        for s in range(steps_per_frame):  # linear interpolation between frames
            qt = Q[k] + (s / steps_per_frame) * (Q[k + 1] - Q[k])
            q, dq = d.qpos[robot.qpos_index], d.qvel[robot.dof_index]
            tau = cfg.kp * (qt - q) + cfg.kd * (dqt - dq) + d.qfrc_bias[robot.dof_index]
            d.ctrl[:] = np.clip(tau, -cfg.effort, cfg.effort)
            mujoco.mj_step(m, d)
        errs.append(np.abs(d.qpos[robot.qpos_index] - Q[k + 1]))
    err = np.array(errs)
    assert np.all(np.isfinite(err))
    up, hd = err[:, cfg.upper_body_indices], err[:, cfg.hand_indices]
    print(f"tracking: upper max {up.max():.4f} rms {np.sqrt((up**2).mean()):.4f}; hand max {hd.max():.4f}")
    assert np.sqrt((up**2).mean()) < 0.02 and up.max() < 0.1
    assert hd.max() < 0.02


# ------------------------------------------------------------------------------------ independent FK
# Numbers typed from shared/robot/G1_BRAINCO_FACTS.md; finger/thumb frame rotations from
# docs/ROBOT_MODEL.md (ours). Nothing here is read from robot.yaml.
X, Y, Z = np.eye(3)
ARM_CHAIN = [  # (joint suffix, pos in parent, quat wxyz, axis)
    ("shoulder_pitch", (0.0039563, 0.10022, 0.24778), (0.990264, 0.139201, 1.4e-5, -9.9e-5), Y),
    ("shoulder_roll", (0, 0.038, -0.013831), (0.990268, -0.139172, 0, 0), X),
    ("shoulder_yaw", (0, 0.00624, -0.1032), (1, 0, 0, 0), Z),
    ("elbow", (0.015783, 0, -0.080518), (1, 0, 0, 0), Y),
    ("wrist_roll", (0.100, 0.00188791, -0.010), (1, 0, 0, 0), X),
    ("wrist_pitch", (0.038, 0, 0), (1, 0, 0, 0), Y),
    ("wrist_yaw", (0.046, 0, 0), (1, 0, 0, 0), Z),
]
HAND_BASE = np.array([0.0591, 0, 0])
FINGERS = {  # knuckle pos in hand base, proximal length, distal-to-tip length
    "index": ((0.14, 0.0021, 0.0296), 0.032, 0.0374),
    "middle": ((0.1441, 0.0046, 0.0101), 0.037, 0.0423),
    "ring": ((0.1431, 0.0047, -0.01), 0.035, 0.0413),
    "pinky": ((0.1378, 0.0024, -0.0294), 0.029, 0.0345),
}
# finger frame: local x = hand -y, local y = hand -z (flexion axis), local z = hand +x (phalanx)
R_FINGER = np.column_stack([-Y, -Z, X])
# thumb proximal frame at zero: x = hand +y (flexion axis), y = 40 deg above hand x, z = y rotated -90
_A = np.deg2rad(40.0)
R_THUMB_PROX = np.column_stack([Y, np.cos(_A) * X + np.sin(_A) * Z, np.sin(_A) * X - np.cos(_A) * Z])
THUMB_TIP_SEGMENT = 0.014  # ours: nail segment after the facts' tip joint
MIRROR = np.diag([1.0, -1.0, 1.0])


def quat_to_mat(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rot(axis, angle) -> np.ndarray:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def step(T, pos, R_body, axis, angle):
    """Child frame = parent frame * translate(pos) * R_body * rot(axis, angle)."""
    p, R = T
    return p + R @ np.asarray(pos, float), R @ R_body @ rot(axis, angle)


def hand_local_points(q: dict[str, float], side: str) -> dict[str, np.ndarray]:
    """Fingertip positions in the LEFT hand-base frame for the hand joint angles of ``side``."""
    out = {}
    base = (np.zeros(3), np.eye(3))
    for f, (knuckle, l1, l2) in FINGERS.items():
        T = step(base, knuckle, R_FINGER, Y, q[f"{side}_{f}_proximal"])
        T = step(T, (0, 0, l1), np.eye(3), Y, q[f"{side}_{f}_distal"])
        out[f] = T[0] + T[1] @ np.array([0, 0, l2])
    T = step(base, (0.0869, -0.0045, 0.019), R_FINGER, Z, q[f"{side}_thumb_metacarpal"])
    T = step(T, (0, -0.0142, 0), R_FINGER.T @ R_THUMB_PROX, X, q[f"{side}_thumb_proximal"])
    T = step(T, (0, 0.052, 0), np.eye(3), X, q[f"{side}_thumb_distal"])
    T = step(T, (0, 0.0265, -0.0018), np.eye(3), X, q[f"{side}_thumb_tip"])
    out["thumb"] = T[0] + T[1] @ np.array([0, THUMB_TIP_SEGMENT, 0])
    return out


def fk_reference(q: dict[str, float]) -> dict[str, np.ndarray]:
    """Wrist_yaw origins and fingertips relative to the pelvis frame."""
    T = (np.zeros(3), np.eye(3))
    T = step(T, (0, 0, 0), np.eye(3), Z, q["waist_yaw"])
    T = step(T, (-0.0039635, 0, 0.044), np.eye(3), X, q["waist_roll"])
    torso = step(T, (0, 0, 0), np.eye(3), Y, q["waist_pitch"])
    out = {}
    for side in ("left", "right"):
        T = torso
        for name, pos, quat, axis in ARM_CHAIN:
            pos, quat = np.array(pos, float), np.array(quat, float)
            if side == "right":  # facts: mirror y; quaternion x (and z) terms change sign; same axes
                pos = MIRROR @ pos
                quat = quat * np.array([1, -1, 1, -1])
                if name == "shoulder_pitch":
                    pos[1] = -0.10021
            T = step(T, pos, quat_to_mat(quat), axis, q[f"{side}_{name}"])
        out[f"{side}_wrist_yaw_link"] = T[0]
        p_hand, R_hand = T[0] + T[1] @ HAND_BASE, T[1]
        S = np.eye(3) if side == "left" else MIRROR  # right hand = mirror image, positive closes
        for f, p in hand_local_points(q, side).items():
            out[f"{side}_{f}_fingertip"] = p_hand + R_hand @ (S @ p)
    return out


def test_fk_matches_independent_reference(cfg, robot):
    m, d = robot.model, mujoco.MjData(robot.model)
    rng = np.random.default_rng(0)
    poses = [np.zeros(cfg.dim), cfg.rest.copy()] + [rng.uniform(cfg.lower, cfg.upper) for _ in range(5)]
    worst = 0.0
    for q in poses:
        robot.set_q(d, q)
        mujoco.mj_kinematics(m, d)
        pelvis_p, pelvis_R = d.body("pelvis").xpos, d.body("pelvis").xmat.reshape(3, 3)
        ref = fk_reference(dict(zip(cfg.joint_names, q)))
        assert len(ref) == 12
        for name, p_ref in ref.items():
            world = d.body(name).xpos if name.endswith("_link") else d.site(name).xpos
            p_mj = pelvis_R.T @ (world - pelvis_p)
            err = np.linalg.norm(p_mj - p_ref)
            worst = max(worst, err)
            assert err < 2e-3, f"{name}: MuJoCo {p_mj} vs reference {p_ref} ({err * 1e3:.2f} mm)"
    print(f"worst FK error {worst * 1e3:.4f} mm")


def test_hands_are_mirror_images_and_close_toward_palm(cfg, robot):
    m, d = robot.model, mujoco.MjData(robot.model)
    q = pose(cfg, left_index_proximal=1.2, right_index_proximal=1.2, left_index_distal=1.0, right_index_distal=1.0)
    robot.set_q(d, q)
    mujoco.mj_kinematics(m, d)
    for side, palm_dir in (("left", -1.0), ("right", 1.0)):
        hb = d.body(f"{side}_hand_base")
        tip_local = hb.xmat.reshape(3, 3).T @ (d.site(f"{side}_index_fingertip").xpos - hb.xpos)
        assert tip_local[1] * palm_dir > 0.02  # curled toward the palm side (left -y, right +y)


# ------------------------------------------------------------------------------------ couplings
def test_hand_couplings(cfg):
    by_joint = {c.joint: c for c in cfg.couplings}
    for side in ("left", "right"):
        assert by_joint[f"{side}_thumb_distal"].of == f"{side}_thumb_proximal"
        assert by_joint[f"{side}_thumb_distal"].ratio == 1.0
        assert by_joint[f"{side}_thumb_tip"].ratio == 0.5
        for f in ("index", "middle", "ring", "pinky"):
            c = by_joint[f"{side}_{f}_distal"]
            assert (c.of, c.ratio) == (f"{side}_{f}_proximal", 1.155)
        # 12 joints, 6 follow: the 6 drivers are the BrainCo channels
        hand = [cfg.joint_names[i] for i in cfg.indices(f"{side}_hand")]
        assert len([j for j in hand if j not in by_joint]) == 6
    for c in cfg.couplings:
        i, k = cfg.index(c.joint), cfg.index(c.of)
        assert cfg.groups[i] == cfg.groups[k]
        assert c.ratio * cfg.upper[k] == pytest.approx(cfg.upper[i], abs=1e-3)  # ranges agree
        assert cfg.vel_limit[i] >= c.ratio * cfg.vel_limit[k] - 1e-9
        assert cfg.rest[i] == pytest.approx(c.ratio * cfg.rest[k], abs=1e-9)
    q = cfg.apply_coupling(pose(cfg, left_index_proximal=1.0, left_index_distal=0.0))
    assert q[cfg.index("left_index_distal")] == pytest.approx(1.155)


def test_clip_and_validation(cfg):
    q = cfg.upper + 1.0
    q[0] = np.nan
    c = cfg.clip(q)
    assert np.all(c <= cfg.upper) and c[0] == cfg.rest[0]
    with pytest.raises(ValueError):
        cfg.clip(np.zeros(40))

    def changed(**kw):
        return dataclasses.replace(cfg, **kw)

    with pytest.raises(RobotConfigError, match="41"):
        changed(joint_names=cfg.joint_names[:-1])
    lower = cfg.lower.copy()
    lower[5] = cfg.upper[5] + 0.1
    with pytest.raises(RobotConfigError, match="lower"):
        changed(lower=lower)
    rest = cfg.rest.copy()
    rest[3] = cfg.upper[3] + 0.5
    with pytest.raises(RobotConfigError, match="rest"):
        changed(rest=rest)
    bad = (*cfg.couplings[:-1], dataclasses.replace(cfg.couplings[-1], of="no_such_joint"))
    with pytest.raises(RobotConfigError, match="unknown joint"):
        changed(couplings=bad)


# ------------------------------------------------------------------------------------ collision set
def test_pair_set_and_rest_pose_is_contact_free(cfg, collision):
    counts = collision.group_counts()
    print(f"pairs {len(collision)} {counts} excluded {collision.excluded}")
    assert all(n > 0 for n in counts.values())
    names = {(p.name1, p.name2) for p in collision.pairs} | {(p.name2, p.name1) for p in collision.pairs}
    assert ("torso_chest", "left_upper_arm") in names  # arm vs torso is checked
    assert ("left_shoulder_roll_housing", "torso_chest") not in names  # facts: excluded
    assert ("left_index_proximal", "left_index_distal") not in names  # parent-child
    for p in collision.pairs:
        assert p.geom1 != p.geom2
        both = {collision.model.geom_user[p.geom1, 0], collision.model.geom_user[p.geom2, 0]}
        expected = (
            CollisionGroup.FINGER_FINGER
            if both == {3}
            else CollisionGroup.FINGER_HAND
            if both == {2, 3}
            else CollisionGroup.OTHER
        )
        assert p.group == expected
    d = collision.distances_at(cfg.rest)
    assert d.min() > collision.dist_th
    assert not collision.in_collision(cfg.rest)


def test_broadphase_agrees_with_exact_distances(cfg, collision):
    rng = np.random.default_rng(1)
    m = collision.model
    for _ in range(5):
        q = rng.uniform(cfg.lower, cfg.upper)
        d, fromto = collision.distances_at(q, points=True)
        for k in range(0, len(collision), 7):
            exact = mujoco.mj_geomDistance(
                m, collision.data, int(collision.geom1[k]), int(collision.geom2[k]), 1.0, None
            )
            assert d[k] == pytest.approx(min(exact, collision.margin), abs=1e-6)
            if exact < collision.margin:
                assert np.linalg.norm(fromto[k, 3:] - fromto[k, :3]) == pytest.approx(abs(exact), abs=1e-5)


def test_parallel_finger_pruning_is_safe(cfg, collision):
    """Pruned same-hand finger pairs never come closer than dist_th (parallel flexion planes)."""
    m, data = collision.model, collision.data
    finger_geoms = {
        m.geom(g).name: g
        for g in range(m.ngeom)
        if m.geom(g).name.startswith("left_") and m.geom(g).name.split("_")[1] in ("index", "middle", "ring", "pinky")
    }
    pruned = [(a, b) for a in finger_geoms for b in finger_geoms if a < b and a.split("_")[1] != b.split("_")[1]]
    assert len(pruned) == 24
    rng = np.random.default_rng(2)
    lo, hi = cfg.lower, cfg.upper
    closest = np.inf
    for _ in range(100):
        collision.forward(rng.uniform(lo, hi))
        for a, b in pruned:
            closest = min(closest, mujoco.mj_geomDistance(m, data, finger_geoms[a], finger_geoms[b], 0.1, None))
    assert closest > cfg.collision.dist_th


def test_constructed_collisions_are_found_in_the_right_group(cfg, collision):
    def worst(q, group):
        d = collision.distances_at(q)
        sel = collision.groups == group
        k = np.flatnonzero(sel)[np.argmin(d[sel])]
        return d[k], collision.pairs[k]

    # left arm adducted into the torso
    d, p = worst(pose(cfg, left_shoulder_roll=-0.6), CollisionGroup.OTHER)
    assert d < cfg.collision.contact_threshold and "torso" in p.name1 + p.name2
    assert collision.in_collision(pose(cfg, left_shoulder_roll=-0.6))
    # thumb opposed and flexed into the curled index finger
    q = pose(
        cfg,
        right_index_proximal=1.4661,
        right_index_distal=1.693,
        right_thumb_metacarpal=1.5184,
        right_thumb_proximal=0.5,
        right_thumb_distal=0.5,
        right_thumb_tip=0.25,
    )
    d, p = worst(q, CollisionGroup.FINGER_FINGER)
    assert d < 0 and {p.name1.split("_")[1], p.name2.split("_")[1]} == {"thumb", "index"}
    # thumb fully flexed across the palm
    q = pose(
        cfg, left_thumb_metacarpal=0.0, left_thumb_proximal=1.0472, left_thumb_distal=1.0472, left_thumb_tip=0.5236
    )
    d, p = worst(q, CollisionGroup.FINGER_HAND)
    assert d < 0 and "palm" in p.name1 + p.name2
