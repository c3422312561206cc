"""The robot-space gesture library: semantic gesture classes read from ``config/gestures/*.yaml``.

A class is data, not code: annotations (description, meanings, trigger phrases, family, category)
and a motion spec made of key poses. A key pose gives, per arm, a task-space target in the torso
frame (x forward, y left, z up, metres; the point is the palm centre), a coarse orientation (palm
normal and finger direction, as direction names such as ``fwd``, ``up_in`` or explicit vectors), a
hand pose preset, and optionally a waist posture. ``stroke`` lists the key poses in order; the
instance generator (:mod:`robogesture.gestures.generator`) turns a class plus sampled parameters
into a joint trajectory.

Positions are authored for the handedness written in the file (normally the right arm); the
``left`` variant of a ``handedness: [right, left]`` class is the mirror image (y -> -y, arms
swapped). Class ids are 1..N in sorted name order (0 means "no semantic gesture").
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config_files import deep_merge, parse_yaml

CATEGORIES = (
    "greeting",
    "pointing",
    "emblem",
    "iconic",
    "metaphoric",
    "affective",
    "social",
)
SIDES = ("right", "left")
HANDEDNESS = ("right", "left", "both")

# base direction names in the torso frame; "in"/"out" depend on the arm (towards / away from the midline)
_BASE_DIRS = {
    "fwd": (1.0, 0.0, 0.0),
    "back": (-1.0, 0.0, 0.0),
    "up": (0.0, 0.0, 1.0),
    "down": (0.0, 0.0, -1.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
}

DEFAULT_PARAMS = {
    "amplitude": (0.85, 1.15),
    "tempo": (0.8, 1.25),
    "hold": (0.2, 0.6),
    "repeat": (1, 1),
    "segment_s": 0.35,
    "prep_s": 0.4,
    "retract_s": 0.5,
}


class LibraryError(ValueError):
    """A gesture library file or class definition is invalid."""


def direction(spec: str | list | tuple, side: str) -> np.ndarray:
    """Unit vector of a direction name (``"fwd_up"``, ``"in"``) or an explicit 3-vector, for one arm."""
    if isinstance(spec, (list, tuple)):
        v = np.asarray(spec, dtype=float)
        if v.shape != (3,):
            raise LibraryError(f"direction vector must have 3 entries, got {spec!r}")
    elif isinstance(spec, str):
        v = np.zeros(3)
        for token in re.split(r"[_+]", spec.strip()):
            if token in _BASE_DIRS:
                v += _BASE_DIRS[token]
            elif token in ("in", "out"):
                toward_midline = 1.0 if side == "right" else -1.0  # the right arm's midline is at +y
                v[1] += toward_midline if token == "in" else -toward_midline
            else:
                raise LibraryError(f"unknown direction {token!r} in {spec!r}")
    else:
        raise LibraryError(f"direction must be a name or a 3-vector, got {spec!r}")
    n = float(np.linalg.norm(v))
    if not np.isfinite(n) or n < 1e-9:
        raise LibraryError(f"direction {spec!r} has zero length")
    return v / n


@dataclass(frozen=True)
class ArmTarget:
    """Task-space target of one arm at a key pose (torso frame)."""

    pos: np.ndarray  # palm centre, metres
    palm: np.ndarray | None  # unit palm normal (the side the fingers curl towards)
    fingers: np.ndarray | None  # unit finger direction (palm centre -> fingertips, open hand)
    hand: str  # hand pose preset name

    def mirrored(self) -> ArmTarget:
        flip = np.array([1.0, -1.0, 1.0])
        return ArmTarget(
            pos=self.pos * flip,
            palm=None if self.palm is None else self.palm * flip,
            fingers=None if self.fingers is None else self.fingers * flip,
            hand=self.hand,
        )


@dataclass(frozen=True)
class KeyPose:
    """One key pose: targets for the arms it moves, and an optional waist posture (yaw, roll, pitch)."""

    arms: dict[str, ArmTarget]
    waist: tuple[float, float, float] | None = None

    def mirrored(self) -> KeyPose:
        arms = {("left" if s == "right" else "right"): t.mirrored() for s, t in self.arms.items()}
        waist = None if self.waist is None else (-self.waist[0], -self.waist[1], self.waist[2])
        return KeyPose(arms=arms, waist=waist)


@dataclass(frozen=True)
class ParamRange:
    lo: float
    hi: float

    def sample(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.lo, self.hi)) if self.hi > self.lo else float(self.lo)


@dataclass
class GestureClass:
    """A semantic gesture class (annotations + parametric motion spec)."""

    name: str
    id: int
    category: str
    family: str
    description: str
    meanings: list[str]
    triggers: list[str]
    examples: list[str]
    handedness: list[str]
    poses: dict[str, KeyPose]
    stroke: list[str]
    amplitude: ParamRange
    tempo: ParamRange
    hold: ParamRange
    repeat: tuple[int, int]
    segment_s: float
    prep_s: float
    retract_s: float
    emotion: str | None = None
    source: str = ""
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def arms(self) -> list[str]:
        """Arms the authored (first) variant moves."""
        used = {s for p in self.poses.values() for s in p.arms}
        return [s for s in SIDES if s in used]

    @property
    def uses_waist(self) -> bool:
        return any(p.waist is not None for p in self.poses.values())

    def variant_poses(self, variant: str) -> dict[str, KeyPose]:
        """Key poses of a handedness variant (the mirror image for the non-authored side)."""
        if variant not in self.handedness:
            raise KeyError(f"class {self.name!r} has no variant {variant!r} (has {self.handedness})")
        if variant == self.handedness[0] or variant == "both":
            return self.poses
        return {k: p.mirrored() for k, p in self.poses.items()}

    @property
    def nominal_duration(self) -> float:
        """Seconds of an instance at mid tempo and hold, fewest repeats (the IK's minimum segment
        durations aside): preparation, the stroke's segments, hold, retraction."""
        tempo = 0.5 * (self.tempo.lo + self.tempo.hi)
        keys = len(self.stroke) * max(1, self.repeat[0])
        return (self.prep_s + max(keys - 1, 0) * self.segment_s + self.retract_s) / tempo + 0.5 * (
            self.hold.lo + self.hold.hi
        )

    def variant_arms(self, variant: str) -> list[str]:
        poses = self.variant_poses(variant)
        used = {s for p in poses.values() for s in p.arms}
        return [s for s in SIDES if s in used]


