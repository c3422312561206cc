"""Retrieval baseline: motion matching on audio features of the training set, blended at the seams.

The baseline the evaluation issue asks for beside the learned model (docs/EVAL.md, "Baselines on
the same data"). It is built from the train split of one or more corpora and then answers the
harness exactly like :class:`robogesture.evaluation.backend.ModelBackend` does, so the two are
scored by the same code.

Index. Every 1 s chunk (T = 30 frames) of a training utterance becomes one entry: an audio feature
vector and the chunk's ground-truth motion (T, D). The audio feature of a chunk has three blocks,
each computed on the whole utterance and then cut at the chunk boundaries:

- ``onset``: the project's onset strength (``robogesture.audio.onset.onset_strength``, the beat
  target's channel: peak-normalized per utterance) on the 30 motion frames of the chunk, smoothed
  with a Gaussian of ``onset_sigma`` frames so that onsets a frame or two apart still match;
- ``energy``: log RMS (dB, floored at -100 dB) of the audio in ``energy_bins`` equal sub-windows;
- ``codes``: the histogram of the tokenizer's first-codebook codes in the chunk (the coarse,
  phone-like codebook of the shipped rvq_mel tokenizer), as square roots of frequencies
  (Hellinger geometry: the L2 distance between two such vectors is the Hellinger distance).

Each block is divided by the square root of its total variance over the training entries (so a
random pair of chunks is about 2 apart in every block) and weighted by ``weights``.

Search. The chunks of a query utterance are matched in order. The cost of a training entry is the
weighted squared audio distance plus ``pose_weight`` times the squared, per-joint-std-normalized
distance of its first frame to where the motion is going (last pose + last velocity): classic
motion matching, which keeps the seams small. The entry that follows the previously chosen one in
its own utterance gets its cost multiplied by ``1 - continuity`` (a bonus for staying in one take).
Ties go to the lower index: the search is deterministic.

Seams. A successor entry continues its predecessor exactly (no blending). Any other entry is moved
by a decaying offset: o = (last pose + last velocity) - first frame of the entry, applied with a
raised-cosine weight from 1 at the seam to 0 after ``blend_frames``, so position and velocity are
continuous at the seam and the rest of the chunk is the training motion untouched. The result is
clipped to the joint limits.

What the harness gets: ``utterance`` (no semantic probabilities: the baseline has no semantic
head, so the harness reports those figures as unavailable), ``generate_chunks`` (one chunk from a
given history and a given chunk's audio features: the eclipse swap and shuffle probes are
meaningful for retrieval), and ``grad_norms``, which raises ``NotImplementedError`` (nothing is
differentiable here; the harness reports the gradient figures as unavailable).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from robogesture.evaluation.backend import UtteranceRun

BLOCKS = ("onset", "energy", "codes")
NO_SEMANTIC_HEAD = "retrieval baseline has no semantic head"


@dataclass(frozen=True)
class RetrievalConfig:
    chunk_frames: int = 30  # T, frames per retrieved chunk (1 s at 30 fps)
    history_frames: int = 60  # past-motion context the eclipse probes hand in (only the last 2 frames are used)
    onset_sigma: float = 1.5  # frames
    energy_bins: int = 10
    weight_onset: float = 1.0
    weight_energy: float = 1.0
    weight_codes: float = 1.0
    pose_weight: float = 0.5  # weight of the first-frame pose distance relative to the audio distance
    continuity: float = 0.1  # relative cost bonus for the entry that follows the previous one
    blend_frames: int = 12  # frames over which the seam offset decays to 0

    def __post_init__(self) -> None:
        if self.chunk_frames < 2 or self.history_frames < 2 or self.energy_bins < 1:
            raise ValueError("RetrievalConfig: chunk_frames and history_frames must be >= 2, energy_bins >= 1")
        if not 1 <= self.blend_frames <= self.chunk_frames:
            raise ValueError(f"RetrievalConfig.blend_frames must be in [1, {self.chunk_frames}]")
        if not 0.0 <= self.continuity < 1.0:
            raise ValueError("RetrievalConfig.continuity must be in [0, 1)")
        for name in ("onset_sigma", "weight_onset", "weight_energy", "weight_codes", "pose_weight"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"RetrievalConfig.{name} must be finite and >= 0")

    @property
    def weights(self) -> tuple[float, float, float]:
        return (self.weight_onset, self.weight_energy, self.weight_codes)


class ChunkFeaturizer:
    """Raw (unscaled) per-chunk audio features of an utterance: onset, energy and code-histogram blocks."""

    def __init__(self, tokenizer, fps: int, config: RetrievalConfig) -> None:
        self.tokenizer = tokenizer
        self.fps = int(fps)
        self.cfg = config
        self.chunk_seconds = config.chunk_frames / self.fps
        self.sizes = (config.chunk_frames, config.energy_bins, int(tokenizer.codebook_size))

    @property
    def sample_rate(self) -> int:
        return int(self.tokenizer.sample_rate)

    def prepare(self, audio: np.ndarray, sr: int) -> np.ndarray:
        """Mono float32 audio at the tokenizer's rate, zero-padded to a whole number of chunks."""
        from robogesture.audio.resample import resample

        x = np.asarray(audio, dtype=np.float32)
        if x.ndim != 1:
            raise ValueError(f"retrieval: expected mono 1-D audio, got shape {x.shape}")
        if x.size and not np.isfinite(x).all():
            raise ValueError("retrieval: audio contains NaN/Inf samples")
        if sr != self.sample_rate:
            x = resample(x, sr, self.sample_rate)
        per_chunk = int(round(self.chunk_seconds * self.sample_rate))
        n = max(1, int(math.ceil(x.size / per_chunk - 1e-9)))
        return np.concatenate([x, np.zeros(n * per_chunk - x.size, np.float32)])

    def __call__(self, audio: np.ndarray) -> np.ndarray:
        """Features (chunks, F) of audio already :meth:`prepare`-d."""
        from scipy.ndimage import gaussian_filter1d

        from robogesture.audio.onset import onset_strength

        cfg, sr = self.cfg, self.sample_rate
        per_chunk = int(round(self.chunk_seconds * sr))
        n = audio.size // per_chunk
        T = cfg.chunk_frames
        onset = onset_strength(audio, sr, self.fps, n_frames=n * T).astype(np.float64)
        if cfg.onset_sigma > 0:
            onset = gaussian_filter1d(onset, cfg.onset_sigma, mode="nearest")
        onset = onset.reshape(n, T)

        chunks = audio[: n * per_chunk].astype(np.float64).reshape(n, per_chunk)
        edges = np.linspace(0, per_chunk, cfg.energy_bins + 1).round().astype(int)
        rms = np.stack([np.sqrt(np.mean(chunks[:, a:b] ** 2, axis=1)) for a, b in zip(edges[:-1], edges[1:])], axis=1)
        energy = 20.0 * np.log10(np.maximum(rms, 1e-5))

        codes = self.tokenizer.encode(audio, pad_end=True)
        V = self.sizes[2]
        hist = np.zeros((n, V))
        rate = float(self.tokenizer.frame_rate)
        for k in range(n):  # code frame i starts at i / rate: it belongs to the chunk holding that time
            i0 = int(math.ceil(k * self.chunk_seconds * rate - 1e-9))
            i1 = min(len(codes), int(math.ceil((k + 1) * self.chunk_seconds * rate - 1e-9)))
            if i1 > i0:
                hist[k] = np.bincount(codes[i0:i1, 0], minlength=V)[:V] / (i1 - i0)
        return np.concatenate([onset, energy, np.sqrt(hist)], axis=1)


