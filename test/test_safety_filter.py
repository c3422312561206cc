"""The MPC safety filter (robogesture.safety) on the real MuJoCo model with the real OSQP solver.

Every trajectory is built here: a hand sweeping through the torso, forearms crossing, fingers
curling into the opposed thumb, a start deep in collision, a collision-free wave, NaN/Inf and
out-of-limit references. The Col metric (safety.metrics) is the evaluation's own function.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robogesture.collision import CollisionModel
from robogesture.safety import (
    FilterConfig,
    FilterConfigError,
    SafetyFilter,
    collision_fraction,
    collision_frames,
    limit_violations,
    min_distances,
)
from robogesture.safety.filter import HOLD, NONFINITE_REF, SOFT
from robogesture.safety.linearization import CollisionLinearizer

VEL_TOL = 1e-9  # rad: numeric slack allowed on the velocity / position limits


@pytest.fixture(scope="module")
def collision() -> CollisionModel:
    return CollisionModel()


@pytest.fixture(scope="module")
def cfg(collision):
    return collision.cfg


@pytest.fixture(scope="module")
def filt(collision) -> SafetyFilter:
    return SafetyFilter(collision=collision)


def pose(cfg, base=None, **joints) -> np.ndarray:
    q = (cfg.rest if base is None else base).copy()
    for name, value in joints.items():
        q[cfg.index(name)] = value
    return q


def there_and_back(a: np.ndarray, b: np.ndarray, frames: int, dwell: float = 0.4) -> np.ndarray:
    """a -> b with a smoothstep, stay at b, then back to a."""
    t = np.linspace(0.0, 1.0, frames)
    ramp = (1.0 - dwell) / 2
    s = np.clip(np.minimum(t / ramp, (1.0 - t) / ramp), 0.0, 1.0)
    s = s * s * (3 - 2 * s)
    return a + s[:, None] * (b - a)


def sweep_through_torso(cfg, frames: int = 90) -> np.ndarray:
    outside = pose(cfg, left_shoulder_pitch=-0.3, left_shoulder_roll=0.3, left_elbow=1.5)
    inside = pose(cfg, left_shoulder_pitch=-0.3, left_shoulder_roll=-1.2, left_shoulder_yaw=0.5, left_elbow=1.5)
    return there_and_back(outside, inside, frames)


def arms_crossing(cfg, frames: int = 90) -> np.ndarray:
    apart = pose(
        cfg,
        left_shoulder_pitch=-1.0,
        left_shoulder_roll=0.4,
        left_elbow=1.2,
        right_shoulder_pitch=-1.0,
        right_shoulder_roll=-0.4,
        right_elbow=1.2,
    )
    crossed = pose(
        cfg,
        left_shoulder_pitch=-1.0,
        left_shoulder_roll=-0.3,
        left_shoulder_yaw=-0.3,
        left_elbow=1.5,
        right_shoulder_pitch=-1.0,
        right_shoulder_roll=0.3,
        right_shoulder_yaw=0.3,
        right_elbow=1.5,
    )
    return there_and_back(apart, crossed, frames)


def fingers_closing(cfg, frames: int = 90) -> np.ndarray:
    """Thumbs opposed, index and middle fingers curl fully into them (coupled hand poses)."""
    thumbs = {f"{s}_thumb_{j}": v for s in ("left", "right") for j, v in (("metacarpal", 1.25), ("proximal", 0.25))}
    curled = {f"{s}_{f}_proximal": 1.4 for s in ("left", "right") for f in ("index", "middle")}
    hand_open = cfg.apply_coupling(pose(cfg, **thumbs))
    hand_closed = cfg.apply_coupling(pose(cfg, **thumbs, **curled))
    return there_and_back(hand_open, hand_closed, frames, dwell=0.5)


def gentle_wave(cfg, frames: int = 150) -> np.ndarray:
    t = np.arange(frames) / cfg.fps
    Q = np.repeat(cfg.rest[None], frames, axis=0)
    Q[:, cfg.index("right_shoulder_pitch")] = -0.6 + 0.25 * np.sin(2 * np.pi * 0.5 * t)
    Q[:, cfg.index("right_shoulder_roll")] = -0.4 + 0.15 * np.sin(2 * np.pi * 0.5 * t + 1.0)
    Q[:, cfg.index("right_elbow")] = 1.0 + 0.3 * np.sin(2 * np.pi * 1.0 * t)
    Q[:, cfg.index("right_index_proximal")] = 0.3 + 0.2 * np.sin(2 * np.pi * 0.7 * t)
    Q[:, cfg.index("left_wrist_pitch")] = 0.2 * np.sin(2 * np.pi * 0.4 * t)
    return cfg.apply_coupling(Q)


def assert_within_limits(cfg, Q_safe: np.ndarray, q_start: np.ndarray) -> None:
    assert np.all(np.isfinite(Q_safe))
    v = limit_violations(Q_safe, cfg, q_start=q_start, tol=VEL_TOL)
    assert v.position == 0 and v.velocity == 0 and v.nonfinite == 0, v


# ------------------------------------------------------------------------------------ linear model
def test_distance_gradients_match_mj_jac_and_finite_differences(collision, cfg):
    lin_model = CollisionLinearizer(collision)
    q = sweep_through_torso(cfg)[30]  # arm pressing into the chest: penetrating and separated pairs
    lin = lin_model.at(q)
    pairs = np.flatnonzero((lin.dist < 0.04) & (np.abs(lin.dist) > 1e-4))
    assert (lin.dist[pairs] < 0).sum() >= 2 and (lin.dist[pairs] > 0).sum() >= 5
    grads = lin_model.gradients(lin, pairs)
    m, d = collision.model, lin_model.data
    mujoco.mj_comPos(m, d)  # mj_jac needs the com-based quantities
    for g, k in zip(grads, pairs):
        p1, p2 = lin.fromto[k, :3], lin.fromto[k, 3:]
        n = np.sign(lin.dist[k]) * (p2 - p1) / np.linalg.norm(p2 - p1)
        j1, j2 = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jac(m, d, j1, None, p1, collision.body1[k])
        mujoco.mj_jac(m, d, j2, None, p2, collision.body2[k])
        np.testing.assert_allclose(g, (n @ (j2 - j1))[collision.robot.dof_index], atol=1e-9)
    # and the distance really changes that way (capsule pairs: smooth distance functions)
    capsule = mujoco.mjtGeom.mjGEOM_CAPSULE
    smooth = [
        i
        for i, k in enumerate(pairs)
        if m.geom_type[collision.geom1[k]] == capsule and m.geom_type[collision.geom2[k]] == capsule
    ]
    assert len(smooth) >= 3
    eps = 1e-6
    for i in smooth:
        k = pairs[i]
        fd = [
            (collision.distances_at(q + eps * e)[k] - collision.distances_at(q - eps * e)[k]) / (2 * eps)
            for e in np.eye(cfg.dim)
        ]
        np.testing.assert_allclose(grads[i], fd, atol=1e-5)


# ------------------------------------------------------------------------------------ collisions
@pytest.mark.parametrize("scenario", [sweep_through_torso, arms_crossing, fingers_closing])
def test_colliding_motion_becomes_collision_free(filt, collision, cfg, scenario):
    Q_ref = scenario(cfg)
    before = collision_frames(Q_ref, collision)
    assert before.mean() > 0.6, f"{scenario.__name__}: the raw motion must collide on most frames"
    Q_safe, report = filt.filter_trajectory(Q_ref)
    assert collision_fraction(Q_safe, collision) == 0.0
    assert min_distances(Q_safe, collision).min() >= 0.0  # never even touching-through
    assert_within_limits(cfg, Q_safe, Q_ref[0])
    assert report.n_frames == len(Q_ref) and report.collision_frames_after == 0
    assert HOLD not in report.fallback_counts
    # it deviates only where it must: away from contact it returns onto the reference
    assert np.abs(Q_safe[-1] - Q_ref[-1]).max() < 1e-3
    deviation = np.abs(Q_safe - Q_ref).max(axis=1)
    assert deviation[before].mean() > 3 * deviation[~before].mean()


def test_start_in_collision_moves_out(filt, collision, cfg):
    inside = pose(cfg, left_shoulder_pitch=-0.3, left_shoulder_roll=-1.2, left_shoulder_yaw=0.5, left_elbow=1.5)
    d_start = collision.distances_at(inside).min()
    assert d_start < -0.05
    Q_ref = np.repeat(inside[None], 20, axis=0)  # the reference stays inside the torso
    Q_safe, report = filt.filter_trajectory(Q_ref, q0=inside)
    d = min_distances(Q_safe, collision)
    assert d[0] > d_start  # the first step already climbs out
    assert collision_frames(Q_safe, collision).sum() <= 2
    assert np.all(d[3:] >= 0.0)
    assert_within_limits(cfg, Q_safe, inside)
    assert report.frames[0].min_dist_before == pytest.approx(d_start)


def test_collision_free_reference_passes_through(filt, collision, cfg):
    Q_ref = gentle_wave(cfg)
    assert collision_fraction(Q_ref, collision) == 0.0
    Q_safe, report = filt.filter_trajectory(Q_ref)
    assert np.abs(Q_safe[1:] - Q_ref[1:]).max() < 1e-3
    assert report.status_counts == {"ok": report.n_frames}
    assert not report.fallback_counts


# ------------------------------------------------------------------------------------ never fails hard
def test_nonfinite_reference_never_leaks(filt, collision, cfg):
    Q_ref = sweep_through_torso(cfg, 60)
    Q_ref[10, 3] = np.nan
    Q_ref[11, [4, 20]] = np.inf
    Q_ref[12, 5] = -np.inf
    Q_ref[46:49] = np.nan  # whole frames, while the arm moves back out
    Q_safe, report = filt.filter_trajectory(Q_ref)
    assert np.all(np.isfinite(Q_safe))
    assert_within_limits(cfg, Q_safe, cfg.clip(Q_ref[0]))
    assert collision_fraction(Q_safe, collision) == 0.0
    flagged = [r.frame for r in report.frames if NONFINITE_REF in r.fallbacks]
    assert flagged == [10, 11, 12, 46, 47, 48]
    assert report.frames[11].nonfinite_joints == 2
    # no reference: it tracks its last output (W3's momentum term moves it by a hair)
    assert np.abs(Q_safe[47] - Q_safe[46]).max() < 2e-3 < np.abs(Q_ref[50] - Q_ref[49]).max()
    # a reference that starts with NaN starts from the rest pose for those joints
    Q_ref2 = gentle_wave(cfg, 10)
    Q_ref2[0, :5] = np.nan
    Q_safe2, _ = filt.filter_trajectory(Q_ref2)
    np.testing.assert_allclose(Q_safe2[0, :5], cfg.rest[:5])
    assert np.all(np.isfinite(Q_safe2))


def test_limits_and_velocity_never_exceeded(filt, collision, cfg):
    rng = np.random.default_rng(7)
    # jumps far beyond the joint limits and far faster than the velocity limits
    Q_ref = cfg.rest + rng.uniform(-4.0, 4.0, (40, cfg.dim)) * (cfg.upper - cfg.lower)
    Q_safe, _ = filt.filter_trajectory(Q_ref, q0=cfg.rest)
    assert_within_limits(cfg, Q_safe, cfg.rest)
    assert collision_frames(Q_safe, collision).sum() == 0
    # the velocity bound is actually reached (the check is not vacuous)
    steps = np.abs(np.diff(np.vstack([cfg.rest, Q_safe]), axis=0))
    assert np.any(steps > 0.99 * filt.step_bound)


def test_velocity_caps_bound_each_frame_when_asked(collision, cfg):
    """velocity_caps (the mpc_filter node's setting): each frame's step within robot.yaml's caps."""
    capped = SafetyFilter(FilterConfig.load().with_overrides(velocity_caps=True), collision)
    np.testing.assert_allclose(capped.step_bound, np.minimum(cfg.vel_limit, cfg.cap_vel) / cfg.fps)
    assert np.all(capped.step_bound < SafetyFilter(collision=collision).step_bound + 1e-12)
    rng = np.random.default_rng(3)
    Q_ref = cfg.rest + rng.uniform(-0.5, 0.5, (30, cfg.dim)) * (cfg.upper - cfg.lower)
    Q_safe, _ = capped.filter_trajectory(Q_ref, q0=cfg.rest)
    v = np.abs(np.diff(np.vstack([cfg.rest, Q_safe]), axis=0)) * cfg.fps
    assert np.all(v <= cfg.cap_vel * (1 + 1e-6)) and np.any(v > 0.99 * cfg.cap_vel)


def test_unsolved_qp_falls_back_to_holding(collision, cfg):
    starved = FilterConfig.load()
    starved = starved.with_overrides(solver={**starved.solver, "max_iter": 1, "polishing": False})
    filt = SafetyFilter(starved, collision)
    Q_ref = sweep_through_torso(cfg, 60)
    Q_safe, report = filt.filter_trajectory(Q_ref)
    holds = [r for r in report.frames if HOLD in r.fallbacks]
    assert holds, "a one-iteration OSQP cannot solve the contact frames"
    for r in holds:
        np.testing.assert_array_equal(Q_safe[r.frame], Q_safe[r.frame - 1])
        assert "retry_soft" in r.fallbacks
    assert collision_fraction(Q_safe, collision) == 0.0
    assert_within_limits(cfg, Q_safe, Q_ref[0])


def test_soft_constraints_report_when_no_feasible_step_exists(collision, cfg):
    # fingers barely move per frame at a tiny velocity scale: the curled-in start cannot get out
    slow = FilterConfig.load().with_overrides(velocity_scale=0.01)
    filt = SafetyFilter(slow, collision)
    closed = fingers_closing(cfg)[45]
    assert collision.distances_at(closed).min() < -0.01
    Q_safe, report = filt.filter_trajectory(np.repeat(closed[None], 5, axis=0), q0=closed)
    assert any(SOFT in r.fallbacks for r in report.frames)
    d = min_distances(Q_safe, collision)
    assert np.all(np.diff(np.r_[collision.distances_at(closed).min(), d]) > 0)  # climbing out
    assert_within_limits(cfg, Q_safe, closed)


# ------------------------------------------------------------------------------------ streaming
def test_streaming_equals_batch(filt, collision, cfg):
    Q_ref = np.concatenate([sweep_through_torso(cfg, 60), arms_crossing(cfg, 60), fingers_closing(cfg, 45)])
    Q_batch, _ = filt.filter_trajectory(Q_ref)
    stream = SafetyFilter(collision=collision)
    stream.filter_trajectory(gentle_wave(cfg, 30))  # a different history first: reset must clear it
    stream.reset()
    frames = [stream.step(q) for q in Q_ref[:100]]
    chunk, _ = stream.filter_chunk(Q_ref[100:])  # the node's way: chunks continue the stream
    np.testing.assert_array_equal(np.vstack([frames, chunk]), Q_batch)
    assert stream.last_report.frame == len(Q_ref) - 1
    # and the batch call on the same object again gives the same frames
    np.testing.assert_array_equal(filt.filter_trajectory(Q_ref)[0], Q_batch)


def test_bad_shapes_are_clear_errors(filt, cfg):
    with pytest.raises(ValueError, match="shape"):
        filt.step(np.zeros(cfg.dim + 1))
    with pytest.raises(ValueError, match="trajectory"):
        filt.filter_trajectory(np.zeros((5, 3)))
    Q_empty, report = filt.filter_trajectory(np.zeros((0, cfg.dim)))
    assert Q_empty.shape == (0, cfg.dim) and report.n_frames == 0


# ------------------------------------------------------------------------------------ metric, config
def test_collision_metric_is_the_pair_set_of_the_filter(filt, collision, cfg):
    Q = sweep_through_torso(cfg, 30)
    mask = collision_frames(Q, collision)
    assert mask.tolist() == [collision.in_collision(q) for q in Q]
    assert filt.n_pairs == len(collision)
    # the same frames with NaN count as colliding (they are not executable)
    Q_bad = Q.copy()
    Q_bad[0, 0] = np.nan
    assert collision_frames(Q_bad, collision)[0]
    assert collision_fraction(Q[:0], collision) == 0.0
    # a looser threshold finds more contact frames
    assert collision_frames(Q, collision, threshold=0.0).sum() >= mask.sum()


def test_filter_config_validation(tmp_path):
    cfg = FilterConfig.load()
    assert cfg.dist_th > 0 and cfg.max_rows == cfg.row_tiers[-1]
    with pytest.raises(FilterConfigError, match="solver"):
        cfg.with_overrides(solver={"no_such_setting": 1})
    with pytest.raises(FilterConfigError, match="group"):
        cfg.with_overrides(weights={**cfg.weights, "tracking": {"default": 1.0, "tail": 2.0}})
    with pytest.raises(FilterConfigError, match="row_tiers"):
        cfg.with_overrides(row_tiers=(32, 16))
    bad = tmp_path / "filter.yaml"
    bad.write_text("weights: [1, 2]\n")
    with pytest.raises(FilterConfigError):
        FilterConfig.load(bad)


def test_bench_reports_the_filter_figures():
    from robogesture.safety.bench import bench_filter

    result = bench_filter(quick=True)
    assert set(result["per_frame_ms"]) >= {"median", "p99"}
    assert result["pairs"] > 500 and result["frames"] == 200
    assert result["collision_fraction_before"] > 0.3 and result["collision_fraction_after"] == 0.0


def test_limit_violations_hold_each_step_to_its_own_time_step(cfg):
    """A step of 1.2 x vmax / fps breaks the limit 1/30 s after the last frame, not 0.042 s after
    (a stream that goes on into the next utterance a little late); stamps that do not fit are an error."""
    Q = np.tile(cfg.rest, (3, 1))
    j = cfg.index("right_middle_distal")
    Q[2, j] += 1.2 * cfg.vel_limit[j] / cfg.fps
    assert limit_violations(Q, cfg).velocity == 1
    assert limit_violations(Q, cfg, stamps=[0.0, 1 / cfg.fps, 1 / cfg.fps + 0.042]).velocity == 0
    assert limit_violations(Q, cfg, stamps=[0.0, 1 / cfg.fps, 2 / cfg.fps]).velocity == 1
    with pytest.raises(ValueError):
        limit_violations(Q, cfg, stamps=[0.0, 1.0])