class GestureLibrary:
    """All gesture classes, with stable ids (1..N in sorted name order; 0 = none)."""

    def __init__(self, classes: list[GestureClass], hand_presets: dict[str, dict[str, float]], digest: str):
        self.classes = classes
        self.by_name = {c.name: c for c in classes}
        self.hand_presets = hand_presets
        self.digest = digest

    def __len__(self) -> int:
        return len(self.classes)

    def __iter__(self):
        return iter(self.classes)

    def __getitem__(self, name: str) -> GestureClass:
        try:
            return self.by_name[name]
        except KeyError:
            raise KeyError(f"unknown gesture class {name!r}") from None

    def __contains__(self, name: object) -> bool:
        return name in self.by_name

    @property
    def motion_digest(self) -> str:
        """Hash of everything that shapes the motion (poses, strokes, handedness, parameters, presets).

        Annotations (descriptions, triggers, examples) are left out, so editing them keeps IK caches.
        """
        keys = (
            "poses",
            "stroke",
            "handedness",
            "amplitude",
            "tempo",
            "hold",
            "repeat",
            "segment_s",
            "prep_s",
            "retract_s",
        )
        spec = [[c.name, {k: c.raw.get(k) for k in keys}] for c in self.classes]
        blob = json.dumps([spec, sorted(self.hand_presets.items())], sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.classes]

    def id_of(self, name: str) -> int:
        return self[name].id

    def name_of(self, class_id: int) -> str:
        if class_id == 0:
            return "none"
        return self.classes[class_id - 1].name

    def families(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {}
        for c in self.classes:
            out.setdefault(c.family, []).append(c.name)
        return dict(sorted(out.items()))

    def family_ids(self) -> list[int]:
        """Family index per class id (index 0 = none), for semantic-equivalent scoring."""
        fams = sorted({c.family for c in self.classes})
        index = {f: i + 1 for i, f in enumerate(fams)}
        return [0] + [index[c.family] for c in self.classes]

    def by_category(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {cat: [] for cat in CATEGORIES}
        for c in self.classes:
            out[c.category].append(c.name)
        return out

    def meta(self) -> dict:
        """JSON-able description (ids, names, families, categories) written into corpus meta."""
        return {
            "digest": self.digest,
            "num_classes": len(self.classes),
            "names": ["none", *self.names],
            "families": [None, *[c.family for c in self.classes]],
            "family_ids": self.family_ids(),
            "categories": [None, *[c.category for c in self.classes]],
        }


def _range(value, key: str, where: str, integer: bool = False):
    if isinstance(value, (int, float)):
        lo = hi = value
    elif isinstance(value, (list, tuple)) and len(value) == 2:
        lo, hi = value
    else:
        raise LibraryError(f"{where}: {key} must be a number or [lo, hi], got {value!r}")
    if integer:
        if int(lo) != lo or int(hi) != hi or lo < 1 or hi < lo:
            raise LibraryError(f"{where}: {key} must be integers 1 <= lo <= hi, got {value!r}")
        return int(lo), int(hi)
    lo, hi = float(lo), float(hi)
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo <= 0 or hi < lo:
        raise LibraryError(f"{where}: {key} must satisfy 0 < lo <= hi, got {value!r}")
    return ParamRange(lo, hi)


def _arm_target(spec: dict, side: str, where: str, presets: dict) -> ArmTarget:
    if not isinstance(spec, dict):
        raise LibraryError(f"{where}: arm target must be a mapping, got {spec!r}")
    unknown = set(spec) - {"pos", "palm", "fingers", "hand"}
    if unknown:
        raise LibraryError(f"{where}: unknown arm target keys {sorted(unknown)}")
    pos = np.asarray(spec.get("pos", ()), dtype=float)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise LibraryError(f"{where}: pos must be 3 finite numbers (torso frame, metres), got {spec.get('pos')!r}")
    if np.linalg.norm(pos) > 1.2:
        raise LibraryError(f"{where}: pos {pos.tolist()} is far outside the robot's reach")
    hand = spec.get("hand", "relaxed")
    if hand not in presets:
        raise LibraryError(f"{where}: unknown hand preset {hand!r} (known: {sorted(presets)})")
    try:
        palm = direction(spec["palm"], side) if "palm" in spec else None
        fingers = direction(spec["fingers"], side) if "fingers" in spec else None
    except LibraryError as exc:
        raise LibraryError(f"{where}: {exc}") from None
    if palm is not None and fingers is not None and abs(float(palm @ fingers)) > 0.35:
        raise LibraryError(f"{where}: palm {spec['palm']!r} and fingers {spec['fingers']!r} are not near orthogonal")
    return ArmTarget(pos=pos, palm=palm, fingers=fingers, hand=hand)


def _key_pose(spec: dict, where: str, presets: dict) -> KeyPose:
    if not isinstance(spec, dict):
        raise LibraryError(f"{where}: key pose must be a mapping")
    unknown = set(spec) - {"right", "left", "both", "waist"}
    if unknown:
        raise LibraryError(f"{where}: unknown key pose keys {sorted(unknown)} (use right / left / both / waist)")
    if "both" in spec and ("right" in spec or "left" in spec):
        raise LibraryError(f"{where}: 'both' (symmetric arms) excludes 'right' and 'left'")
    arms = {s: _arm_target(spec[s], s, f"{where}.{s}", presets) for s in SIDES if s in spec}
    if "both" in spec:  # symmetric: the right arm's target and its mirror image
        arms["right"] = _arm_target(spec["both"], "right", f"{where}.both", presets)
        arms["left"] = arms["right"].mirrored()
    if not arms:
        raise LibraryError(f"{where}: a key pose needs a target for at least one arm")
    waist = None
    if "waist" in spec:
        w = np.asarray(spec["waist"], dtype=float)
        if w.shape != (3,) or not np.all(np.isfinite(w)) or np.any(np.abs(w) > 0.5):
            raise LibraryError(f"{where}: waist must be [yaw, roll, pitch] radians within +-0.5, got {spec['waist']!r}")
        waist = (float(w[0]), float(w[1]), float(w[2]))
    return KeyPose(arms=arms, waist=waist)


_REQUIRED = ("name", "category", "family", "description", "meanings", "triggers", "examples", "poses", "stroke")
_ALLOWED = set(_REQUIRED) | {
    "extends",
    "handedness",
    "amplitude",
    "tempo",
    "hold",
    "repeat",
    "segment_s",
    "prep_s",
    "retract_s",
    "emotion",
}


def _build_class(raw: dict, source: str, presets: dict) -> GestureClass:
    name = raw.get("name")
    where = f"{source}: class {name!r}"
    if not isinstance(name, str) or not re.fullmatch(r"[a-z][a-z0-9_]*", name):
        raise LibraryError(f"{where}: name must be snake_case")
    missing = [k for k in _REQUIRED if k not in raw]
    if missing:
        raise LibraryError(f"{where}: missing {missing}")
    unknown = set(raw) - _ALLOWED
    if unknown:
        raise LibraryError(f"{where}: unknown keys {sorted(unknown)}")
    if raw["category"] not in CATEGORIES:
        raise LibraryError(f"{where}: category {raw['category']!r} not in {CATEGORIES}")
    for key, minimum in (("meanings", 1), ("triggers", 3), ("examples", 1)):
        vals = raw[key]
        if not isinstance(vals, list) or len(vals) < minimum or not all(isinstance(v, str) and v.strip() for v in vals):
            raise LibraryError(f"{where}: {key} must be a list of at least {minimum} non-empty strings")
    triggers = [t.strip().lower() for t in raw["triggers"]]
    if len(set(triggers)) != len(triggers):
        raise LibraryError(f"{where}: duplicate triggers")
    for ex in raw["examples"]:
        slots = re.findall(r"\{t(?::([^}]*))?\}", ex)
        if len(slots) != 1:
            raise LibraryError(f"{where}: example {ex!r} needs exactly one {{t}} or {{t:trigger|...}} slot")
        allowed = [a.strip().lower() for a in slots[0].split("|")] if slots[0] else []
        bad = [a for a in allowed if a not in triggers]
        if bad:
            raise LibraryError(f"{where}: example {ex!r} restricts to {bad}, which are not triggers of the class")
    handedness = raw.get("handedness", ["right"])
    if (
        not isinstance(handedness, list)
        or not handedness
        or any(h not in HANDEDNESS for h in handedness)
        or len(set(handedness)) != len(handedness)
        or ("both" in handedness and len(handedness) > 1)
    ):
        raise LibraryError(f"{where}: handedness must be [right], [left], [right, left], [left, right] or [both]")
    if not isinstance(raw["poses"], dict) or not raw["poses"]:
        raise LibraryError(f"{where}: poses must be a non-empty mapping")
    poses = {k: _key_pose(v, f"{where}.poses.{k}", presets) for k, v in raw["poses"].items()}
    stroke = raw["stroke"]
    if not isinstance(stroke, list) or not stroke or any(s not in poses for s in stroke):
        raise LibraryError(f"{where}: stroke must list key pose names from {sorted(poses)}, got {stroke!r}")
    used_arms = {s for p in poses.values() for s in p.arms}
    if handedness == ["both"] and used_arms != set(SIDES):
        raise LibraryError(f"{where}: handedness [both] needs targets for both arms")
    if handedness[0] in SIDES and used_arms != {handedness[0]} and len(used_arms) == 1:
        raise LibraryError(f"{where}: authored variant {handedness[0]!r} but poses move {sorted(used_arms)}")
    for pname, p in poses.items():
        if set(p.arms) != used_arms:
            raise LibraryError(f"{where}: key pose {pname!r} must give targets for every arm the class moves")
    d = DEFAULT_PARAMS
    return GestureClass(
        name=name,
        id=0,
        category=raw["category"],
        family=str(raw["family"]),
        description=str(raw["description"]).strip(),
        meanings=[m.strip() for m in raw["meanings"]],
        triggers=triggers,
        examples=[e.strip() for e in raw["examples"]],
        handedness=list(handedness),
        poses=poses,
        stroke=list(stroke),
        amplitude=_range(raw.get("amplitude", d["amplitude"]), "amplitude", where),
        tempo=_range(raw.get("tempo", d["tempo"]), "tempo", where),
        hold=_range(raw.get("hold", d["hold"]), "hold", where),
        repeat=_range(raw.get("repeat", d["repeat"]), "repeat", where, integer=True),
        segment_s=_range(raw.get("segment_s", d["segment_s"]), "segment_s", where).lo,
        prep_s=_range(raw.get("prep_s", d["prep_s"]), "prep_s", where).lo,
        retract_s=_range(raw.get("retract_s", d["retract_s"]), "retract_s", where).lo,
        emotion=raw.get("emotion"),
        source=source,
        raw=raw,
    )


def _validate_presets(presets: dict, source: str) -> dict[str, dict[str, float]]:
    from robogesture.gestures.hands import CHANNELS

    if not isinstance(presets, dict) or not presets:
        raise LibraryError(f"{source}: hand_presets must be a non-empty mapping")
    out = {}
    for name, chans in presets.items():
        if not isinstance(chans, dict) or set(chans) - set(CHANNELS):
            raise LibraryError(f"{source}: hand preset {name!r} must map channels {CHANNELS} to 0..1")
        vals = {c: float(chans.get(c, 0.0)) for c in CHANNELS}
        if any(not (0.0 <= v <= 1.0) for v in vals.values()):
            raise LibraryError(f"{source}: hand preset {name!r} values must be in [0, 1]")
        out[name] = vals
    return out


def load_library(directory: str | Path | None = None) -> GestureLibrary:
    """Read every ``*.yaml`` in ``directory`` (default ``config/gestures``) into a :class:`GestureLibrary`.

    ``hands.yaml`` holds the hand pose presets (``hand_presets:``); every other file holds
    ``classes:``, a list of class mappings. ``extends: other_class`` copies another class's
    definition and deep-merges the overrides on top. Raises :class:`LibraryError` on any invalid entry.
    """
    if directory is None:
        from robogesture.paths import config_dir

        directory = config_dir() / "gestures"
    directory = Path(directory)
    files = sorted(directory.glob("*.yaml"))
    if not files:
        raise LibraryError(f"no gesture library files in {directory}")
    digest = hashlib.sha256()
    presets: dict | None = None
    raws: list[tuple[dict, str]] = []
    for path in files:
        text = path.read_text()
        digest.update(path.name.encode() + b"\0" + text.encode())
        doc = parse_yaml(text, path.name, LibraryError) or {}
        if "hand_presets" in doc:
            if presets is not None:
                raise LibraryError(f"{path.name}: hand_presets defined twice")
            presets = _validate_presets(doc["hand_presets"], path.name)
        for entry in doc.get("classes", []) or []:
            if not isinstance(entry, dict):
                raise LibraryError(f"{path.name}: each class must be a mapping")
            raws.append((entry, path.name))
    if presets is None:
        raise LibraryError(f"{directory}: no hand_presets (expected in hands.yaml)")

    by_name: dict[str, tuple[dict, str]] = {}
    for entry, src in raws:
        name = entry.get("name")
        if name in by_name:
            raise LibraryError(f"{src}: class {name!r} defined twice (also in {by_name[name][1]})")
        by_name[name] = (entry, src)

    def resolve(name: str, chain: tuple[str, ...] = ()) -> dict:
        entry, src = by_name[name]
        parent = entry.get("extends")
        if parent is None:
            return entry
        if parent not in by_name:
            raise LibraryError(f"{src}: class {name!r} extends unknown class {parent!r}")
        if parent in chain:
            raise LibraryError(f"{src}: extends cycle {' -> '.join((*chain, name, parent))}")
        base = {k: v for k, v in resolve(parent, (*chain, name)).items() if k not in ("extends",)}
        # annotations are never inherited: every class states its own meaning and triggers
        for k in ("name", "description", "meanings", "triggers", "examples", "family", "emotion"):
            base.pop(k, None)
        return deep_merge(base, {k: v for k, v in entry.items() if k != "extends"})

    classes = [_build_class(resolve(n), by_name[n][1], presets) for n in sorted(by_name)]
    for i, c in enumerate(classes):
        c.id = i + 1
    trig_owner: dict[str, list[str]] = {}
    for c in classes:
        for t in c.triggers:
            trig_owner.setdefault(t, []).append(c.name)
    # a trigger shared by classes of different families would make tagging ambiguous
    family_of = {c.name: c.family for c in classes}
    for t, owners in trig_owner.items():
        if len({family_of[o] for o in owners}) > 1:
            raise LibraryError(f"trigger {t!r} is used by classes of different families: {owners}")
    digest.update(json.dumps(sorted(presets.items())).encode())
    return GestureLibrary(classes, presets, digest.hexdigest()[:16])
