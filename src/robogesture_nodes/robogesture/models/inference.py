"""Streaming inference stages (plain classes, no ROS): :class:`AlignerStage` and :class:`GeneratorStage`.

The ROS nodes and the offline CLI run these same objects; :func:`generate_clip` runs them chunk by
chunk over a whole utterance, so offline output equals what the streaming graph produces.

Timeline: chunk ``k`` covers motion frames ``[kT, (k+1)T)``, i.e. audio time
``[kT/fps, (k+1)T/fps)``. Its audio window ends at the chunk end and reaches ``(H + T)/fps`` back
(3 s by default); token frames before the utterance start are padding. With a frame rate for which
a chunk is not a whole number of token frames (Mimi: 12.5 Hz), the window runs to the end of the
token frame containing the chunk end and the time resampling accounts for the offset.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from . import flow
from .aligner import TIME_EPS, Aligner, chunk_code_window, lookahead_frames, window_resample_matrix
from .checkpoint import load_aligner, load_generator
from .config import InferenceConfig
from .dit import Generator, GeneratorInputs
from .joints import JointSpace


def _set_threads(n: int) -> None:
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


@dataclass
class AlignerFeatures:
    """One chunk's aligner output (the content of a /gesture/features message)."""

    chunk_index: int
    first: np.ndarray  # (H + T, d) per motion frame of the window
    shallow: np.ndarray  # (H + T, d)
    deep: np.ndarray  # (H + T, d)
    beat: np.ndarray  # (T, 2)
    probs: np.ndarray  # (num_classes + 1,)
    global_semantic: np.ndarray  # (semantic_dim,)
    class_id: int = 0
    confidence: float = 0.0
    topk_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    topk_probs: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    end_of_utterance: bool = False


