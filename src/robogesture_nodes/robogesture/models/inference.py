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

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from . import flow
from .aligner import TIME_EPS, Aligner, chunk_code_window, lookahead_frames, window_resample_matrix
from .checkpoint import load_aligner, load_generator
from .config import InferenceConfig, default_runtime
from .dit import Generator, GeneratorInputs
from .joints import JointSpace
from .templates import TemplateBank, TemplateTracker

TEMPLATE_STREAM = 7  # the template variant draws: numpy default_rng((seed, utterance seed, 7)); the noise uses torch


def utterance_seed_of(name: str) -> int:
    """A stable, non-zero noise seed for an utterance name (the generator node's default: every
    utterance its own noise, reproducible offline from its id)."""
    import zlib

    return 1 + zlib.crc32(str(name).encode())


def _set_threads(n: int) -> None:
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


def fastest_threads(
    run, set_threads, candidates: tuple[int, ...] = (1, 2), rounds: int = 6, min_gain: float = 0.2
) -> tuple[int, dict[int, float]]:
    """Time ``run()`` at each thread count in ``candidates`` (``set_threads(n)`` switches), the
    counts interleaved round by round so a changing load hits all alike, and keep the fewest
    threads unless more are at least ``min_gain`` (20 %) faster: on the robot's shared cores an
    extra thread takes a core from the other nodes (the bridge's control loop among them), so it
    must pay for itself. Leaves the choice set (and warmed up). Returns (choice, median ms per count)."""
    times: dict[int, list[float]] = {int(n): [] for n in candidates}
    for n in times:  # warm-up (first calls allocate)
        set_threads(n)
        run()
    for _ in range(max(1, rounds)):
        for n in times:
            set_threads(n)
            t0 = time.perf_counter()
            run()
            times[n].append((time.perf_counter() - t0) * 1e3)
    medians = {n: float(np.median(t)) for n, t in times.items()}
    best = min(medians)
    for n in sorted(medians):
        if medians[n] <= (1.0 - min_gain) * medians[best]:
            best = n
    set_threads(best)
    run()  # the chosen setting's first call (session set-up) is not the stream's
    return best, medians


def thread_choice(medians: dict[int, float]) -> str:
    """How a stage's thread count was chosen, for logs and /diagnostics."""
    if not medians:
        return "set"
    return "measured: " + ", ".join(f"{n} thread(s) {ms:.1f} ms" for n, ms in sorted(medians.items()))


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
    pooled: np.ndarray | None = None  # (d,) the semantic head's pooled features (offline diagnostics only)

    def class_probs(self, num_outputs: int) -> np.ndarray:
        """(num_outputs,) class input of a class_input generator: the top-k probabilities, 0 elsewhere
        (what a /gesture/features message carries); the full vector when only ``probs`` is set."""
        out = np.zeros(num_outputs, np.float32)
        ids, p = np.asarray(self.topk_ids, np.int64), np.asarray(self.topk_probs, np.float32)
        if ids.size:
            if ids.shape != p.shape or ids.min() < 0 or ids.max() >= num_outputs or not np.all(np.isfinite(p)):
                raise ValueError(f"AlignerFeatures: top-k ids/probs malformed for {num_outputs} classes")
            out[ids] = p
        elif np.asarray(self.probs).shape == (num_outputs,):
            out[:] = self.probs
        return out


