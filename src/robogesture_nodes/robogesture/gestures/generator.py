"""Gesture instances: a library class + sampled parameters -> a joint trajectory at 30 fps.

An instance is preparation -> stroke (the class's key poses in order, repeated ``repeat`` times) ->
hold -> retraction. It is stored as a target trajectory ``q`` for the joints the gesture owns
(``mask``: the arms and hands it moves, plus the waist when the class sets it) and a blend weight
``weight`` that rises from 0 to 1 over the preparation and falls back over the retraction with the
quintic smoothstep. Against a base motion (the rest pose for a standalone instance, beat motion in
the data pipeline) the executed motion is ``base + weight * (q - base)`` on the owned joints.

Parameters: ``amplitude`` scales the key poses about their centroid (and the centroid, more gently,
away from the neutral palm position), a small random offset (``jitter``) moves the whole gesture,
``tempo`` divides every duration, ``hold`` is the hold time, ``repeat`` repeats the stroke. The IK
of the key poses is the slow part: it is solved for a fixed set of parameter samples per class and
handedness variant (``samples_per_variant``), validated (reach, joint limits, collision-free along
the whole joint-space path), and cached on disk; instances then draw one cached sample plus fresh
timing parameters, so they stay cheap.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robogesture.gestures.hands import apply_hand
from robogesture.gestures.library import SIDES, ArmTarget, GestureClass, GestureLibrary, KeyPose
from robogesture.robot import RobotConfig

log = logging.getLogger(__name__)

POS_TOL = 0.025  # m, palm position error accepted from the IK
ANG_TOL_DEG = 30.0  # coarse orientation error accepted
MIN_CLEARANCE = 0.0  # m, every checked pair at least this far apart at the key poses
PATH_CLEARANCE = 0.002  # m, at the path check points (16 per segment), so frames between them stay clear
VEL_MARGIN = 0.85  # plan durations so the peak speed stays below 85 % of each joint's limit
QUINTIC_PEAK = 1.875  # max of d/ds (6s^5 - 15s^4 + 10s^3)
CACHE_VERSION = 4


class GestureError(ValueError):
    """A class (variant) cannot produce a valid instance (IK out of reach, collision, unknown class)."""


def smoothstep5(s: np.ndarray | float) -> np.ndarray:
    """Fifth-order (quintic) smoothstep 6s^5 - 15s^4 + 10s^3 on s clipped to [0, 1]."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s * s * s * (s * (6.0 * s - 15.0) + 10.0)


@dataclass
class KeySample:
    """One validated IK parameter sample of a class variant: a full 41-D pose per key pose name."""

    amplitude: float
    jitter: dict[str, list[float]]
    poses: dict[str, np.ndarray]