class AlignerStage:
    """Buffers streaming codes and emits one :class:`AlignerFeatures` per completed motion chunk.

    ``lookahead_s``: chunk windows end that much (rounded up to whole token frames) after the chunk
    end, so a chunk waits for that audio; ``None`` = the lookahead the aligner was trained with
    (``AlignerConfig.lookahead_s``, default 0). The window keeps its length (the trained positional
    range); the features are still resampled onto the chunk's own motion frames. A model gives
    meaningful anticipation only with the lookahead it was trained on.
    """

    def __init__(self, aligner: Aligner, num_threads: int = 2, topk: int = 5, lookahead_s: float | None = None) -> None:
        self.model = aligner.eval()
        self.cfg = aligner.cfg
        self.lookahead_s = self.cfg.lookahead_s if lookahead_s is None else float(lookahead_s)
        # frames moved relative to chunk_code_window, which already holds the trained lookahead
        self.shift = lookahead_frames(self.cfg, self.lookahead_s) - lookahead_frames(self.cfg)
        self.num_threads = num_threads
        self.topk = min(topk, self.cfg.num_outputs)
        _set_threads(num_threads)
        self._resample_cache: dict[tuple[int, int], torch.Tensor] = {}
        self.reset()

    @classmethod
    def from_dir(cls, directory: str | Path, num_threads: int = 2, topk: int = 5,
                 lookahead_s: float | None = None) -> AlignerStage:  # fmt: skip
        return cls(load_aligner(directory), num_threads, topk, lookahead_s)

    def reset(self) -> None:
        """Start a new utterance."""
        self._codes = np.zeros((0, self.cfg.num_codebooks), dtype=np.int64)
        self._first_index = 0  # absolute token index of self._codes[0]
        self._total = 0  # tokens received in this utterance
        self._next_chunk = 0

    @property
    def chunk_seconds(self) -> float:
        return self.cfg.chunk_frames / self.cfg.fps

    def _window(self, k: int) -> tuple[int, int, float]:
        i_start, i_end, offset = chunk_code_window(self.cfg, k)
        return i_start + self.shift, i_end + self.shift, offset + self.shift / self.cfg.frame_rate

    def _resample(self, length: int, offset: float) -> torch.Tensor | None:
        if length == self.cfg.window_frames and abs(offset - self.model.default_offset) < TIME_EPS:
            return None  # the model's default matrix
        key = (length, int(round(offset * 1e6)))
        if key not in self._resample_cache:
            R = window_resample_matrix(length, self.cfg.frame_rate, self.cfg.window_motion_frames, self.cfg.fps, offset)
            self._resample_cache[key] = torch.from_numpy(R)
        return self._resample_cache[key]

    def push(self, codes: np.ndarray) -> list[AlignerFeatures]:
        """Append token frames (n, K); return the features of every chunk completed by them."""
        codes = np.asarray(codes)
        if codes.ndim != 2 or codes.shape[1] != self.cfg.num_codebooks:
            raise ValueError(
                f"AlignerStage.push: expected codes of shape (n, {self.cfg.num_codebooks}), got {codes.shape}"
            )
        if not np.issubdtype(codes.dtype, np.integer):
            raise ValueError(f"AlignerStage.push: codes must be integers, got {codes.dtype}")
        if codes.size and (codes.min() < 0 or codes.max() >= self.cfg.codebook_size):
            raise ValueError(f"AlignerStage.push: code values must be in [0, {self.cfg.codebook_size})")
        self._codes = np.concatenate([self._codes, codes.astype(np.int64)], axis=0)
        self._total += codes.shape[0]
        out = []
        while self._window(self._next_chunk)[1] <= self._total:
            out.append(self._emit(self._next_chunk))
            self._next_chunk += 1
        self._trim()
        return out

    def flush(self) -> list[AlignerFeatures]:
        """End of utterance: emit the chunks that hold audio but are not complete (padded).

        Without lookahead that is at most the last, partial chunk; with it, the last complete chunks
        may still be waiting for lookahead audio that never comes.
        """
        out = []
        while self._total / self.cfg.frame_rate > self._next_chunk * self.chunk_seconds + TIME_EPS:
            out.append(self._emit(self._next_chunk))
            self._next_chunk += 1
        if out:
            out[-1].end_of_utterance = True
        return out

    def _trim(self) -> None:
        keep_from = max(self._window(self._next_chunk)[0], 0)
        drop = keep_from - self._first_index
        if drop > 0:
            self._codes = self._codes[drop:]
            self._first_index = keep_from

    def _emit(self, k: int) -> AlignerFeatures:
        i_start, i_end, offset = self._window(k)
        L = i_end - i_start
        window = np.zeros((L, self.cfg.num_codebooks), dtype=np.int64)
        pad = np.ones(L, dtype=bool)
        lo, hi = max(i_start, self._first_index), min(i_end, self._total)
        if hi > lo:
            window[lo - i_start : hi - i_start] = self._codes[lo - self._first_index : hi - self._first_index]
            pad[lo - i_start : hi - i_start] = False
        return self.process_window(window, pad, chunk_index=k, resample=self._resample(L, offset))

    def process_window(
        self,
        codes: np.ndarray,
        code_pad: np.ndarray | None = None,
        chunk_index: int = 0,
        resample: torch.Tensor | None = None,
    ) -> AlignerFeatures:
        """Run the aligner on one window of codes (L, K)."""
        _set_threads(self.num_threads)
        with torch.inference_mode():
            c = torch.as_tensor(codes, dtype=torch.int64)[None]
            p = None if code_pad is None or not code_pad.any() else torch.as_tensor(code_pad, dtype=torch.bool)[None]
            out = self.model(c, p, resample)
            probs = torch.softmax(out.logits[0], dim=-1)
            top = probs.topk(self.topk)
        return AlignerFeatures(
            chunk_index=chunk_index,
            first=out.first[0].numpy(),
            shallow=out.shallow[0].numpy(),
            deep=out.deep[0].numpy(),
            beat=out.beat[0].numpy(),
            probs=probs.numpy(),
            global_semantic=out.global_semantic[0].numpy(),
            class_id=int(top.indices[0]),
            confidence=float(top.values[0]),
            topk_ids=top.indices.numpy().astype(np.int32),
            topk_probs=top.values.numpy().astype(np.float32),
        )


