"""``robogesture bench --only filter``: per-frame latency of the safety filter on motion that collides.

The trajectory: a left-arm sweep through the torso, both forearms crossing, fingers closing into the
thumb, and a random smooth upper-body + hand motion (seeded); about 60 % of its frames collide before
filtering. Frames are timed one ``step`` at a time (wall clock and process CPU time) after a warm-up.
"""

from __future__ import annotations

import time

import numpy as np

from robogesture.robot import RobotConfig


def _pose(cfg: RobotConfig, base: np.ndarray | None = None, **joints: float) -> np.ndarray:
    q = (cfg.rest if base is None else base).copy()
    for name, value in joints.items():
        q[cfg.index(name)] = value
    return q


def _there_and_back(a: np.ndarray, b: np.ndarray, frames: int, dwell: float = 0.4) -> np.ndarray:
    """a -> b (smoothstep), stay, -> a."""
    t = np.linspace(0.0, 1.0, frames)
    ramp = (1.0 - dwell) / 2
    s = np.clip(np.minimum(t / ramp, (1.0 - t) / ramp), 0.0, 1.0)
    s = s * s * (3 - 2 * s)
    return a + s[:, None] * (b - a)


def scripted_collisions(cfg: RobotConfig, frames_each: int = 90) -> np.ndarray:
    """Sweep through the torso, arms crossing, fingers closing: (3 x frames_each, D)."""
    out_l = _pose(cfg, left_shoulder_pitch=-0.3, left_shoulder_roll=0.3, left_elbow=1.5)
    in_l = _pose(cfg, left_shoulder_pitch=-0.3, left_shoulder_roll=-1.2, left_shoulder_yaw=0.5, left_elbow=1.5)
    open_arms = _pose(
        cfg,
        left_shoulder_pitch=-1.0,
        left_shoulder_roll=0.4,
        left_elbow=1.2,
        right_shoulder_pitch=-1.0,
        right_shoulder_roll=-0.4,
        right_elbow=1.2,
    )
    crossed = _pose(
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
    thumbs = {f"{s}_thumb_{j}": v for s in ("left", "right") for j, v in (("metacarpal", 1.25), ("proximal", 0.25))}
    hand_open = cfg.apply_coupling(_pose(cfg, **thumbs))
    curled = {f"{s}_{f}_proximal": 1.4 for s in ("left", "right") for f in ("index", "middle")}
    hand_closed = cfg.apply_coupling(_pose(cfg, **thumbs, **curled))
    return np.concatenate(
        [
            _there_and_back(out_l, in_l, frames_each),
            _there_and_back(open_arms, crossed, frames_each),
            _there_and_back(hand_open, hand_closed, frames_each, dwell=0.5),
        ]
    )


def random_smooth_motion(cfg: RobotConfig, frames: int, seed: int = 0, key_every: int = 20) -> np.ndarray:
    """Random gesture-like key poses every ``key_every`` frames, smoothstep-blended (T, D)."""
    rng = np.random.default_rng(seed)
    lo = cfg.rest.copy()
    hi = cfg.rest.copy()
    ranges = {
        "shoulder_pitch": (-1.6, 0.3),
        "shoulder_yaw": (-0.8, 0.8),
        "elbow": (0.0, 2.0),
        "wrist_roll": (-0.8, 0.8),
        "wrist_pitch": (-0.6, 0.6),
        "wrist_yaw": (-0.6, 0.6),
    }
    for side, sign in (("left", 1.0), ("right", -1.0)):
        for joint, (a, b) in ranges.items():
            lo[cfg.index(f"{side}_{joint}")], hi[cfg.index(f"{side}_{joint}")] = a, b
        roll = sorted((sign * -0.5, sign * 0.9))  # reaches across the body (into it) now and then
        lo[cfg.index(f"{side}_shoulder_roll")], hi[cfg.index(f"{side}_shoulder_roll")] = roll
    for name in ("waist_yaw", "waist_roll", "waist_pitch"):
        lo[cfg.index(name)], hi[cfg.index(name)] = -0.2, 0.2
    hand = cfg.hand_indices
    lo[hand], hi[hand] = cfg.lower[hand], cfg.lower[hand] + 0.7 * (cfg.upper[hand] - cfg.lower[hand])
    n_keys = frames // key_every + 2
    keys = cfg.apply_coupling(rng.uniform(lo, hi, (n_keys, cfg.dim)))
    t = np.arange(frames) / key_every
    i = np.minimum(t.astype(int), n_keys - 2)
    s = t - i
    s = s * s * (3 - 2 * s)
    return keys[i] + s[:, None] * (keys[i + 1] - keys[i])


def bench_filter(quick: bool = False) -> dict:
    """Per-frame filter latency (ms) over >= 1000 frames (200 with ``quick``) plus what it did."""
    from robogesture.safety.filter import FALLBACK_TAGS, SafetyFilter
    from robogesture.safety.metrics import collision_fraction
    from robogesture.timing import summarize_ms

    filt = SafetyFilter()
    cfg = filt.cfg
    scripted = scripted_collisions(cfg)
    frames = 200 if quick else 1200
    Q = np.concatenate([scripted, random_smooth_motion(cfg, max(frames - len(scripted), 0))])[:frames]
    warmup = 30
    filt.reset()
    for q in Q[:warmup]:
        filt.step(q)
    filt.reset()
    out = np.empty_like(Q)
    times, cpu_times, reports = [], [], []
    for t, q in enumerate(Q):
        c0, t0 = time.process_time(), time.perf_counter()
        out[t] = filt.step(q)
        times.append((time.perf_counter() - t0) * 1e3)
        cpu_times.append((time.process_time() - c0) * 1e3)
        reports.append(filt.last_report)
    fallbacks: dict[str, int] = {}  # every report tag (refinements such as "corrective" included)
    for r in reports:
        for tag in r.fallbacks:
            fallbacks[tag] = fallbacks.get(tag, 0) + 1
    statuses: dict[str, int] = {}
    for r in reports:
        statuses[r.status] = statuses.get(r.status, 0) + 1
    return {
        "per_frame_ms": summarize_ms(times),
        # CPU time of the process per frame: on a shared machine the wall-clock tail includes time
        # the scheduler gave to other processes
        "per_frame_cpu_ms": summarize_ms(cpu_times),
        "pairs": filt.n_pairs,
        "frames": len(Q),
        "row_tiers": list(filt.config.row_tiers),
        "mean_active_pairs": float(np.mean([r.active_pairs for r in reports])),
        "max_active_pairs": int(max(r.active_pairs for r in reports)),
        "mean_qp_solves": float(np.mean([r.qp_solves for r in reports])),
        "status": statuses,
        "events": fallbacks,
        "fallback_frames": int(sum(1 for r in reports if FALLBACK_TAGS.intersection(r.fallbacks))),
        "collision_fraction_before": collision_fraction(Q, filt.collision),
        "collision_fraction_after": collision_fraction(out, filt.collision),
    }
