"""The training-data contract: :class:`GestureBatch`, a batch of aligned audio/motion windows.

One sample is one motion chunk with its context (defaults: T = 30 frames at 30 fps, history 2T):

===================  =====================  ===============================================
field                shape / dtype          meaning
===================  =====================  ===============================================
codes                (B, L, K) int64        tokenizer codes of the 3T audio window, L =
                                            ceil(3T/fps * frame_rate); the last code frame
                                            ends at the end of the current chunk
code_pad             (B, L) bool or None    True where a code frame lies before the
                                            utterance start (padding); None = none
motion               (B, H + T, D) float32  joint positions (rad), config joint order:
                                            history H frames then the current chunk's T
beat                 (B, T, 2) float32      [Norm(Resample(||qdot||)), Norm(onset)] in [0, 1]
frame_class          (B, T) int64           per-frame semantic class id (0 = none)
semantic_mask        (B, T) bool            frames inside semantic intervals (W_t)
label                (B,) int64             the chunk's class label (0 = none)
history_valid        (B,) bool or None      False: no real history (utterance start); the
                                            history is then treated as masked
source               (B,) int64 or None     index into ``source_names`` (dataset source)
keyword              (B, L) int64 or None   per code frame: class of the trigger word
                                            spoken there (0 = none, -1 = padding)
template             (B, T, 3) int64 or None  per chunk frame: template class, variant slot,
                                            frames since its onset (models/templates.py)
===================  =====================  ===============================================
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from .config import AlignerConfig


@dataclass
class GestureBatch:
    codes: torch.Tensor
    motion: torch.Tensor
    beat: torch.Tensor
    frame_class: torch.Tensor
    semantic_mask: torch.Tensor
    label: torch.Tensor
    code_pad: torch.Tensor | None = None
    history_valid: torch.Tensor | None = None
    source: torch.Tensor | None = None
    keyword: torch.Tensor | None = None
    template: torch.Tensor | None = None
    source_names: tuple[str, ...] = ()

    @property
    def size(self) -> int:
        return int(self.codes.shape[0])

    def history(self, history_frames: int) -> torch.Tensor:
        return self.motion[:, :history_frames]

    def target(self, history_frames: int) -> torch.Tensor:
        return self.motion[:, history_frames:]

    def to(self, device: torch.device | str) -> GestureBatch:
        moved = {
            f.name: (v.to(device) if isinstance(v, torch.Tensor) else v)
            for f in dataclasses.fields(self)
            for v in [getattr(self, f.name)]
        }
        return GestureBatch(**moved)

    def select(self, index: torch.Tensor | slice) -> GestureBatch:
        """A sub-batch (rows ``index``)."""
        picked = {
            f.name: (v[index] if isinstance(v, torch.Tensor) else v)
            for f in dataclasses.fields(self)
            for v in [getattr(self, f.name)]
        }
        return GestureBatch(**picked)

    def validate(self, aligner: AlignerConfig, num_joints: int) -> None:
        """Raise ValueError with a clear message if the batch does not fit the configs."""
        B = self.size
        T, H = aligner.chunk_frames, aligner.history_frames
        L, K = aligner.window_frames, aligner.num_codebooks

        def expect(name: str, t: torch.Tensor | None, shape: tuple[int, ...], kinds: tuple[torch.dtype, ...]):
            if t is None:
                return
            if tuple(t.shape) != shape:
                raise ValueError(f"GestureBatch.{name}: expected shape {shape}, got {tuple(t.shape)}")
            if t.dtype not in kinds:
                raise ValueError(f"GestureBatch.{name}: expected dtype in {kinds}, got {t.dtype}")

        ints = (torch.int64, torch.int32)
        floats = (torch.float32, torch.float64)
        expect("codes", self.codes, (B, L, K), ints)
        expect("motion", self.motion, (B, H + T, num_joints), floats)
        expect("beat", self.beat, (B, T, 2), floats)
        expect("frame_class", self.frame_class, (B, T), ints)
        expect("semantic_mask", self.semantic_mask, (B, T), (torch.bool,))
        expect("label", self.label, (B,), ints)
        expect("code_pad", self.code_pad, (B, L), (torch.bool,))
        expect("history_valid", self.history_valid, (B,), (torch.bool,))
        expect("source", self.source, (B,), ints)
        expect("keyword", self.keyword, (B, L), ints)
        expect("template", self.template, (B, T, 3), ints)
        if B == 0:
            raise ValueError("GestureBatch is empty")
        codes = self.codes
        if codes.min() < 0 or codes.max() >= aligner.codebook_size:
            raise ValueError(
                f"GestureBatch.codes: values must be in [0, {aligner.codebook_size}), "
                f"got [{int(codes.min())}, {int(codes.max())}]"
            )
        for name in ("motion", "beat"):
            if not torch.isfinite(getattr(self, name)).all():
                raise ValueError(f"GestureBatch.{name} contains NaN or Inf")
        n_out = aligner.num_outputs
        for name in ("label", "frame_class"):
            t = getattr(self, name)
            if t.min() < 0 or t.max() >= n_out:
                raise ValueError(f"GestureBatch.{name}: class ids must be in [0, {n_out}), got max {int(t.max())}")
        if self.keyword is not None and (self.keyword.min() < -1 or self.keyword.max() >= n_out):
            raise ValueError(
                f"GestureBatch.keyword: class ids must be in [-1, {n_out}), got max {int(self.keyword.max())}"
            )
        if self.source is not None and self.source_names and int(self.source.max()) >= len(self.source_names):
            raise ValueError("GestureBatch.source index outside source_names")

    @classmethod
    def collate(cls, samples: Sequence[Mapping[str, np.ndarray]], source_names: Sequence[str] = ()) -> GestureBatch:
        """Stack per-sample numpy dicts (keys = field names, without the batch axis) into a batch."""
        if not samples:
            raise ValueError("GestureBatch.collate: no samples")

        def stack(key: str, dtype: torch.dtype) -> torch.Tensor | None:
            if key not in samples[0] or samples[0][key] is None:
                return None
            return torch.as_tensor(np.stack([np.asarray(s[key]) for s in samples]), dtype=dtype)

        return cls(
            codes=stack("codes", torch.int64),
            motion=stack("motion", torch.float32),
            beat=stack("beat", torch.float32),
            frame_class=stack("frame_class", torch.int64),
            semantic_mask=stack("semantic_mask", torch.bool),
            label=stack("label", torch.int64),
            code_pad=stack("code_pad", torch.bool),
            history_valid=stack("history_valid", torch.bool),
            source=stack("source", torch.int64),
            keyword=stack("keyword", torch.int64),
            template=stack("template", torch.int64),
            source_names=tuple(source_names),
        )
