"""A small synthetic audio-code/motion task for tests and smoke runs of the training loop.

Not speech: codes are generated so that each property of the motion is recoverable from them.
An utterance moves every joint along a smooth sinusoid (amplitude and phase per joint, one
frequency per utterance) plus class-specific "semantic gestures" (a smooth bump of a per-class
joint pattern) inside semantic intervals. Codebook 0 carries the frequency, codebook 1 the class
of the active semantic interval, codebook 2 marks onsets; further codebooks are noise. Windows are
cut exactly like the streaming stages cut them (:func:`chunk_code_window`), so a model trained here
can be run through :class:`AlignerStage` / :class:`GeneratorStage`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from .aligner import chunk_code_window
from .batch import GestureBatch
from .config import AlignerConfig, GeneratorConfig, InferenceConfig, ModelConfig
from .joints import JointSpace


@dataclass
class SyntheticUtterance:
    codes: np.ndarray  # (N, K) token frames from t = 0
    motion: np.ndarray  # (H + F, D): H frames before t = 0, then F frames
    frame_class: np.ndarray  # (H + F,) class id per motion frame (0 = none)
    onset: np.ndarray  # (N,) onset strength per token frame, [0, 1]
    speed_scale: float  # joint-speed normaliser used for the beat target


class SyntheticTask:
    """Generates utterances and training windows for a given aligner config and joint space."""

    def __init__(
        self,
        cfg: AlignerConfig,
        joints: JointSpace,
        seed: int = 0,
        frequencies: tuple[float, ...] = (0.35, 0.6, 0.9),
        semantic: bool = True,
    ) -> None:
        self.cfg = cfg
        self.joints = joints
        self.frequencies = frequencies
        rng = np.random.default_rng(seed + 7919)
        D = joints.dim
        hand = np.asarray(joints.hand, dtype=bool)
        C = cfg.num_classes
        patterns = rng.normal(0.0, 0.25, size=(C + 1, D))
        patterns[:, hand] *= 2.0
        patterns[0] = 0.0
        self.patterns = patterns
        mid = 0.5 * (np.asarray(joints.lower) + np.asarray(joints.upper))
        self.offset = mid
        span = 0.5 * (np.asarray(joints.upper) - np.asarray(joints.lower))
        self.max_amp = np.minimum(0.8, 0.35 * span)
        Q = cfg.codebook_size // 4
        if Q < len(frequencies):
            raise ValueError("SyntheticTask: codebook_size too small for the number of frequencies")
        self.Q = Q
        self.num_classes = min(C, Q) if semantic else 0  # classes used (each needs its own code band)

    def utterance(self, rng: np.random.Generator, seconds: float) -> SyntheticUtterance:
        cfg, D = self.cfg, self.joints.dim
        H, fps, fr = cfg.history_frames, cfg.fps, cfg.frame_rate
        F = int(round(seconds * fps))
        N = int(round(seconds * fr))
        f_idx = int(rng.integers(len(self.frequencies)))
        f = self.frequencies[f_idx]
        amp = rng.uniform(0.3, 1.0, size=D) * self.max_amp
        phase = rng.uniform(0, 2 * np.pi, size=D)
        t = (np.arange(H + F) - H) / fps
        motion = self.offset + amp * np.sin(2 * np.pi * f * t[:, None] + phase)
        frame_class = np.zeros(H + F, dtype=np.int64)
        intervals = []
        cursor = rng.uniform(0.2, 1.0)
        while cursor < seconds - 0.8 and self.num_classes > 0:
            length = rng.uniform(0.6, 1.2)
            c = int(rng.integers(1, self.num_classes + 1))
            intervals.append((cursor, min(cursor + length, seconds), c))
            cursor += length + rng.uniform(0.4, 1.6)
        for t0, t1, c in intervals:
            u = (t - t0) / (t1 - t0)
            inside = (u >= 0) & (u <= 1)
            motion[inside] += self.patterns[c] * np.sin(np.pi * u[inside])[:, None] ** 2
            frame_class[inside] = c
        # codes
        Q, K = self.Q, cfg.num_codebooks
        tc = (np.arange(N) + 0.5) / fr
        codes = rng.integers(0, cfg.codebook_size, size=(N, K))
        band0 = max(Q // len(self.frequencies), 1)
        codes[:, 0] = f_idx * band0 + rng.integers(0, band0, size=N)
        if K > 1:
            bandc = max(Q // max(self.num_classes, 1), 1)
            cls_tok = np.zeros(N, dtype=np.int64)
            for t0, t1, c in intervals:
                cls_tok[(tc >= t0) & (tc <= t1)] = c
            sem = Q + (cls_tok - 1) * bandc + rng.integers(0, bandc, size=N)
            noise = rng.integers(2 * Q, 4 * Q, size=N)
            codes[:, 1] = np.where(cls_tok > 0, sem, noise)
        onset = np.zeros(N)
        on_frames = np.flatnonzero(rng.random(N) < 2.0 / fr)
        onset[on_frames] = 1.0
        onset = np.maximum(onset, 0.5 * (np.roll(onset, 1) + np.roll(onset, -1)))
        if K > 2:
            codes[:, 2] = np.where(onset >= 1.0, rng.integers(3 * Q, 4 * Q, size=N), rng.integers(0, 3 * Q, size=N))
        speed = np.linalg.norm(np.diff(motion, axis=0), axis=1)
        return SyntheticUtterance(
            codes.astype(np.int64), motion.astype(np.float32), frame_class, onset, float(max(speed.max(), 1e-6))
        )

    def windows(self, utt: SyntheticUtterance) -> list[dict[str, np.ndarray]]:
        """One training sample per complete chunk of the utterance (GestureBatch fields, no batch axis)."""
        cfg = self.cfg
        H, T, fps, fr = cfg.history_frames, cfg.chunk_frames, cfg.fps, cfg.frame_rate
        F = utt.motion.shape[0] - H
        N = utt.codes.shape[0]
        speed = np.concatenate([[0.0], np.linalg.norm(np.diff(utt.motion, axis=0), axis=1)]) / utt.speed_scale
        tc = (np.arange(N) + 0.5) / fr
        out = []
        for k in range(F // T):
            i0, i1, _ = chunk_code_window(cfg, k)
            if i1 > N:
                break
            idx = np.arange(i0, i1)
            pad = (idx < 0) | (idx >= N)
            codes = np.zeros((len(idx), cfg.num_codebooks), dtype=np.int64)
            codes[~pad] = utt.codes[idx[~pad]]
            m = utt.motion[k * T : k * T + H + T]
            fc = utt.frame_class[k * T + H : k * T + H + T]
            tm = (k * T + np.arange(T) + 0.5) / fps
            beat = np.stack([np.clip(speed[k * T + H : k * T + H + T], 0, 1), np.interp(tm, tc, utt.onset)], axis=1)
            counts = np.bincount(fc, minlength=cfg.num_outputs)
            counts[0] = 0
            label = int(counts.argmax()) if counts.max() >= T // 3 else 0
            out.append(
                {
                    "codes": codes,
                    "code_pad": pad,
                    "motion": m,
                    "beat": beat.astype(np.float32),
                    "frame_class": fc,
                    "semantic_mask": fc > 0,
                    "label": np.int64(label),
                    "history_valid": np.bool_(True),
                }
            )
        return out


class SyntheticGestureData:
    """In-memory synthetic windows; calling it with an epoch number yields shuffled GestureBatches."""

    def __init__(
        self,
        cfg: AlignerConfig,
        joints: JointSpace,
        utterances: int = 32,
        seconds: float = 6.0,
        batch_size: int = 16,
        seed: int = 0,
        task_seed: int = 0,
        frequencies: tuple[float, ...] = (0.35, 0.6, 0.9),
        semantic: bool = True,
    ) -> None:
        self.task = SyntheticTask(cfg, joints, task_seed, frequencies, semantic)
        rng = np.random.default_rng(seed)
        self.samples = [w for _ in range(utterances) for w in self.task.windows(self.task.utterance(rng, seconds))]
        if not self.samples:
            raise ValueError("SyntheticGestureData: utterances too short for one window")
        self.batch_size = batch_size
        self.seed = seed

    def __len__(self) -> int:
        return max(len(self.samples) // self.batch_size, 1)

    def __call__(self, epoch: int) -> Iterator[GestureBatch]:
        order = np.random.default_rng((self.seed, epoch)).permutation(len(self.samples))
        for b in range(len(self)):
            pick = order[b * self.batch_size : (b + 1) * self.batch_size]
            yield GestureBatch.collate([self.samples[i] for i in pick])

    def motion_statistics(self) -> tuple[np.ndarray, np.ndarray]:
        m = np.concatenate([s["motion"] for s in self.samples], axis=0)
        return m.mean(axis=0), m.std(axis=0)


def tiny_model_config(
    num_joints: int = 6, frame_rate: float = 25.0, codebook_size: int = 64, num_codebooks: int = 4, num_classes: int = 4
) -> ModelConfig:
    """A model config small enough to train on the synthetic task in seconds (tests, smoke runs)."""
    aligner = AlignerConfig(
        num_codebooks=num_codebooks,
        codebook_size=codebook_size,
        frame_rate=frame_rate,
        num_classes=num_classes,
        d_model=16,
        num_layers=2,
        num_heads=2,
        ff_mult=2.0,
        dropout=0.0,
        semantic_dim=8,
    )
    generator = GeneratorConfig(
        num_joints=num_joints, d_model=32, num_blocks=2, num_heads=2, mlp_mult=2.0, time_freq_dim=32
    )
    return ModelConfig(
        aligner=aligner,
        generator=generator,
        inference=InferenceConfig(steps=2, num_threads=1, guidance="none", noise_scale=0.5),
    )