@dataclass
class GeneratedChunk:
    chunk_index: int
    positions: np.ndarray  # (T, D) radians, config joint order
    joint_names: tuple[str, ...]
    limit_violations: int  # values outside the joint limits (not clamped here: the filter clamps)
    valid: bool = True  # False: the network produced NaN/Inf; the chunk holds the last pose instead
    end_of_utterance: bool = False


class GeneratorStage:
    """Generates one chunk per call from aligner features, conditioned on its own last H frames."""

    def __init__(self, generator: Generator, joints: JointSpace, cfg: InferenceConfig | None = None) -> None:
        if joints.dim != generator.cfg.num_joints:
            raise ValueError("GeneratorStage: joint space and generator disagree on the number of joints")
        self.model = generator.eval()
        self.joints = joints
        self.cfg = cfg or InferenceConfig()
        self.guidance = flow.Guidance(self.cfg.guidance, self.cfg.history_scale, self.cfg.audio_scale)
        if self.guidance.mode == "history" and self.cfg.history_scale == 1.0:
            self.guidance = flow.Guidance("none")  # identical result with one pass
        _set_threads(self.cfg.num_threads)
        self.reset()

    @classmethod
    def from_dir(cls, directory: str | Path, overrides: dict | None = None) -> GeneratorStage:
        import dataclasses

        generator, joints, cfg = load_generator(directory)
        if overrides:
            cfg = dataclasses.replace(cfg, **overrides)
        return cls(generator, joints, cfg)

    @property
    def history(self) -> np.ndarray:
        """The last H generated frames (radians), the next chunk's past motion."""
        return self._history.copy()

    def reset(self, initial_pose: np.ndarray | None = None) -> None:
        """Start a new utterance from ``initial_pose`` (D,) or (H, D); default: the rest pose."""
        H, D = self.model.cfg.history_frames, self.model.cfg.num_joints
        self._null_history = initial_pose is None and self.cfg.initial_history == "null"
        pose = self.model.rest_pose.numpy() if initial_pose is None else np.asarray(initial_pose, dtype=np.float32)
        if pose.shape == (D,):
            pose = np.repeat(pose[None], H, axis=0)
        if pose.shape != (H, D) or not np.all(np.isfinite(pose)):
            raise ValueError(f"GeneratorStage.reset: initial pose must be finite with shape ({D},) or ({H}, {D})")
        self._history = pose.astype(np.float32)
        self._has_previous = initial_pose is not None and np.asarray(initial_pose).ndim == 2
        self._counter = 0

    def _inputs(self, features: AlignerFeatures | None) -> GeneratorInputs:
        cfg = self.model.cfg
        hist = self.model.normalize(torch.from_numpy(self._history))[None]
        if not cfg.use_audio and not cfg.use_film:
            return GeneratorInputs(hist)
        if features is None:
            raise ValueError("GeneratorStage.step: this generator needs aligner features")
        M = cfg.history_frames + cfg.chunk_frames
        checks = {
            "first": (M, cfg.audio_dim),
            "shallow": (M, cfg.audio_dim),
            "deep": (M, cfg.audio_dim),
            "global_semantic": (cfg.semantic_dim,),
        }
        arrays = {}
        for name, shape in checks.items():
            a = np.asarray(getattr(features, name), dtype=np.float32)
            if a.shape != shape:
                raise ValueError(f"GeneratorStage.step: features.{name} has shape {a.shape}, expected {shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"GeneratorStage.step: features.{name} contains NaN or Inf")
            arrays[name] = torch.from_numpy(a)[None]
        return GeneratorInputs(hist, arrays["first"], arrays["shallow"], arrays["deep"], arrays["global_semantic"])

    def step(self, features: AlignerFeatures | None) -> GeneratedChunk:
        cfg, gen = self.cfg, self.model
        T, D = gen.cfg.chunk_frames, gen.cfg.num_joints
        index = features.chunk_index if features is not None else self._counter
        _set_threads(cfg.num_threads)
        with torch.inference_mode():
            inputs = self._inputs(features)
            P = self.guidance.passes
            hist_drop, audio_drop = self.guidance.drop_flags(1)
            if self._null_history:
                hist_drop = torch.ones_like(hist_drop)
            cond = gen.encode(
                inputs.repeat(P) if P > 1 else inputs, hist_drop, audio_drop if bool(audio_drop.any()) else None
            )
            rng = torch.Generator().manual_seed(int(cfg.seed) * 1_000_003 + int(index))
            noise = torch.randn((1, T, D), generator=rng) * cfg.noise_scale

            def velocity(x: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
                if P > 1:
                    x, tau = x.expand(P, -1, -1), tau.expand(P)
                return self.guidance.combine(gen.velocity(x, tau, cond))

            m1 = flow.integrate(velocity, noise, cfg.steps, cfg.solver)
            q = gen.denormalize(m1)[0].numpy().astype(np.float32)
        valid = bool(np.all(np.isfinite(q)))
        if not valid:
            q = np.repeat(self._history[-1:], T, axis=0)
        elif cfg.blend_frames > 0 and self._has_previous:
            q = self._blend(q)
        self._history = np.concatenate([self._history, q], axis=0)[-gen.cfg.history_frames :]
        self._has_previous = True
        self._null_history = False
        self._counter = index + 1
        return GeneratedChunk(
            index,
            q,
            self.joints.names,
            self.joints.limit_violations(q),
            valid,
            bool(features.end_of_utterance) if features is not None else False,
        )

    def _blend(self, q: np.ndarray) -> np.ndarray:
        """Cross-fade the first frames into a constant-velocity extrapolation of the previous chunk."""
        n = min(self.cfg.blend_frames, q.shape[0])
        last, vel = self._history[-1], self._history[-1] - self._history[-2]
        i = np.arange(1, n + 1, dtype=np.float32)[:, None]
        w = 0.5 * (1.0 + np.cos(np.pi * i / (n + 1)))  # ~1 -> ~0
        out = q.copy()
        out[:n] = w * (last + vel * i) + (1.0 - w) * q[:n]
        return out


@dataclass
class GeneratedClip:
    positions: np.ndarray  # (frames, D)
    chunks: list[GeneratedChunk]
    features: list[AlignerFeatures]

    @property
    def limit_violations(self) -> int:
        return sum(c.limit_violations for c in self.chunks)


def generate_clip(
    aligner: AlignerStage,
    generator: GeneratorStage,
    codes: np.ndarray,
    initial_pose: np.ndarray | None = None,
    piece: int | None = None,
) -> GeneratedClip:
    """Offline whole-utterance generation with the streaming stages, chunk by chunk.

    ``codes`` (N, K) are the utterance's token frames; ``piece`` feeds them in pieces of that many
    frames (default: all at once) -- the result does not depend on it.
    """
    aligner.reset()
    generator.reset(initial_pose)
    codes = np.asarray(codes)
    step = piece or max(len(codes), 1)
    feats: list[AlignerFeatures] = []
    chunks: list[GeneratedChunk] = []
    for start in range(0, len(codes), step):
        for f in aligner.push(codes[start : start + step]):
            feats.append(f)
            chunks.append(generator.step(f))
    for f in aligner.flush():
        feats.append(f)
        chunks.append(generator.step(f))
    D = generator.model.cfg.num_joints
    positions = np.concatenate([c.positions for c in chunks], axis=0) if chunks else np.zeros((0, D), np.float32)
    return GeneratedClip(positions, chunks, feats)