@dataclass
class GestureInstance:
    """A timed gesture (see the module docstring). Frames are relative to the instance start."""

    name: str
    class_id: int
    variant: str
    fps: int
    q: np.ndarray  # (n, D) targets for the owned joints (other columns: the rest pose)
    weight: np.ndarray  # (n,) blend weight in [0, 1]
    mask: np.ndarray  # (D,) bool, joints the gesture owns
    stroke_start: int  # first frame at full weight (end of preparation)
    hold_end: int  # first frame of the retraction
    params: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.weight)

    @property
    def duration(self) -> float:
        return len(self.weight) / self.fps

    def standalone(self, base: np.ndarray) -> np.ndarray:
        """The instance blended onto a constant base pose (D,) -> (n, D)."""
        out = np.repeat(np.asarray(base, dtype=float)[None, :], len(self), axis=0)
        w = self.weight[:, None]
        out[:, self.mask] += w * (self.q[:, self.mask] - out[:, self.mask])
        return out

    def key_frame(self) -> int:
        """A frame at the stroke's key pose (used for the contact sheet)."""
        return int(min(len(self) - 1, max(self.stroke_start, (self.stroke_start + self.hold_end) // 2)))


def _digest_files(*paths: Path) -> str:
    h = hashlib.sha256()
    for p in paths:
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


class GestureGenerator:
    """Makes instances of the library's classes on the robot (IK cached per class variant).

    Parameters
    ----------
    library:
        The gesture library.
    cfg:
        Robot config (default ``RobotConfig.load()``).
    samples_per_variant:
        Number of (amplitude, jitter) IK samples per class and handedness variant.
    cache_dir:
        Folder for the key-pose cache (``None``: no disk cache).
    seed:
        Seed of the parameter samples (part of the cache key).
    """

    def __init__(
        self,
        library: GestureLibrary,
        cfg: RobotConfig | None = None,
        samples_per_variant: int = 6,
        cache_dir: str | Path | None = None,
        seed: int = 0,
    ) -> None:
        from robogesture.collision import CollisionModel
        from robogesture.gestures.ik import ArmIK

        self.lib = library
        self.cfg = cfg or RobotConfig.load()
        self.collision = CollisionModel(self.cfg)
        self.ik = ArmIK(self.cfg, self.collision)
        self.fps = self.cfg.fps
        self.samples_per_variant = int(samples_per_variant)
        self.seed = int(seed)
        self.vmax = self.cfg.vel_limit * VEL_MARGIN
        self.neutral_palm = {s: self.ik.palm_state(self.cfg.rest, s)[0] for s in SIDES}
        self._samples: dict[tuple[str, str], list[KeySample]] = {}
        self._errors: dict[tuple[str, str], str] = {}
        self.cache_path = None
        if cache_dir is not None:
            from robogesture.sim.description import model_path

            robot_yaml = self.cfg.source if self.cfg.source else Path(model_path())
            key = f"{library.motion_digest}-{_digest_files(Path(robot_yaml), Path(model_path()))}"
            key += f"-{self.samples_per_variant}-{self.seed}-v{CACHE_VERSION}"
            self.cache_path = Path(cache_dir) / f"gesture_keyposes_{hashlib.sha256(key.encode()).hexdigest()[:16]}.json"
            self._load_cache()

    # ------------------------------------------------------------------ masks and variants
    def mask(self, cls: GestureClass, variant: str) -> np.ndarray:
        m = np.zeros(self.cfg.dim, dtype=bool)
        for s in cls.variant_arms(variant):
            m[self.cfg.indices(f"{s}_arm", f"{s}_hand")] = True
        if cls.uses_waist:
            m[self.cfg.indices("waist")] = True
        return m

    def variants(self, name: str) -> list[str]:
        return list(self.lib[name].handedness)

    # ------------------------------------------------------------------ key poses (IK)
    def _scaled_targets(self, cls: GestureClass, poses: dict[str, KeyPose], amp: float, jitter) -> dict[str, KeyPose]:
        out = {}
        sides = {s for p in poses.values() for s in p.arms}
        centroid = {s: np.mean([p.arms[s].pos for p in poses.values()], axis=0) for s in sides}
        for name, p in poses.items():
            arms = {}
            for s, t in p.arms.items():
                c = centroid[s]
                c_new = self.neutral_palm[s] + (1.0 + 0.25 * (amp - 1.0)) * (c - self.neutral_palm[s])
                pos = c_new + amp * (t.pos - c) + np.asarray(jitter[s])
                arms[s] = ArmTarget(pos=pos, palm=t.palm, fingers=t.fingers, hand=t.hand)
            out[name] = KeyPose(arms=arms, waist=p.waist)
        return out

    def _solve_sample(self, cls: GestureClass, variant: str, amp: float, jitter) -> KeySample:
        poses = self._scaled_targets(cls, cls.variant_poses(variant), amp, jitter)
        order = list(dict.fromkeys(cls.stroke))  # unique, in first-use order (warm starts follow the stroke)
        q = self.cfg.rest.copy()
        solved: dict[str, np.ndarray] = {}
        for pname in order:
            kp = poses[pname]
            for s, t in kp.arms.items():
                q = apply_hand(self.cfg, q, s, self.lib.hand_presets[t.hand])
            res = self.ik.solve_robust(q, kp.arms, kp.waist, ok=lambda r: r.ok(POS_TOL, ANG_TOL_DEG, MIN_CLEARANCE))
            if not res.ok(POS_TOL, ANG_TOL_DEG, MIN_CLEARANCE):
                raise GestureError(f"{cls.name}[{variant}] key pose {pname!r} not reachable: {res.describe()}")
            q = self.cfg.apply_coupling(self.cfg.clip(res.q))
            solved[pname] = q.copy()
        sample = KeySample(
            amplitude=float(amp), jitter={s: list(map(float, v)) for s, v in jitter.items()}, poses=solved
        )
        self._check_path(cls, variant, sample)
        return sample

    def _path(self, cls: GestureClass, variant: str, sample: KeySample) -> list[np.ndarray]:
        """Key poses along the joint-space path of a standalone instance (rest -> stroke -> rest)."""
        rest = self.cfg.rest
        m = self.mask(cls, variant)
        seq = [sample.poses[p] for p in cls.stroke]
        if cls.repeat[1] > 1:
            seq = seq * 2  # the wrap-around segment (last -> first) appears when repeating
        full = []
        for q in seq:
            x = rest.copy()
            x[m] = q[m]
            full.append(x)
        return [rest, *full, rest]

    def _check_path(self, cls: GestureClass, variant: str, sample: KeySample, steps: int = 16) -> None:
        path = self._path(cls, variant, sample)
        for a, b in zip(path[:-1], path[1:]):
            for s in np.linspace(0.0, 1.0, steps + 1)[1:]:
                q = a + smoothstep5(s) * (b - a)
                d, k = self.collision.min_distance(q)
                if d < PATH_CLEARANCE:
                    pair = self.collision.pairs[k]
                    raise GestureError(
                        f"{cls.name}[{variant}] path collides ({pair.name1} / {pair.name2} at {1000 * d:.1f} mm)"
                    )

    def samples(self, name: str, variant: str) -> list[KeySample]:
        """Validated key-pose samples of a class variant (solved on first use, then cached)."""
        key = (name, variant)
        if key in self._samples:
            return self._samples[key]
        if key in self._errors:
            raise GestureError(self._errors[key])
        cls = self.lib[name]
        if variant not in cls.handedness:
            raise GestureError(f"class {name!r} has no variant {variant!r} (has {cls.handedness})")
        rng = np.random.default_rng([self.seed, cls.id, cls.handedness.index(variant)])
        out: list[KeySample] = []
        errors: list[str] = []
        for k in range(self.samples_per_variant):
            amp = 1.0 if k == 0 else cls.amplitude.sample(rng)
            jit = {s: ([0.0, 0.0, 0.0] if k == 0 else list(rng.normal(0.0, 0.008, 3))) for s in SIDES}
            for shrink in (1.0, 0.5, 0.0):  # fall back towards the authored pose if a sample fails
                try:
                    a = 1.0 + shrink * (amp - 1.0)
                    out.append(self._solve_sample(cls, variant, a, {s: np.asarray(v) * shrink for s, v in jit.items()}))
                    break
                except GestureError as exc:
                    errors.append(str(exc))
        if not out:
            self._errors[key] = errors[0]
            raise GestureError(errors[0])
        self._samples[key] = out
        return out

    def build_all(self, progress: bool = False) -> dict[tuple[str, str], str]:
        """Solve every class variant; returns {(class, variant): error} for those that fail."""
        items = [(c.name, v) for c in self.lib for v in c.handedness]
        if progress:
            from tqdm import tqdm

            items = tqdm(items, desc="gesture IK", unit="variant")
        failed = {}
        for name, variant in items:
            try:
                self.samples(name, variant)
            except GestureError as exc:
                failed[(name, variant)] = str(exc)
        self.save_cache()
        return failed

    # ------------------------------------------------------------------ cache
    def _load_cache(self) -> None:
        if self.cache_path is None or not self.cache_path.is_file():
            return
        try:
            raw = json.loads(self.cache_path.read_text())
            for key, samples in raw["samples"].items():
                name, variant = key.split("|")
                self._samples[(name, variant)] = [
                    KeySample(s["amplitude"], s["jitter"], {p: np.asarray(v) for p, v in s["poses"].items()})
                    for s in samples
                ]
            for key, err in raw.get("errors", {}).items():
                name, variant = key.split("|")
                self._errors[(name, variant)] = err
        except (OSError, ValueError, KeyError) as exc:
            log.warning("ignoring unreadable gesture cache %s: %s", self.cache_path, exc)
            self._samples.clear()
            self._errors.clear()

    def save_cache(self) -> None:
        """Write the key poses solved so far to the cache file (build_all does it itself)."""
        if self.cache_path is None:
            return
        data = {
            "samples": {
                f"{n}|{v}": [
                    {"amplitude": s.amplitude, "jitter": s.jitter, "poses": {p: q.tolist() for p, q in s.poses.items()}}
                    for s in samples
                ]
                for (n, v), samples in self._samples.items()
            },
            "errors": {f"{n}|{v}": e for (n, v), e in self._errors.items()},
        }
        self.cache_path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.cache_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(data))
        tmp.replace(self.cache_path)

    # ------------------------------------------------------------------ instances
    def _min_duration(self, a: np.ndarray, b: np.ndarray, mask: np.ndarray) -> float:
        """Shortest quintic segment a -> b that keeps every owned joint under its velocity limit."""
        dq = np.abs(b - a)[mask]
        return float(np.max(QUINTIC_PEAK * dq / self.vmax[mask], initial=0.0))

    def instance(
        self,
        name: str,
        rng: np.random.Generator,
        variant: str | None = None,
        tempo: float | None = None,
        hold: float | None = None,
        repeat: int | None = None,
        base: np.ndarray | None = None,
    ) -> GestureInstance:
        """A random instance of class ``name`` (variant drawn when not given).

        ``base`` is the pose the preparation starts from and the retraction returns to (default: rest);
        it only sets the minimum preparation/retraction durations for the velocity limits.
        """
        if name not in self.lib:
            raise GestureError(f"unknown gesture class {name!r}")
        cls = self.lib[name]
        variant = variant or str(rng.choice(cls.handedness))
        samples = self.samples(name, variant)
        sample = samples[int(rng.integers(len(samples)))]
        tempo = float(tempo if tempo is not None else cls.tempo.sample(rng))
        hold = float(hold if hold is not None else cls.hold.sample(rng))
        repeat = int(repeat if repeat is not None else rng.integers(cls.repeat[0], cls.repeat[1] + 1))
        if not (tempo > 0 and np.isfinite(tempo) and hold >= 0 and np.isfinite(hold) and repeat >= 1):
            raise GestureError(f"bad instance parameters tempo={tempo} hold={hold} repeat={repeat}")
        mask = self.mask(cls, variant)
        base = self.cfg.rest if base is None else np.asarray(base, dtype=float)
        keys = [sample.poses[p] for p in cls.stroke] * repeat
        prep = max(cls.prep_s / tempo, self._min_duration(base, keys[0], mask))
        segs = [max(cls.segment_s / tempo, self._min_duration(a, b, mask)) for a, b in zip(keys[:-1], keys[1:])]
        retract = max(cls.retract_s / tempo, self._min_duration(keys[-1], base, mask))
        fps = self.fps
        # boundaries on the frame grid; every phase lasts at least one frame
        t_bounds = np.cumsum([0.0, prep, *segs, hold, retract])
        f_bounds = np.round(t_bounds * fps).astype(int)
        for i in range(1, len(f_bounds)):
            f_bounds[i] = max(f_bounds[i], f_bounds[i - 1] + 1)
        n = int(f_bounds[-1]) + 1
        frames = np.arange(n)
        q = np.repeat(self.cfg.rest[None, :], n, axis=0)
        weight = np.ones(n)
        q[:, mask] = keys[0][mask]
        f_stroke = int(f_bounds[1])
        weight[: f_stroke + 1] = smoothstep5(frames[: f_stroke + 1] / f_stroke)
        for k, (a, b) in enumerate(zip(keys[:-1], keys[1:])):
            f0, f1 = int(f_bounds[1 + k]), int(f_bounds[2 + k])
            s = smoothstep5((frames[f0 : f1 + 1] - f0) / (f1 - f0))[:, None]
            q[f0 : f1 + 1, mask] = a[mask] + s * (b[mask] - a[mask])
        f_hold_end = int(f_bounds[-2])
        q[int(f_bounds[len(keys)]) :, mask] = keys[-1][mask]
        fr = frames[f_hold_end:]
        weight[f_hold_end:] = 1.0 - smoothstep5((fr - f_hold_end) / (n - 1 - f_hold_end))
        params = {
            "variant": variant,
            "amplitude": sample.amplitude,
            "tempo": tempo,
            "hold": hold,
            "repeat": repeat,
        }
        return GestureInstance(cls.name, cls.id, variant, fps, q, weight, mask, f_stroke, f_hold_end, params)

    def key_pose_name(self, name: str) -> str:
        """The key pose shown for a class: the stroke's end for a one-way stroke, else its first pose."""
        cls = self.lib[name]
        return cls.stroke[-1] if len(set(cls.stroke)) > 1 and cls.repeat[1] == 1 else cls.stroke[0]

    def key_pose(self, name: str, variant: str | None = None) -> np.ndarray:
        """The full pose at the class's main key pose (authored amplitude, no jitter) on the rest pose."""
        cls = self.lib[name]
        variant = variant or cls.handedness[0]
        sample = self.samples(name, variant)[0]
        key = self.key_pose_name(name)
        q = self.cfg.rest.copy()
        m = self.mask(cls, variant)
        q[m] = sample.poses[key][m]
        return q