class AlignerStage:
    """Buffers streaming codes and emits one :class:`AlignerFeatures` per completed motion chunk.

    ``lookahead_s``: chunk windows end that much (rounded up to whole token frames) after the chunk
    end, so a chunk waits for that audio; ``None`` = the lookahead the aligner was trained with
    (``AlignerConfig.lookahead_s``, default 0). The window keeps its length (the trained positional
    range); the features are still resampled onto the chunk's own motion frames. A model gives
    meaningful anticipation only with the lookahead it was trained on.

    ``runtime``: onnx (ONNX Runtime, models/onnx_runtime.py) | torch; "" = config/model.yaml's.
    """

    def __init__(
        self, aligner: Aligner, num_threads: int = 2, topk: int = 5, lookahead_s: float | None = None, runtime: str = ""
    ) -> None:
        self.model = aligner.eval()
        self.cfg = aligner.cfg
        self.runtime = default_runtime(runtime)
        self._net = aligner
        if self.runtime == "onnx":
            from .onnx_runtime import OnnxAligner

            self._net = OnnxAligner(aligner, num_threads)
        self.lookahead_s = self.cfg.lookahead_s if lookahead_s is None else float(lookahead_s)
        # frames moved relative to chunk_code_window, which already holds the trained lookahead
        self.shift = lookahead_frames(self.cfg, self.lookahead_s) - lookahead_frames(self.cfg)
        self.num_threads = num_threads
        self.topk = min(topk, self.cfg.num_outputs)
        _set_threads(num_threads)
        self._resample_cache: dict[tuple[int, int], torch.Tensor] = {}
        self.reset()

    @classmethod
    def from_dir(
        cls,
        directory: str | Path,
        num_threads: int = 2,
        topk: int = 5,
        lookahead_s: float | None = None,
        runtime: str = "",
    ) -> AlignerStage:
        return cls(load_aligner(directory), num_threads, topk, lookahead_s, runtime)

    def set_threads(self, n: int) -> None:
        """Inference threads of this stage (the onnx runtime's sessions are rebuilt)."""
        self.num_threads = int(n)
        if self.runtime == "onnx":
            self._net.set_threads(self.num_threads)

    def calibrate_threads(self, candidates: tuple[int, ...] = (1, 2), rounds: int = 6) -> dict[int, float]:
        """Measure one window at each thread count on random codes and keep the fastest (the nodes'
        ``threads: 0``). Returns the median ms per count; the stream's state is not touched."""
        rng = np.random.default_rng(0)
        codes = rng.integers(0, self.cfg.codebook_size, size=(self.cfg.window_frames, self.cfg.num_codebooks))
        _, medians = fastest_threads(lambda: self.process_window(codes), self.set_threads, candidates, rounds)
        return medians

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
            out = self._net(c, p, resample)
            probs = torch.softmax(out.logits[0], dim=-1)
            top = probs.topk(self.topk)
        pooled = None if out.pooled is None else out.pooled[0].numpy()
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
            pooled=pooled,
        )

    def with_class(self, features: AlignerFeatures, class_id: int) -> AlignerFeatures:
        """``features`` as if the semantic head had answered ``class_id`` with certainty: one-hot
        probabilities and top-k, and the global semantic vector recomputed from them (the oracle
        diagnostic: "the aligner does not recognise" apart from "the generator cannot perform")."""
        import dataclasses

        C = self.cfg.num_outputs
        if not 0 <= int(class_id) < C:
            raise ValueError(f"class id {class_id} outside 0..{C - 1}")
        if features.pooled is None:
            raise ValueError("with_class needs features made by this stage (pooled features)")
        onehot = np.zeros(C, np.float32)
        onehot[int(class_id)] = 1.0
        with torch.inference_mode():
            g = self.model.global_semantic_of(torch.from_numpy(features.pooled)[None], torch.from_numpy(onehot)[None])
        others = [i for i in range(C) if i != int(class_id)][: self.topk - 1]
        return dataclasses.replace(
            features,
            probs=onehot,
            global_semantic=g[0].numpy(),
            class_id=int(class_id),
            confidence=1.0,
            topk_ids=np.asarray([int(class_id), *others], np.int32),
            topk_probs=np.asarray([1.0] + [0.0] * len(others), np.float32),
        )


@dataclass
class GeneratedChunk:
    chunk_index: int
    positions: np.ndarray  # (T, D) radians, config joint order
    joint_names: tuple[str, ...]
    limit_violations: int  # values outside the joint limits (not clamped here: the filter clamps)
    valid: bool = True  # False: the network produced NaN/Inf; the chunk holds the last pose instead
    end_of_utterance: bool = False
    template_class: int = 0  # template_input generators: the class whose gesture template runs in this chunk