@dataclass
class RetrievalIndex:
    """The training entries: scaled features (N, F), motions (N, T, D), successor links, provenance."""

    features: np.ndarray  # (N, F) scaled and weighted: the squared L2 distance is the audio cost
    motion: np.ndarray  # (N, T, D) float32
    successor: np.ndarray  # (N,) index of the next chunk of the same utterance, -1 at the end
    source: list[tuple[str, int]]  # (utterance id, chunk index) per entry
    scale: np.ndarray  # (F,) multiplier applied to raw features
    pose_std: np.ndarray  # (D,) per-joint std of the training motion (floored)

    def __len__(self) -> int:
        return len(self.features)


def _block_scale(raw: np.ndarray, sizes: Sequence[int], weights: Sequence[float]) -> np.ndarray:
    """Per-feature multiplier: weight_b / sqrt(total variance of block b), normalized by the weight sum."""
    scale = np.zeros(raw.shape[1])
    total = float(sum(weights)) or 1.0
    start = 0
    for size, w in zip(sizes, weights):
        block = raw[:, start : start + size]
        var = float(np.sum(np.var(block, axis=0)))
        scale[start : start + size] = math.sqrt(w / total) / math.sqrt(var) if var > 1e-12 else 0.0
        start += size
    return scale


class RetrievalBackend:
    """Motion matching over a :class:`RetrievalIndex`; the harness's ``backend`` interface."""

    name = "retrieval"
    semantic_unavailable = NO_SEMANTIC_HEAD

    def __init__(
        self,
        index: RetrievalIndex,
        featurizer: ChunkFeaturizer,
        joints,
        rest_pose: np.ndarray,
        config: RetrievalConfig,
        info: dict | None = None,
    ) -> None:
        if len(index) == 0:
            raise ValueError("retrieval: the index is empty (no training chunks)")
        if index.motion.shape[1] != config.chunk_frames:
            raise ValueError(
                f"retrieval: index chunks have {index.motion.shape[1]} frames, the config {config.chunk_frames}"
            )
        if index.motion.shape[2] != joints.dim or len(rest_pose) != joints.dim:
            raise ValueError(f"retrieval: index motion has {index.motion.shape[2]} joints, the robot {joints.dim}")
        self.index = index
        self.featurizer = featurizer
        self.joints = joints
        self.rest_pose = np.asarray(rest_pose, np.float64)
        self.cfg = config
        self.info = dict(info or {})
        self._sq = np.einsum("nf,nf->n", index.features, index.features)
        self._first = index.motion[:, 0, :].astype(np.float64) / index.pose_std
        self._first_sq = np.einsum("nd,nd->n", self._first, self._first)
        self._lo, self._hi = np.asarray(joints.lower), np.asarray(joints.upper)
        self.last_matches: list[int] = []  # entries chosen for the last utterance (diagnostics, tests)

    # ------------------------------------------------------------------ building
    @classmethod
    def build(
        cls,
        corpora: Sequence[Any],
        split: str = "train",
        max_utterances: int | None = 2000,
        seed: int = 0,
        tokenizer=None,
        config: RetrievalConfig | None = None,
        progress: bool = True,
    ) -> RetrievalBackend:
        """Index the ``split`` utterances of ``corpora`` (Corpus objects or folders).

        ``max_utterances`` caps the total (a seeded random subset, spread over the corpora in
        proportion to their size); None takes every utterance.
        """
        import time

        from tqdm import tqdm

        from robogesture.data.corpus import Corpus
        from robogesture.models.joints import JointSpace
        from robogesture.robot import RobotConfig

        cfg = config or RetrievalConfig()
        t0 = time.perf_counter()
        corps = [c if isinstance(c, Corpus) else Corpus(c) for c in corpora]
        if not corps:
            raise ValueError("retrieval: no corpus to build the index from")
        robot = RobotConfig.load()
        fps = corps[0].fps
        for c in corps:
            if list(c.meta.get("joint_names", [])) != list(robot.joint_names):
                raise ValueError(f"retrieval: {c.root} joints differ from config/robot.yaml")
            if c.fps != fps:
                raise ValueError(f"retrieval: {c.root} is at {c.fps} fps, {corps[0].root} at {fps}")
        if tokenizer is None:
            from robogesture.audio.tokenizer import make_tokenizer

            tokenizer = make_tokenizer()
        featurizer = ChunkFeaturizer(tokenizer, fps, cfg)

        items = [(c, e) for c in corps for e in c.split(split)]
        if not items:
            raise ValueError(f"retrieval: the corpora have no {split!r} utterances")
        if max_utterances is not None and len(items) > max_utterances:
            pick = np.sort(np.random.default_rng(seed).choice(len(items), int(max_utterances), replace=False))
            items = [items[i] for i in pick]
        T = cfg.chunk_frames
        feats, motions, source, successor = [], [], [], []
        for c, e in tqdm(items, desc="retrieval index", disable=not progress, leave=False):
            n = int(e["num_frames"]) // T
            if n == 0:
                continue
            motion = c.motion(e, 0, n * T)
            if not np.isfinite(motion).all():
                continue  # a damaged utterance must not poison the index
            f = featurizer(featurizer.prepare(c.audio(e), c.sample_rate))[:n]
            base = len(source)
            feats.append(f)
            motions.append(motion.reshape(n, T, -1))
            source += [(str(e["id"]), k) for k in range(n)]
            successor += [base + k + 1 if k + 1 < n else -1 for k in range(n)]
        if not feats:
            raise ValueError(f"retrieval: no usable {split!r} utterance of at least {T} frames")
        raw = np.concatenate(feats)
        scale = _block_scale(raw, featurizer.sizes, cfg.weights)
        motion = np.concatenate(motions).astype(np.float32)
        pose_std = np.maximum(motion.reshape(-1, motion.shape[2]).std(axis=0), 0.02)
        index = RetrievalIndex(raw * scale, motion, np.asarray(successor, np.int64), source, scale, pose_std)
        info = {
            "corpora": [str(c.root) for c in corps],
            "split": split,
            "utterances": len(items),
            "chunks": len(index),
            "max_utterances": max_utterances,
            "seed": seed,
            "tokenizer": tokenizer.name,
            "config": asdict(cfg),
            "build_s": round(time.perf_counter() - t0, 1),
        }
        return cls(index, featurizer, JointSpace.from_robot(robot), robot.rest, cfg, info)

    # ------------------------------------------------------------------ the harness interface
    @property
    def num_joints(self) -> int:
        return int(self.joints.dim)

    @property
    def chunk_frames(self) -> int:
        return int(self.cfg.chunk_frames)

    @property
    def history_frames(self) -> int:
        return int(self.cfg.history_frames)

    @property
    def num_outputs(self) -> int:
        return 0

    def codes(self, audio: np.ndarray, sr: int) -> np.ndarray:
        """The utterance as the features need it: audio at the tokenizer's rate, padded to whole chunks."""
        return self.featurizer.prepare(audio, sr)

    def features(self, prepared_audio: np.ndarray) -> list[np.ndarray]:
        """Scaled audio feature vector of every chunk (the 'features' the eclipse probes swap)."""
        return list(self.featurizer(prepared_audio) * self.index.scale)

    def utterance(
        self,
        audio: np.ndarray,
        sr: int,
        utterance_seed: int | None = None,
        classes=None,
        codes: np.ndarray | None = None,
    ) -> UtteranceRun:
        """Retrieve one utterance (deterministic: ``utterance_seed`` is ignored; no class input)."""
        if classes is not None:
            raise ValueError("the retrieval baseline has no class input")
        x = self.codes(audio, sr) if codes is None else codes
        feats = self.features(x)
        rest = self.rest_pose
        motion, matches = self.retrieve(np.stack(feats), rest, np.zeros_like(rest))
        self.last_matches = matches
        return UtteranceRun(codes=x, features=feats, raw=motion, probs=None)

    def generate_chunks(self, histories: np.ndarray, features: Sequence[np.ndarray], seeds=None) -> np.ndarray:
        """One retrieved chunk (B, T, D) per sample from its past motion (B, H, D) and its audio features
        (deterministic: ``seeds`` is ignored)."""
        hist = np.asarray(histories, dtype=np.float64)
        if hist.ndim != 3 or hist.shape[1] < 2 or hist.shape[2] != self.num_joints:
            raise ValueError(f"retrieval: histories must be (B, >= 2, {self.num_joints}), got {hist.shape}")
        if len(features) != len(hist):
            raise ValueError(f"retrieval: {len(hist)} histories but {len(features)} features")
        out = [self.retrieve(np.asarray(f)[None], h[-1], h[-1] - h[-2])[0] for h, f in zip(hist, features)]
        return np.stack(out)

    def grad_norms(self, samples, seed: int = 0) -> dict[str, float]:
        raise NotImplementedError("the retrieval baseline is not differentiable")

    # ------------------------------------------------------------------ search + seams
    def retrieve(self, features: np.ndarray, pose: np.ndarray, velocity: np.ndarray) -> tuple[np.ndarray, list[int]]:
        """Motion (chunks * T, D) for per-chunk ``features`` (chunks, F) and the chosen index entries.

        The motion starts after ``pose`` (D,), which moves at ``velocity`` (D,) per frame.
        """
        q = np.asarray(features, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != self.index.features.shape[1]:
            raise ValueError(f"retrieval: features must be (chunks, {self.index.features.shape[1]}), got {q.shape}")
        if not np.isfinite(q).all():
            raise ValueError("retrieval: features contain NaN/Inf")
        cfg, D = self.cfg, self.num_joints
        T = cfg.chunk_frames
        pose = np.asarray(pose, np.float64).copy()
        vel = np.asarray(velocity, np.float64).copy()
        audio_cost = self._sq[None, :] + np.einsum("kf,kf->k", q, q)[:, None] - 2.0 * q @ self.index.features.T
        np.maximum(audio_cost, 0.0, out=audio_cost)
        t = np.arange(T)
        fade = np.where(t < cfg.blend_frames, 0.5 * (1.0 + np.cos(np.pi * t / cfg.blend_frames)), 0.0)[:, None]
        out = np.empty((len(q), T, D))
        matches: list[int] = []
        prev = -1
        for k in range(len(q)):
            target = pose + vel  # where the motion goes next
            tn = target / self.index.pose_std
            pose_cost = np.maximum(self._first_sq + tn @ tn - 2.0 * (self._first @ tn), 0.0) / D
            cost = audio_cost[k] + cfg.pose_weight * pose_cost
            nxt = int(self.index.successor[prev]) if prev >= 0 else -1
            if nxt >= 0:
                cost[nxt] *= 1.0 - cfg.continuity
            best = int(np.argmin(cost))
            chunk = self.index.motion[best].astype(np.float64)
            if best != nxt:
                chunk = chunk + fade * (target - chunk[0])[None, :]
            chunk = np.clip(chunk, self._lo, self._hi)
            out[k] = chunk
            matches.append(best)
            prev = best
            pose, vel = chunk[-1], chunk[-1] - chunk[-2]
        return out.reshape(len(q) * T, D), matches
