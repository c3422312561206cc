"""Gesture templates: one canonical trajectory per class and handedness variant, for the generator.

The semantic corpus is made by blending instances of the gesture library into beat motion
(``robogesture.data.blending``: ``beat + w(t) (q(t) - beat)`` on the joints a gesture owns). A
template-input generator (``GeneratorConfig.template_input``) is shown, frame by frame, the
canonical instance of the class it should perform (authored amplitude, mid tempo and hold, fewest
repeats) placed at the gesture's onset, and learns to adapt it to the speech and the motion so far
instead of recalling 138 shapes from a few dozen examples each. The bank lives in the generator's
checkpoint (buffers), so inference needs no library and no IK.

A track is three integers per frame (:data:`TRACK_FIELDS`): the class id (0 = none), the variant
slot (0 = the class's first handedness, 1 = its second; a one-variant class has both slots equal)
and the frame index into the template (the frames since the onset). Frames at or past a template's
length have weight 0: the template is over.

- training: :func:`utterance_track` from a corpus entry's ``semantic`` list (true onsets and variants);
- inference: :class:`TemplateTracker` starts the predicted class's template at the first chunk the
  aligner names it and lets it run to its end (a gesture, once begun, is finished).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .config import TEMPLATE_VARIANTS

TRACK_FIELDS = ("class_id", "slot", "index")
VARIANT_SLOTS = 2


@dataclass
class TemplateBank:
    """Canonical instances: ``pose`` (C, 2, L, D) rad (the rest pose outside the owned joints),
    ``weight`` (C, 2, L) blend weights (0 past an instance's end and for class 0), ``mask`` (C, 2, D)."""

    pose: np.ndarray
    weight: np.ndarray
    mask: np.ndarray
    variants: list[list[str]]  # per class id: the variant names of slots 0 and 1 ([] for class 0)

    @property
    def frames(self) -> int:
        return int(self.weight.shape[2])

    @property
    def num_classes(self) -> int:
        return int(self.weight.shape[0])

    def slot(self, class_id: int, variant: str | None) -> int:
        names = self.variants[int(class_id)] if 0 <= int(class_id) < len(self.variants) else []
        return names.index(variant) if variant in names else 0

    def two_variants(self) -> np.ndarray:
        """(C,) bool: the classes whose two variant slots hold different instances."""
        same_pose = np.all(self.pose[:, 0] == self.pose[:, 1], axis=(1, 2))
        return ~(same_pose & np.all(self.weight[:, 0] == self.weight[:, 1], axis=1))

    def lengths(self) -> np.ndarray:
        """(C, 2) frames of each template (the last frame with weight > 0, plus one)."""
        w = self.weight > 0
        last = w.shape[2] - np.argmax(w[..., ::-1], axis=2)
        return np.where(w.any(axis=2), last, 0)


def build_template_bank(
    num_outputs: int,
    robot=None,
    library=None,
    samples_per_variant: int | None = None,
    cache_dir=None,
    seed: int = 0,
    classes: Sequence[str] | None = None,
) -> TemplateBank:
    """The bank for class ids 0..num_outputs-1 from the gesture library (IK solved or read from the
    synthesis cache: the same key poses the corpus was made with). ``classes``: only these get a
    template (the others none); solving every class from scratch takes minutes."""
    from robogesture.data.pipeline import load_synth_config
    from robogesture.gestures.generator import GestureGenerator
    from robogesture.gestures.library import load_library
    from robogesture.paths import out_dir
    from robogesture.robot import RobotConfig

    robot = robot or RobotConfig.load()
    lib = library or load_library()
    if samples_per_variant is None:
        samples_per_variant = int(load_synth_config()["gestures"]["samples_per_variant"])
    gen = GestureGenerator(
        lib,
        robot,
        samples_per_variant=samples_per_variant,
        cache_dir=out_dir() / "cache" if cache_dir is None else cache_dir,
    )
    instances: dict[tuple[int, int], object] = {}
    variants: list[list[str]] = [[] for _ in range(num_outputs)]
    for cls in lib if classes is None else [lib[n] for n in classes]:
        if not 0 < cls.id < num_outputs:
            raise ValueError(f"gesture class {cls.name!r} has id {cls.id}, outside the model's 1..{num_outputs - 1}")
        names = list(cls.handedness[:VARIANT_SLOTS])
        names += names[-1:] * (VARIANT_SLOTS - len(names))
        variants[cls.id] = names
        for s, variant in enumerate(names):
            rng = np.random.default_rng((seed, cls.id, s))
            instances[(cls.id, s)] = gen.instance(
                cls.name,
                rng,
                variant=variant,
                tempo=0.5 * (cls.tempo.lo + cls.tempo.hi),
                hold=0.5 * (cls.hold.lo + cls.hold.hi),
                repeat=cls.repeat[0],
            )
    gen.save_cache()  # key poses solved here are not solved again
    L = max(len(i) for i in instances.values()) + 1  # the last frame is always past every template
    D = robot.dim
    pose = np.repeat(np.asarray(robot.rest, np.float32)[None, None, None], num_outputs, 0).repeat(VARIANT_SLOTS, 1)
    pose = np.ascontiguousarray(np.repeat(pose, L, 2))
    weight = np.zeros((num_outputs, VARIANT_SLOTS, L), np.float32)
    mask = np.zeros((num_outputs, VARIANT_SLOTS, D), bool)
    for (c, s), inst in instances.items():
        n = len(inst)
        pose[c, s, :n][:, inst.mask] = inst.q[:, inst.mask]
        weight[c, s, :n] = inst.weight
        mask[c, s] = inst.mask
    return TemplateBank(pose, weight, mask, variants)


def utterance_track(semantic: Sequence[Mapping], num_frames: int, bank: TemplateBank) -> np.ndarray:
    """(num_frames, 3) int32 track of an utterance from its gestures (``start_frame``, ``class_id``,
    ``params.variant``): each frame follows the latest gesture begun at or before it."""
    track = np.zeros((num_frames, 3), np.int32)
    frames = np.arange(num_frames)
    for g in sorted(semantic, key=lambda g: int(g["start_frame"])):
        a, c = int(g["start_frame"]), int(g["class_id"])
        if not 0 < c < bank.num_classes or a >= num_frames:
            continue
        a0 = max(a, 0)
        variant = g.get("variant") or (g.get("params") or {}).get("variant")
        track[a0:, 0] = c
        track[a0:, 1] = bank.slot(c, variant)
        track[a0:, 2] = frames[a0:] - a
    return track


class TemplateTracker:
    """The template track of a stream, one chunk at a time (inference).

    A class the aligner names (top-1, not "none", ``confidence`` >= ``min_confidence``) starts its
    template ``onset_frames`` after the first frame of that chunk when it was not named for the
    chunk before and no template is still running: a gesture, once begun, runs to its end, and a
    class named for several chunks in a row (one long gesture) starts once. Its variant slot is 0,
    or with ``two_variants`` (C,) bool (the classes whose two slots differ) and ``variant="random"``
    drawn with even odds from the ``seed`` of :meth:`reset` (the audio cannot tell the handedness).
    """

    def __init__(
        self,
        lengths: np.ndarray,
        chunk_frames: int,
        min_confidence: float = 0.0,
        two_variants: np.ndarray | None = None,
        variant: str = "first",
        onset_frames: int = 0,
    ) -> None:
        self.lengths = np.asarray(lengths)
        self.T = int(chunk_frames)
        self.min_confidence = float(min_confidence)
        if variant not in TEMPLATE_VARIANTS:
            raise ValueError(f"TemplateTracker: variant must be one of {TEMPLATE_VARIANTS}, got {variant!r}")
        if not 0 <= int(onset_frames) < self.T:
            raise ValueError(f"TemplateTracker: onset_frames must be in [0, {self.T}), got {onset_frames}")
        n = len(self.lengths)
        self.two_variants = np.zeros(n, bool) if two_variants is None else np.asarray(two_variants, bool)
        if self.two_variants.shape != (n,):
            raise ValueError(f"TemplateTracker: two_variants must have shape ({n},)")
        self.variant, self.onset_frames = variant, int(onset_frames)
        self.reset()

    def reset(self, seed=0) -> None:
        """A new utterance; ``seed`` (an int or a sequence of ints) draws its variant slots."""
        self.frame = 0  # frames of the utterance so far
        self.class_id, self.onset, self.named, self.slot = 0, 0, 0, 0
        self.active = 0  # the class whose template runs in the chunk last stepped (0: none)
        self.started: list[tuple[int, int]] = []  # (class id, onset frame) of every template begun
        self._rng = np.random.default_rng(seed)

    def running(self, at_frame: int) -> bool:
        return self.class_id > 0 and at_frame - self.onset < int(self.lengths[self.class_id, 0])

    def step(self, class_id: int, confidence: float, chunk_index: int | None = None) -> np.ndarray:
        """The (T, 3) track of chunk ``chunk_index`` (default: the next one), given the aligner's
        answer for it."""
        if chunk_index is not None:
            self.frame = int(chunk_index) * self.T
        c = int(class_id) if 0 < int(class_id) < len(self.lengths) and confidence >= self.min_confidence else 0
        if c and c != self.named and not self.running(self.frame):
            self.class_id, self.onset = c, self.frame + self.onset_frames
            self.slot = int(self._rng.random() < 0.5) if self.variant == "random" and self.two_variants[c] else 0
            self.started.append((c, self.onset))
        self.named = c
        track = np.zeros((self.T, 3), np.int32)
        self.active = self.class_id if self.running(self.frame) else 0
        if self.class_id > 0:
            track[:, 0] = self.class_id
            track[:, 1] = self.slot
            track[:, 2] = np.arange(self.frame, self.frame + self.T) - self.onset
        self.frame += self.T
        return track