def smoothing_kernels(cfg: InferenceConfig, joints: JointSpace, fps: float) -> tuple[list | None, int]:
    """Gaussian kernels (2r + 1,) and their joint columns for ``smooth_hz`` / ``smooth_hz_hands``:
    sigma = 0.1325 / f s puts the -3 dB point at f Hz. (None, 0) when both are off."""
    hands = np.asarray(joints.hand, bool)
    groups = [(cfg.smooth_hz, np.flatnonzero(~hands)), (cfg.smooth_hz_hands, np.flatnonzero(hands))]
    sigmas = [(0.1325 / hz * fps, cols) for hz, cols in groups if hz > 0 and cols.size]
    if not sigmas:
        return None, 0
    r = int(np.ceil(3 * max(s for s, _ in sigmas)))
    t = np.arange(-r, r + 1)
    return [(np.exp(-0.5 * (t / s) ** 2), cols) for s, cols in sigmas], r


def local_linear_matrix(kernel: np.ndarray, r: int, frames: int) -> np.ndarray:
    """(frames, r + frames) weights of a Gaussian-weighted local linear fit evaluated at each of the
    last ``frames`` of ``r + frames`` samples (kernel (2r + 1,), cut off at the end): value_t =
    sum_i w_i x_i (1 - mu (u_i - mu) / var), with u the offsets from t, w the normalised kernel."""
    L = np.zeros((frames, r + frames))
    for t in range(frames):
        lo, hi = t, min(t + 2 * r + 1, r + frames)  # the window [t - r, t + r] in sample indices (+ r)
        w = kernel[: hi - lo] / kernel[: hi - lo].sum()
        u = np.arange(lo, hi) - (r + t)
        mu = w @ u
        var = w @ (u - mu) ** 2
        L[t, lo:hi] = w * (1.0 - mu * (u - mu) / var) if var > 1e-12 else w
    return L


class GeneratorStage:
    """Generates one chunk per call from aligner features, conditioned on its own last H frames."""

    def __init__(
        self, generator: Generator, joints: JointSpace, cfg: InferenceConfig | None = None, fps: float = 30.0
    ) -> None:
        """``fps``: the motion frame rate (robot.yaml motion.fps; the aligner's ``fps``), for smoothing."""
        if joints.dim != generator.cfg.num_joints:
            raise ValueError("GeneratorStage: joint space and generator disagree on the number of joints")
        self.model = generator.eval()
        self.joints = joints
        self.cfg = cfg or InferenceConfig()
        self.guidance = self._guidance_of(self.cfg)
        _set_threads(self.cfg.num_threads)
        self.runtime = default_runtime(self.cfg.runtime)
        self._onnx = None
        if self.runtime == "onnx":
            from .onnx_runtime import OnnxGenerator

            self._onnx = OnnxGenerator(generator, self.cfg.num_threads)
        self.templates = None
        if generator.cfg.template_input:
            bank = TemplateBank(
                generator.template_pose.numpy(),
                generator.template_weight.numpy(),
                generator.template_mask.numpy() > 0,
                [],
            )
            self.templates = TemplateTracker(
                bank.lengths(),
                generator.cfg.chunk_frames,
                self.cfg.template_min_confidence,
                bank.two_variants(),
                self.cfg.template_variant,
                self.cfg.template_onset_frames,
            )
            owned = bank.mask if self.cfg.template_blend_joints == "owned" else bank.mask & np.asarray(joints.hand)
            self._blend_bank = (bank.pose.astype(np.float32), bank.weight.astype(np.float32), owned)
        self._track: np.ndarray | None = None  # the template track of the chunk being made
        self._smooth, self._smooth_radius = smoothing_kernels(self.cfg, joints, fps)
        bounds = generator.angle_bounds()
        self._bounds = None if bounds is None else tuple(b.numpy().astype(np.float32) for b in bounds)
        self._smooth_matrices: dict[tuple[int, int], np.ndarray] = {}
        self._utterances = 0
        self.reset()
        self._utterances = 0  # the first utterance after construction is utterance 0

    @classmethod
    def from_dir(cls, directory: str | Path, overrides: dict | None = None) -> GeneratorStage:
        import dataclasses

        generator, joints, cfg = load_generator(directory)
        if overrides:
            cfg = dataclasses.replace(cfg, **overrides)
        return cls(generator, joints, cfg)

    @staticmethod
    def _guidance_of(cfg: InferenceConfig) -> flow.Guidance:
        if cfg.guidance == "history" and cfg.history_scale == 1.0:
            return flow.Guidance("none")  # identical result with one pass
        return flow.Guidance(cfg.guidance, cfg.history_scale, cfg.audio_scale)

    def set_guidance(self, mode: str, history_scale: float, audio_scale: float) -> None:
        """Guidance mode and scales from the next chunk on (validated by InferenceConfig: ValueError)."""
        import dataclasses

        self.cfg = dataclasses.replace(
            self.cfg, guidance=mode, history_scale=float(history_scale), audio_scale=float(audio_scale)
        )
        self.guidance = self._guidance_of(self.cfg)

    def set_threads(self, n: int) -> None:
        """Inference threads of this stage (the onnx runtime's sessions are rebuilt)."""
        import dataclasses

        self.cfg = dataclasses.replace(self.cfg, num_threads=int(n))
        if self._onnx is not None:
            self._onnx.set_threads(int(n))

    def calibrate_threads(self, candidates: tuple[int, ...] = (1, 2), rounds: int = 6) -> dict[int, float]:
        """Measure one chunk at each thread count on random features and keep the fastest (the nodes'
        ``threads: 0``). Returns the median ms per count; the stream's state is restored after."""
        cfg = self.model.cfg
        rng = np.random.default_rng(0)
        M = cfg.history_frames + cfg.chunk_frames

        def r(*shape):
            return rng.standard_normal(shape).astype(np.float32)

        n_out = max(cfg.num_class_outputs, 1)
        probs = np.full(n_out, 1.0 / n_out, np.float32)
        feats = AlignerFeatures(
            0,
            r(M, cfg.audio_dim),
            r(M, cfg.audio_dim),
            r(M, cfg.audio_dim),
            np.zeros((cfg.chunk_frames, 2), np.float32),
            probs,
            r(cfg.semantic_dim),
        )
        import copy

        saved = {
            k: copy.deepcopy(self.__dict__[k])
            for k in ("_history", "_has_previous", "_null_history", "_counter", "templates")
        }
        try:
            _, medians = fastest_threads(lambda: self.step(feats), self.set_threads, candidates, rounds)
        finally:
            self.__dict__.update(saved)
        return medians

    @property
    def history(self) -> np.ndarray:
        """The last H generated frames (radians), the next chunk's past motion."""
        return self._history.copy()

    def reset(self, initial_pose: np.ndarray | None = None, utterance_seed: int | None = None) -> None:
        """Start a new utterance from ``initial_pose`` (D,) or (H, D); default: the rest pose.

        ``utterance_seed`` picks the utterance's noise (chunk k draws from seed, utterance_seed, k);
        None: by ``seed_mode`` (counter: this stage's utterance count; entropy: fresh from the OS;
        fixed: 0, every utterance the same noise)."""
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
        if utterance_seed is None:
            mode = self.cfg.seed_mode
            if mode == "counter":
                utterance_seed = self._utterances
            elif mode == "entropy":
                utterance_seed = int(np.random.SeedSequence().entropy % (1 << 62))
            else:
                utterance_seed = 0
        self._utterances += 1
        self.utterance_seed = int(utterance_seed)
        if self.templates is not None:  # the variant slots: from the utterance's seed
            self.templates.reset(self._seed_key(TEMPLATE_STREAM))

    def noise_seed(self, chunk_index: int) -> int:
        """The torch seed of chunk ``chunk_index``'s initial noise in the current utterance (seed_mode
        fixed / utterance seed 0: seed * 1_000_003 + k, v1's stream)."""
        if self.utterance_seed == 0:
            return int(self.cfg.seed) * 1_000_003 + int(chunk_index)
        ss = np.random.SeedSequence(self._seed_key(int(chunk_index)))
        return int(ss.generate_state(1, np.uint64)[0] % (1 << 63))

    def _seed_key(self, stream: int) -> list[int]:
        """The entropy of one of the current utterance's draws: (seed, utterance seed, stream)."""
        return [int(self.cfg.seed) & (2**63 - 1), self.utterance_seed & (2**63 - 1), int(stream)]

    def _inputs(self, features: AlignerFeatures | None) -> GeneratorInputs:
        cfg = self.model.cfg
        hist = self.model.normalize(torch.from_numpy(self._history))[None]
        if not cfg.use_audio and not cfg.use_film and not cfg.class_input:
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
        classes = template = beat = None
        if cfg.beat_input:
            b = np.asarray(features.beat, dtype=np.float32)
            if b.shape != (cfg.chunk_frames, 2) or not np.all(np.isfinite(b)):
                raise ValueError(
                    f"GeneratorStage.step: features.beat must be finite ({cfg.chunk_frames}, 2), got {b.shape}"
                )
            beat = torch.from_numpy(b)[None]
        if cfg.class_input:
            classes = torch.from_numpy(features.class_probs(cfg.num_class_outputs))[None]
        if self.templates is not None:
            track = self.templates.step(features.class_id, features.confidence, features.chunk_index)
            template = torch.from_numpy(track.astype(np.int64))[None]
            self._track = track
        return GeneratorInputs(
            hist, arrays["first"], arrays["shallow"], arrays["deep"], arrays["global_semantic"], classes, template, beat
        )

    def step(
        self, features: AlignerFeatures | None, steps: int | None = None, guidance: str | None = None
    ) -> GeneratedChunk:
        """The next chunk; ``steps`` / ``guidance`` override the configured ones for this chunk only
        (graceful degradation: :mod:`robogesture.models.degrade`)."""
        cfg, gen = self.cfg, self.model
        T, D = gen.cfg.chunk_frames, gen.cfg.num_joints
        index = features.chunk_index if features is not None else self._counter
        n_steps = cfg.steps if steps is None else int(steps)
        guide = self.guidance
        if guidance is not None and guidance != guide.mode:
            guide = flow.Guidance(guidance, cfg.history_scale, cfg.audio_scale)
        _set_threads(cfg.num_threads)
        self._track = None
        with torch.inference_mode():
            inputs = self._inputs(features)
            P = guide.passes
            hist_drop, audio_drop = guide.drop_flags(1)
            if self._null_history:
                hist_drop = torch.ones_like(hist_drop)
            audio_drop = audio_drop if bool(audio_drop.any()) else None
            # the passes share the blocks before the history injection: computed once per audio flag
            groups = gen.pass_groups(audio_drop, P)
            inputs = inputs.repeat(P) if P > 1 else inputs
            rng = torch.Generator().manual_seed(self.noise_seed(index))
            noise = torch.randn((1, T, D), generator=rng) * cfg.noise_scale
            if self._onnx is not None:
                cond = self._onnx.encode(inputs, hist_drop, audio_drop, groups, flow.step_times(n_steps, cfg.solver))

                def v_theta(x: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
                    return torch.from_numpy(self._onnx.velocity(x.numpy(), tau.numpy(), cond))
            else:
                cond = gen.encode(inputs, hist_drop, audio_drop, groups if P > 1 else None)

                def v_theta(x: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
                    return gen.velocity(x, tau, cond)

            def velocity(x: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
                if P > 1:
                    x, tau = x.expand(P, -1, -1), tau.expand(P)
                return guide.combine(v_theta(x, tau))

            m1 = flow.integrate(velocity, noise, n_steps, cfg.solver)
            q = gen.denormalize(m1)[0].numpy().astype(np.float32)
        valid = bool(np.all(np.isfinite(q)))
        if not valid:
            q = np.repeat(self._history[-1:], T, axis=0)
        else:
            if cfg.template_blend > 0 and self._track is not None:
                q = self._template_blend(q, self._track)
            q = self.joints.apply_couplings(q)  # coupled hand joints follow their drivers exactly
            if self._smooth is not None:
                q = self._smooth_chunk(q)
            if cfg.blend_frames > 0 and self._has_previous:
                q = self._blend(q)
            if self._bounds is not None:
                # a bounded generator's frames lie within limit_margin of the limits; the smoothing's
                # local linear fit near the chunk's end and the blend with the previous chunk's
                # extrapolation may carry a trend past that band: they are held to it (the drivers;
                # coupled joints follow them again). A no-op on the network's own frames.
                q = self.joints.apply_couplings(np.clip(q, *self._bounds))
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
            self.templates.active if self.templates is not None else 0,
        )

    def _template_blend(self, q: np.ndarray, track: np.ndarray) -> np.ndarray:
        """``template_blend``: the chunk's frames drawn to the running template on the joints it owns
        (the hands only, or all: ``template_blend_joints``) by ``template_blend`` times its blend weight."""
        pose, weight, owned = self._blend_bank
        c, s, i = np.asarray(track, np.int64).T
        inside = (i >= 0) & (c > 0)
        c, i = np.where(inside, c, 0), np.clip(i, 0, weight.shape[2] - 1)
        w = self.cfg.template_blend * weight[c, s, i] * inside  # (T,)
        wm = w[:, None] * owned[c, s]  # (T, D)
        return (q + wm * (pose[c, s, i] - q)).astype(np.float32)

    def _smooth_chunk(self, q: np.ndarray) -> np.ndarray:
        """Low-pass the chunk (``smooth_hz`` / ``smooth_hz_hands``) with the past frames before it:
        a Gaussian-weighted local linear fit per frame (inside the chunk the plain Gaussian; near its
        end, where no future frames exist yet, the fit keeps the motion's trend instead of pulling
        it back towards the past). Linear in the frames: one (T, r + T) matrix per joint group."""
        r = self._smooth_radius
        past = self._history[-r:] if self._has_previous else np.repeat(q[:1], r, 0)
        x = np.concatenate([past, q], axis=0).astype(np.float64)
        out = q.astype(np.float64).copy()
        for kernel, cols in self._smooth:
            key = (id(kernel), len(q))
            if key not in self._smooth_matrices:
                self._smooth_matrices[key] = local_linear_matrix(kernel, r, len(q))
            out[:, cols] = self._smooth_matrices[key] @ x[:, cols]
        return out.astype(np.float32)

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
    utterance_seed: int | None = None,
    classes: np.ndarray | None = None,
) -> GeneratedClip:
    """Offline whole-utterance generation with the streaming stages, chunk by chunk.

    ``codes`` (N, K) are the utterance's token frames; ``piece`` feeds them in pieces of that many
    frames (default: all at once) -- the result does not depend on it. ``utterance_seed``: the
    utterance's noise (:meth:`GeneratorStage.reset`). ``classes`` (chunks,): condition chunk k on
    class ``classes[k]`` instead of the semantic head's answer (the oracle diagnostic; chunks past
    its end keep the head's); the returned features are the head's own.
    """
    aligner.reset()
    generator.reset(initial_pose, utterance_seed)
    codes = np.asarray(codes)
    step = piece or max(len(codes), 1)
    feats: list[AlignerFeatures] = []
    chunks: list[GeneratedChunk] = []

    def run(f: AlignerFeatures) -> None:
        feats.append(f)
        if classes is not None and f.chunk_index < len(classes):
            f = aligner.with_class(f, int(classes[f.chunk_index]))
        chunks.append(generator.step(f))

    for start in range(0, len(codes), step):
        for f in aligner.push(codes[start : start + step]):
            run(f)
    for f in aligner.flush():
        run(f)
    D = generator.model.cfg.num_joints
    positions = np.concatenate([c.positions for c in chunks], axis=0) if chunks else np.zeros((0, D), np.float32)
    return GeneratedClip(positions, chunks, feats)
