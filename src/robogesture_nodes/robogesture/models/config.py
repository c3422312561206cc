"""Dataclass configs for the aligner, the generator, inference and training.

Every config validates itself in ``__post_init__`` and round-trips through plain dicts
(``to_dict`` / ``from_dict``), which is how they are stored beside checkpoints (config.json) and
read from YAML (config/model.yaml, config/train_stage*.yaml). Unknown keys are an error, so a typo
in a YAML file is reported instead of silently ignored.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from ..config_files import deep_merge, parse_yaml, read_mapping

C = TypeVar("C")

SOLVERS = ("euler", "midpoint")
GUIDANCE_MODES = ("none", "history", "history_audio")
RUNTIMES = ("onnx", "torch")  # inference runtimes of the generator stage
TAU_SAMPLING = ("uniform", "logit_normal")
INITIAL_HISTORY = ("rest", "null")
SEED_MODES = ("fixed", "counter", "entropy")
TEMPLATE_VARIANTS = ("random", "first")
TEMPLATE_BLEND_JOINTS = ("hands", "owned")
SCHEDULES = ("cosine", "wsd")


def _check(cond: bool, msg: str) -> None:
    if not cond:
        raise ValueError(msg)


def from_dict(cls: type[C], data: Mapping[str, Any] | None) -> C:
    """Build dataclass ``cls`` from a mapping; nested dataclass fields are built recursively."""
    data = dict(data or {})
    names = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown key(s) {unknown}; known: {sorted(names)}")
    kwargs = {}
    for key, value in data.items():
        ftype = names[key].type
        target = _NESTED.get(ftype if isinstance(ftype, str) else getattr(ftype, "__name__", ""))
        if target is not None and isinstance(value, Mapping):
            value = from_dict(target, value)
        kwargs[key] = value
    return cls(**kwargs)


def to_dict(cfg: Any) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


@dataclass
class AlignerConfig:
    """Hierarchical semantic-acoustic aligner over a window of audio-token codes.

    ``num_codebooks``, ``codebook_size`` and ``frame_rate`` describe the tokenizer and must be
    taken from the tokenizer's own config (see :func:`apply_tokenizer_config`).
    """

    num_codebooks: int = 8
    codebook_size: int = 1024
    frame_rate: float = 50.0
    num_classes: int = 300  # gesture classes, not counting "none" (class id 0)
    d_model: int = 160
    num_layers: int = 4
    num_heads: int = 4
    ff_mult: float = 3.0
    dropout: float = 0.1
    first_layer: int = 1  # 1-based layer whose output is the "first-layer audio features"
    shallow_layer: int = 2  # 1-based layer whose output feeds the beat head
    semantic_dim: int = 64  # compressed global semantic vector (FiLM input)
    fps: float = 30.0  # motion frame rate the features are resampled to
    chunk_frames: int = 30  # T
    history_frames: int = 60  # 2T
    # convolutional front-end before the transformer (0 layers: none). The first layer subsamples the
    # token sequence by conv_stride (attention then runs at frame_rate / conv_stride).
    conv_layers: int = 0
    conv_kernel: int = 5
    conv_stride: int = 1
    # bag-of-codes path of the semantic head (0: none): the first ``semantic_bag`` codebooks (a
    # semantic tokenizer's, e.g. whisper_rvq's 3) as code histograms over the window and over the
    # current chunk, standardised, through an MLP added to the head's attention-pooled deep features
    semantic_bag: int = 0
    # s of audio after a chunk's end inside its window (rounded up to whole token frames): the window
    # keeps its length and moves that much later, so a keyword at the chunk's end is heard whole
    # before the chunk is made (METHOD_NOTES "optional lookahead"); a trained property of the model
    lookahead_s: float = 0.0

    def __post_init__(self) -> None:
        _check(
            isinstance(self.lookahead_s, (int, float))
            and math.isfinite(self.lookahead_s)
            and 0 <= self.lookahead_s <= 2,
            f"AlignerConfig.lookahead_s must be in [0, 2] s, got {self.lookahead_s!r}",
        )
        _check(
            isinstance(self.conv_layers, int) and self.conv_layers >= 0,
            f"AlignerConfig.conv_layers must be >= 0, got {self.conv_layers!r}",
        )
        _check(
            isinstance(self.semantic_bag, int) and 0 <= self.semantic_bag <= self.num_codebooks,
            f"AlignerConfig.semantic_bag must be 0..num_codebooks, got {self.semantic_bag!r}",
        )
        _check(
            isinstance(self.conv_kernel, int) and self.conv_kernel >= 1 and self.conv_kernel % 2 == 1,
            f"AlignerConfig.conv_kernel must be a positive odd integer, got {self.conv_kernel!r}",
        )
        _check(
            isinstance(self.conv_stride, int)
            and self.conv_stride >= 1
            and (self.conv_layers > 0 or self.conv_stride == 1),
            f"AlignerConfig.conv_stride must be >= 1 (and 1 without conv layers), got {self.conv_stride!r}",
        )
        for name in (
            "num_codebooks",
            "codebook_size",
            "num_classes",
            "d_model",
            "num_layers",
            "num_heads",
            "semantic_dim",
            "chunk_frames",
        ):
            _check(
                isinstance(getattr(self, name), int) and getattr(self, name) > 0,
                f"AlignerConfig.{name} must be a positive integer, got {getattr(self, name)!r}",
            )
        _check(
            isinstance(self.history_frames, int) and self.history_frames >= 0,
            f"AlignerConfig.history_frames must be >= 0, got {self.history_frames!r}",
        )
        _check(
            float(self.frame_rate) > 0 and math.isfinite(float(self.frame_rate)),
            f"AlignerConfig.frame_rate must be > 0, got {self.frame_rate!r}",
        )
        _check(float(self.fps) > 0, f"AlignerConfig.fps must be > 0, got {self.fps!r}")
        _check(
            self.d_model % self.num_heads == 0,
            f"AlignerConfig.d_model ({self.d_model}) must be divisible by num_heads ({self.num_heads})",
        )
        _check(
            1 <= self.first_layer <= self.num_layers,
            f"AlignerConfig.first_layer must be in 1..{self.num_layers}, got {self.first_layer}",
        )
        _check(
            1 <= self.shallow_layer <= self.num_layers,
            f"AlignerConfig.shallow_layer must be in 1..{self.num_layers}, got {self.shallow_layer}",
        )
        _check(self.ff_mult > 0, "AlignerConfig.ff_mult must be > 0")
        _check(0.0 <= self.dropout < 1.0, "AlignerConfig.dropout must be in [0, 1)")
        self.frame_rate = float(self.frame_rate)
        self.fps = float(self.fps)

    @property
    def window_motion_frames(self) -> int:
        """Motion frames covered by the audio window (history + current chunk, 3T)."""
        return self.history_frames + self.chunk_frames

    @property
    def window_seconds(self) -> float:
        return self.window_motion_frames / self.fps

    @property
    def window_frames(self) -> int:
        """Token frames of one audio window: ceil(window_seconds * frame_rate)."""
        return int(math.ceil(self.window_seconds * self.frame_rate - 1e-6))

    @property
    def num_outputs(self) -> int:
        """Semantic head outputs: the gesture classes plus "none" (id 0)."""
        return self.num_classes + 1


@dataclass
class Ablations:
    """The paper's ablation switches (all False = the full model)."""

    only_dit: bool = False  # no aligner conditioning: history-conditioned DiT only
    no_film: bool = False  # no global semantic FiLM (timestep-only adaLN)
    no_semantic_cls: bool = False  # no semantic CE in stage 2 (and no stage-1 semantic CE)
    no_history_mask: bool = False  # no Anti-Inertia masking (p_history_drop = 0, no guidance)
    reversed_history_injection: bool = False  # history K/V in the early blocks instead of the late ones
    no_kinetic_loss: bool = False  # lambda_kin = 0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check(isinstance(getattr(self, f.name), bool), f"Ablations.{f.name} must be true/false")


@dataclass
class GeneratorConfig:
    """Streaming DiT over one chunk of motion (one token per frame), conditional flow matching."""

    num_joints: int = 41
    d_model: int = 192
    num_blocks: int = 6
    num_heads: int = 4
    mlp_mult: float = 3.0
    dropout: float = 0.0
    chunk_frames: int = 30
    history_frames: int = 60
    audio_dim: int = 160  # aligner d_model (set from the aligner config when built together)
    semantic_dim: int = 64  # aligner semantic_dim
    time_freq_dim: int = 128  # sinusoidal timestep embedding size
    # Blocks whose cross-attention also sees the history K/V. None: the later half (delayed injection).
    history_blocks: list[int] | None = None
    # ALiBi-style temporal attention bias (per-head slopes): framewise alignment of the chunk's
    # frames with the window's features and the recent history
    temporal_bias: bool = True
    use_audio: bool = True  # False = only_dit
    use_film: bool = True  # False = no_film
    reversed_history_injection: bool = False
    # class input (v3): the aligner's top-k class probabilities (or, in training, sometimes the
    # ground-truth class) embedded and added to the FiLM vector and to every frame token, so the
    # gesture class reaches the generator directly instead of through 64 compressed dims
    class_input: bool = False
    num_class_outputs: int = 0  # aligner classes + "none" (set from the aligner config)
    # template input (v3): the canonical trajectory of the gesture to perform, frame by frame
    # (robogesture.models.templates), added to every frame token; the bank is part of the checkpoint
    template_input: bool = False
    template_classes: int = 0  # class ids of the bank (set from the aligner config)
    template_frames: int = 0  # frames of the longest template + 1 (set when the bank is built)
    # beat input (v3): the aligner's per-frame beat-head prediction (predicted motion speed and
    # audio onset strength, T x 2) added to every frame token, so how much to move comes from the
    # speech directly (the cure the motion-model issue names for a generator that moves the same in
    # silence); audio dropout drops it too
    beat_input: bool = False
    # bounded output (v3f): > 0 makes the generator work in a coordinate that is the joint angle
    # inside its range and bends smoothly near each limit, so no output lies more than this many
    # radians past a limit (by construction: the data rests on limits, and a network fitted to it
    # overshoots them by a few tenths of a radian otherwise). 0 = plain radians (v1 .. v3e).
    limit_margin: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "num_joints",
            "d_model",
            "num_blocks",
            "num_heads",
            "chunk_frames",
            "audio_dim",
            "semantic_dim",
            "time_freq_dim",
        ):
            _check(
                isinstance(getattr(self, name), int) and getattr(self, name) > 0,
                f"GeneratorConfig.{name} must be a positive integer, got {getattr(self, name)!r}",
            )
        _check(
            isinstance(self.history_frames, int) and self.history_frames > 0,
            "GeneratorConfig.history_frames must be a positive integer",
        )
        _check(
            self.d_model % self.num_heads == 0,
            f"GeneratorConfig.d_model ({self.d_model}) must be divisible by num_heads ({self.num_heads})",
        )
        _check(self.time_freq_dim % 2 == 0, "GeneratorConfig.time_freq_dim must be even")
        _check(isinstance(self.class_input, bool), "GeneratorConfig.class_input must be true/false")
        _check(  # 0 until ModelConfig.sync sets it from the aligner; the Generator checks it is set
            isinstance(self.num_class_outputs, int) and self.num_class_outputs >= 0,
            "GeneratorConfig.num_class_outputs must be an integer >= 0",
        )
        _check(isinstance(self.template_input, bool), "GeneratorConfig.template_input must be true/false")
        _check(isinstance(self.beat_input, bool), "GeneratorConfig.beat_input must be true/false")
        for name in ("template_classes", "template_frames"):
            _check(
                isinstance(getattr(self, name), int) and getattr(self, name) >= 0,
                f"GeneratorConfig.{name} must be an integer >= 0",
            )
        _check(self.mlp_mult > 0, "GeneratorConfig.mlp_mult must be > 0")
        _check(
            isinstance(self.limit_margin, (int, float)) and 0.0 <= self.limit_margin <= 0.2,
            f"GeneratorConfig.limit_margin must be in [0, 0.2] rad, got {self.limit_margin!r}",
        )
        _check(0.0 <= self.dropout < 1.0, "GeneratorConfig.dropout must be in [0, 1)")
        if self.history_blocks is not None:
            self.history_blocks = sorted({int(b) for b in self.history_blocks})
            _check(
                all(0 <= b < self.num_blocks for b in self.history_blocks),
                f"GeneratorConfig.history_blocks must be in 0..{self.num_blocks - 1}",
            )
            _check(len(self.history_blocks) > 0, "GeneratorConfig.history_blocks must not be empty")

    def blocks_with_history(self) -> list[int]:
        """Indices of the blocks whose cross-attention K/V include the past motion."""
        if not self.use_audio:
            return list(range(self.num_blocks))  # only_dit: history is the only condition
        late = self.history_blocks
        if late is None:
            late = list(range(self.num_blocks // 2, self.num_blocks))
        if self.reversed_history_injection:
            # the same number of blocks, moved to the front
            return list(range(len(late)))
        return list(late)

    def with_ablations(self, ab: Ablations) -> GeneratorConfig:
        return dataclasses.replace(
            self,
            use_audio=self.use_audio and not ab.only_dit,
            use_film=self.use_film and not ab.no_film and not ab.only_dit,
            class_input=self.class_input and not ab.only_dit,
            template_input=self.template_input and not ab.only_dit,
            beat_input=self.beat_input and not ab.only_dit,
            reversed_history_injection=self.reversed_history_injection or ab.reversed_history_injection,
        )


@dataclass
class InferenceConfig:
    """ODE integration, guidance and streaming behaviour of the generator stage."""

    steps: int = 4
    solver: str = "euler"
    guidance: str = "history"  # none | history | history_audio
    # v = v_nohist + history_scale * (v_full - v_nohist); 1.0 equals the plain conditional model,
    # < 1 mixes in the history-free ("cold start") prediction; > 1 amplified history and diverged
    # autoregressively in the synthetic experiments (docs/MODELS.md). Provisional until measured.
    history_scale: float = 0.8
    # history_audio: v = v_null + audio_scale * (v_audio - v_null) + history_scale * (v_full - v_audio)
    audio_scale: float = 1.0
    noise_scale: float = 1.0  # std of the initial noise M0 (< 1: samples nearer the mode)
    blend_frames: int = 3  # frames of a new chunk blended with the previous chunk's extrapolation
    # low-pass of each generated chunk (Hz; 0 = off): a Gaussian along time over the chunk with the
    # stage's own past frames before it, so chunk joins stay continuous. Few-step flow sampling
    # leaves frame-to-frame jitter the training motion does not have (v3c: arm speed 1.8x the
    # ground truth's raw, 1.17x after a 3 Hz low-pass of both; reports/models_v3.md)
    smooth_hz: float = 0.0  # waist and arm joints
    smooth_hz_hands: float = 0.0  # hand joints
    seed: int = 0
    # noise per utterance: chunk k of utterance u draws from (seed, u, k). counter: u = the stage's
    # utterance count (reset() without a seed), entropy: u from the OS at each reset (the robot),
    # fixed: u = 0 for every utterance (v1's behaviour: every utterance replays the same noise)
    seed_mode: str = "counter"
    num_threads: int = 2
    initial_history: str = "rest"  # rest: rest pose repeated; null: the learned "no history" token
    topk: int = 5
    # template_input generators: the aligner's top-1 class starts its gesture template when its
    # probability is at least this (models/templates.py, TemplateTracker)
    template_min_confidence: float = 0.0
    # the handedness of a gesture the audio cannot tell: "random" draws each begun gesture's variant
    # slot with even odds from the utterance's noise seed (the corpus draws them evenly), "first"
    # always takes slot 0 (before 2026-12-21: left-handed variants never ran, FGD 18.6 -> 14.7 on val)
    template_variant: str = "random"
    # frames after the first frame of the chunk that names a class at which its template begins. The
    # corpus names a chunk when a gesture covers >= 1/3 of it and the chunk before when it covers >= 1/3
    # of that one, so a chunk named first holds an onset in (-T/3, 2T/3]: 5 (of T = 30) is its middle
    template_onset_frames: int = 5
    # template_input generators: after the network, the joints ``template_blend_joints`` names are drawn
    # to the running template by this share of its own blend weight w(t): q += b w(t) (template - q) on
    # the joints the template owns, the blend the corpus was made with (data/blending.py). 0 = off. The
    # network under-draws the fingers (hand std 0.12 against the ground truth's 0.21 on val, 0.13 even
    # with the true template track); hands at 1.0: val FGD 13.98 -> 6.97 (reports/models_v3.md section 11)
    template_blend: float = 0.0
    template_blend_joints: str = "hands"  # hands | owned (every joint the template owns, arms included)
    # onnx: the network runs in ONNX Runtime (models/onnx_runtime.py; reports/benchmarks.md), torch:
    # eager PyTorch; "": config/model.yaml's inference.runtime (default_runtime()). A deployment
    # choice: the stages resolve it when they are built.
    runtime: str = ""

    def __post_init__(self) -> None:
        _check(isinstance(self.steps, int) and self.steps >= 1, "InferenceConfig.steps must be >= 1")
        _check(
            self.runtime in RUNTIMES + ("",),
            f"InferenceConfig.runtime must be one of {RUNTIMES} or '', got {self.runtime!r}",
        )
        _check(0.0 <= self.template_min_confidence <= 1.0, "InferenceConfig.template_min_confidence must be in [0, 1]")
        _check(
            self.template_variant in TEMPLATE_VARIANTS,
            f"InferenceConfig.template_variant must be one of {TEMPLATE_VARIANTS}, got {self.template_variant!r}",
        )
        _check(
            isinstance(self.template_onset_frames, int) and self.template_onset_frames >= 0,
            "InferenceConfig.template_onset_frames must be an int >= 0 (less than the chunk's frames)",
        )
        _check(
            isinstance(self.template_blend, int | float) and 0.0 <= self.template_blend <= 1.0,
            "InferenceConfig.template_blend must be in [0, 1] (0 = off)",
        )
        _check(
            self.template_blend_joints in TEMPLATE_BLEND_JOINTS,
            f"InferenceConfig.template_blend_joints must be one of {TEMPLATE_BLEND_JOINTS}, "
            f"got {self.template_blend_joints!r}",
        )
        _check(self.solver in SOLVERS, f"InferenceConfig.solver must be one of {SOLVERS}, got {self.solver!r}")
        _check(
            self.guidance in GUIDANCE_MODES,
            f"InferenceConfig.guidance must be one of {GUIDANCE_MODES}, got {self.guidance!r}",
        )
        _check(
            math.isfinite(self.history_scale) and math.isfinite(self.audio_scale),
            "InferenceConfig guidance scales must be finite",
        )
        _check(0.0 < self.noise_scale <= 2.0, "InferenceConfig.noise_scale must be in (0, 2]")
        for name in ("smooth_hz", "smooth_hz_hands"):
            v = getattr(self, name)
            _check(
                isinstance(v, int | float) and math.isfinite(v) and v >= 0,
                f"InferenceConfig.{name} must be >= 0 (0 = off)",
            )
        _check(
            isinstance(self.blend_frames, int) and self.blend_frames >= 0, "InferenceConfig.blend_frames must be >= 0"
        )
        _check(isinstance(self.num_threads, int) and self.num_threads >= 1, "InferenceConfig.num_threads must be >= 1")
        _check(
            self.initial_history in INITIAL_HISTORY, f"InferenceConfig.initial_history must be one of {INITIAL_HISTORY}"
        )
        _check(isinstance(self.topk, int) and self.topk >= 1, "InferenceConfig.topk must be >= 1")
        _check(self.seed_mode in SEED_MODES, f"InferenceConfig.seed_mode must be one of {SEED_MODES}")


@dataclass
class LossConfig:
    """Loss weights (paper: Stage 1 = lambda_beat MSE + CE; Stage 2 = L_vel + lambda_kin L_kin + lambda_sem CE)."""

    lambda_beat: float = 5.0
    lambda_cls: float = 1.0  # stage-1 CE weight (the paper's 1)
    lambda_kin: float = 1.0
    lambda_sem: float = 0.5
    stage2_lambda_beat: float = 0.0  # optional beat supervision in stage 2 (not in the paper)
    # auxiliary keyword spotting (not in the paper): CE of the aligner's per-token class logits
    # against the class of the trigger word spoken at each token (batches with ``keyword``), both stages
    lambda_keyword: float = 0.0
    hand_weight: float = 4.0  # W_s on hand joints
    # factor on W_s of joints that follow a driver through a coupling (config/robot.yaml): 0 = weight
    # per degree of freedom (coupled joints are rebuilt from their drivers at inference, exact by construction)
    coupled_weight: float = 1.0
    semantic_frame_weight: float = 5.0  # W_t inside semantic intervals (paper: 5 or 10)
    kin_tau_min: float = 0.0  # apply L_kin only where tau >= this (paper tried 0.3)
    # joint-limit hinge on the predicted clean motion M1_hat (not in the paper): where the training
    # motion rests on a limit (open fingers), flow matching alone puts samples on both sides of it
    lambda_limit: float = 0.0
    limit_tau_min: float = 0.5  # L_limit only where tau >= this (M1_hat at low tau is mostly noise)
    tau_sampling: str = "uniform"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name == "tau_sampling":
                continue
            v = getattr(self, f.name)
            _check(
                isinstance(v, int | float) and math.isfinite(v) and v >= 0,
                f"LossConfig.{f.name} must be a finite number >= 0, got {v!r}",
            )
        _check(self.hand_weight > 0 and self.semantic_frame_weight > 0, "LossConfig weights W_s, W_t must be > 0")
        _check(self.kin_tau_min < 1.0, "LossConfig.kin_tau_min must be < 1")
        _check(self.limit_tau_min < 1.0, "LossConfig.limit_tau_min must be < 1")
        _check(self.tau_sampling in TAU_SAMPLING, f"LossConfig.tau_sampling must be one of {TAU_SAMPLING}")


@dataclass
class TrainConfig:
    """One training run (stage 1: aligner only; stage 2: aligner + generator jointly)."""

    stage: int = 1
    seed: int = 0
    max_steps: int = 20000
    batch_size: int = 64
    lr: float = 3e-4
    aligner_lr_scale: float = 0.1  # stage 2: aligner LR = lr * this (ignored when freeze_aligner)
    freeze_aligner: bool = False
    weight_decay: float = 0.01
    warmup_steps: int = 500
    min_lr_ratio: float = 0.05  # the schedule decays to lr * this
    # cosine: warmup, cosine decay to max_steps (changing max_steps reshapes the whole curve);
    # wsd: warmup, constant, then a linear decay over the last decay_fraction of max_steps, so a run
    # extended on resume before its decay began continues exactly as if planned that long
    schedule: str = "cosine"
    decay_fraction: float = 0.2
    grad_clip: float = 1.0
    ema_decay: float = 0.0  # 0 = no EMA
    # steps during which the average is the weights themselves (decay 0), so it averages only the
    # later, trained weights: a from-scratch 0.999 EMA otherwise keeps ~2 % of the random init at
    # 4000 steps and validates as chance well past step 2000 (reports/models_notebook.md)
    ema_start: int = 0
    p_history_drop: float = 0.15  # Anti-Inertia masking
    p_audio_drop: float = 0.0  # optional audio dropout (enables "history_audio" guidance)
    # std (normalised joint units) of Gaussian noise on the past motion, on frames and on the
    # per-frame changes (exposure bias: at inference the history is the model's own output)
    history_noise: float = 0.0
    # class_input generators: share of samples whose class input is the ground-truth chunk class
    # (one-hot) instead of the aligner's top-k probabilities, so the generator learns what each class
    # looks like even while the aligner misses it
    p_class_teacher: float = 0.0
    # template_input generators: share of samples trained without their template track
    p_template_drop: float = 0.1
    # stage 1: share of each window's code frames hidden (treated as padding, so neither the encoder
    # nor the bag of codes sees them) in spans of 1..code_mask_span frames, SpecAugment-style: a
    # small corpus's keyword examples are memorised less when part of each is missing (0 = off)
    code_mask_p: float = 0.0
    code_mask_span: int = 5
    val_every: int = 500
    val_batches: int = 20
    # a validation metric ("ce", "loss", "vel", ...; "max:top5" where higher is better): each time it
    # reaches its best so far, the networks are also exported to OUT/best/ (a small corpus overfits:
    # stage 1 on 3 h had its lowest val CE at step 750 of 4000). "" = off
    best_metric: str = ""
    ckpt_every: int = 1000
    keep_checkpoints: int = 3
    log_every: int = 20
    num_threads: int = 2
    init_aligner: str | None = None  # stage 2: stage-1 aligner checkpoint directory
    # dataset mixture: weight per source (paper: semantic 1, beat corpus upsampled 3x)
    sources: dict[str, float] = field(default_factory=lambda: {"semantic": 1.0})
    losses: LossConfig = field(default_factory=LossConfig)
    ablations: Ablations = field(default_factory=Ablations)

    def __post_init__(self) -> None:
        if isinstance(self.losses, Mapping):
            self.losses = from_dict(LossConfig, self.losses)
        if isinstance(self.ablations, Mapping):
            self.ablations = from_dict(Ablations, self.ablations)
        _check(self.stage in (1, 2), f"TrainConfig.stage must be 1 or 2, got {self.stage!r}")
        for name in (
            "max_steps",
            "batch_size",
            "val_every",
            "ckpt_every",
            "log_every",
            "num_threads",
            "keep_checkpoints",
        ):
            _check(
                isinstance(getattr(self, name), int) and getattr(self, name) >= 1,
                f"TrainConfig.{name} must be an integer >= 1, got {getattr(self, name)!r}",
            )
        _check(isinstance(self.warmup_steps, int) and self.warmup_steps >= 0, "TrainConfig.warmup_steps must be >= 0")
        _check(isinstance(self.val_batches, int) and self.val_batches >= 0, "TrainConfig.val_batches must be >= 0")
        _check(self.lr > 0 and math.isfinite(self.lr), "TrainConfig.lr must be > 0")
        _check(0 <= self.min_lr_ratio <= 1, "TrainConfig.min_lr_ratio must be in [0, 1]")
        _check(self.aligner_lr_scale >= 0, "TrainConfig.aligner_lr_scale must be >= 0")
        _check(self.weight_decay >= 0, "TrainConfig.weight_decay must be >= 0")
        _check(self.grad_clip >= 0, "TrainConfig.grad_clip must be >= 0 (0 = off)")
        _check(0 <= self.ema_decay < 1, "TrainConfig.ema_decay must be in [0, 1)")
        _check(isinstance(self.ema_start, int) and self.ema_start >= 0, "TrainConfig.ema_start must be >= 0")
        _check(0 <= self.p_history_drop < 1, "TrainConfig.p_history_drop must be in [0, 1)")
        _check(0 <= self.p_audio_drop < 1, "TrainConfig.p_audio_drop must be in [0, 1)")
        _check(0 <= self.p_class_teacher <= 1, "TrainConfig.p_class_teacher must be in [0, 1]")
        _check(0 <= self.p_template_drop <= 1, "TrainConfig.p_template_drop must be in [0, 1]")
        _check(0 <= self.code_mask_p < 1, "TrainConfig.code_mask_p must be in [0, 1)")
        _check(
            isinstance(self.code_mask_span, int) and self.code_mask_span >= 1,
            "TrainConfig.code_mask_span must be an integer >= 1",
        )
        _check(self.history_noise >= 0 and math.isfinite(self.history_noise), "TrainConfig.history_noise must be >= 0")
        _check(isinstance(self.best_metric, str), "TrainConfig.best_metric must be a string")
        _check(self.schedule in SCHEDULES, f"TrainConfig.schedule must be one of {SCHEDULES}")
        _check(0 < self.decay_fraction <= 1, "TrainConfig.decay_fraction must be in (0, 1]")
        _check(
            isinstance(self.sources, Mapping) and len(self.sources) > 0,
            "TrainConfig.sources must be a non-empty mapping",
        )
        self.sources = {str(k): float(v) for k, v in self.sources.items()}
        _check(
            all(v >= 0 and math.isfinite(v) for v in self.sources.values()) and sum(self.sources.values()) > 0,
            "TrainConfig.sources weights must be >= 0 with a positive sum",
        )

    @property
    def effective_p_history_drop(self) -> float:
        return 0.0 if self.ablations.no_history_mask else self.p_history_drop

    @property
    def effective_lambda_kin(self) -> float:
        return 0.0 if self.ablations.no_kinetic_loss else self.losses.lambda_kin

    @property
    def effective_lambda_sem(self) -> float:
        return 0.0 if (self.ablations.no_semantic_cls or self.ablations.only_dit) else self.losses.lambda_sem


_NESTED: dict[str, type] = {
    "AlignerConfig": AlignerConfig,
    "GeneratorConfig": GeneratorConfig,
    "InferenceConfig": InferenceConfig,
    "LossConfig": LossConfig,
    "Ablations": Ablations,
    "TrainConfig": TrainConfig,
}


@dataclass
class ModelConfig:
    """config/model.yaml: sizes of both networks, inference defaults and the tokenizer it expects."""

    aligner: AlignerConfig = field(default_factory=AlignerConfig)
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)
    inference: InferenceConfig = field(default_factory=InferenceConfig)
    tokenizer_config: str | None = None  # JSON/YAML with num_codebooks, codebook_size, frame_rate

    def __post_init__(self) -> None:
        if isinstance(self.aligner, Mapping):
            self.aligner = from_dict(AlignerConfig, self.aligner)
        if isinstance(self.generator, Mapping):
            self.generator = from_dict(GeneratorConfig, self.generator)
        if isinstance(self.inference, Mapping):
            self.inference = from_dict(InferenceConfig, self.inference)
        self.sync()

    def sync(self) -> None:
        """Make the generator's input sizes and frame counts agree with the aligner's."""
        self.generator.audio_dim = self.aligner.d_model
        self.generator.semantic_dim = self.aligner.semantic_dim
        self.generator.num_class_outputs = self.aligner.num_outputs if self.generator.class_input else 0
        self.generator.template_classes = self.aligner.num_outputs if self.generator.template_input else 0
        self.generator.chunk_frames = self.aligner.chunk_frames
        self.generator.history_frames = self.aligner.history_frames
        _check(self.aligner.history_frames > 0, "history_frames must be > 0 for the generator")


def read_tokenizer_fields(path: str | Path) -> dict[str, Any]:
    """Read ``num_codebooks``, ``codebook_size`` and ``frame_rate`` from a tokenizer config file.

    Either the project's backend selector (config/tokenizer.yaml, with a ``backend`` key: the
    fields come from ``robogesture.audio.tokenizer.tokenizer_spec``), or a JSON/YAML file holding
    the three keys (a tokenizer model's config.json), at the top level or under ``tokenizer``.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"tokenizer config not found: {path}")
    text = path.read_text()
    data = json.loads(text) if path.suffix == ".json" else parse_yaml(text, path)
    if isinstance(data, Mapping) and "tokenizer" in data and isinstance(data["tokenizer"], Mapping):
        data = {**data, **data["tokenizer"]}
    if isinstance(data, Mapping) and "backend" in data and "num_codebooks" not in data:
        from robogesture.audio.tokenizer import tokenizer_spec

        spec = tokenizer_spec(path)
        return {
            "num_codebooks": int(spec.num_codebooks),
            "codebook_size": int(spec.codebook_size),
            "frame_rate": float(spec.frame_rate),
        }
    missing = [k for k in ("num_codebooks", "codebook_size", "frame_rate") if k not in (data or {})]
    if missing:
        raise ValueError(f"tokenizer config {path} lacks {missing}")
    return {
        "num_codebooks": int(data["num_codebooks"]),
        "codebook_size": int(data["codebook_size"]),
        "frame_rate": float(data["frame_rate"]),
    }


def apply_tokenizer_config(aligner: AlignerConfig, fields: Mapping[str, Any]) -> AlignerConfig:
    return dataclasses.replace(
        aligner,
        num_codebooks=int(fields["num_codebooks"]),
        codebook_size=int(fields["codebook_size"]),
        frame_rate=float(fields["frame_rate"]),
    )


def load_yaml(path: str | Path) -> dict[str, Any]:
    """A YAML config file's top-level mapping (FileNotFoundError when missing, ValueError when invalid)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    return read_mapping(path)[0]


def default_runtime(runtime: str = "") -> str:
    """``runtime`` if given, else config/model.yaml's ``inference.runtime`` (``onnx`` if unreadable)."""
    if runtime:
        if runtime not in RUNTIMES:
            raise ValueError(f"runtime must be one of {RUNTIMES}, got {runtime!r}")
        return runtime
    from robogesture.paths import config_path

    try:
        path = config_path("model.yaml")
    except FileNotFoundError:
        return "onnx"
    value = (load_yaml(path).get("inference") or {}).get("runtime") or "onnx"
    if value not in RUNTIMES:
        raise ValueError(f"{path}: inference.runtime must be one of {RUNTIMES}, got {value!r}")
    return str(value)


def load_model_config(
    path: str | Path,
    root: str | Path | None = None,
    require_tokenizer: bool = False,
    tokenizer_config: str | Path | None = None,
    overrides: dict | None = None,
) -> ModelConfig:
    """Load config/model.yaml; the tokenizer fields come from the tokenizer's config when it exists.

    ``root`` resolves a relative ``tokenizer_config`` path (default: the repository root, i.e. the
    parent of the YAML's folder). With ``require_tokenizer`` a missing tokenizer config is an error;
    otherwise the aligner keeps the YAML's values (used by random-weight benchmarks and tests).
    ``tokenizer_config`` replaces the YAML's (``robogesture train --tokenizer-config``);
    ``overrides`` (nested dict) is merged into the YAML first (``--set model.aligner.x=...``).
    """
    path = Path(path)
    cfg = from_dict(ModelConfig, deep_merge(load_yaml(path), overrides or {}))
    if tokenizer_config is not None:
        cfg.tokenizer_config = str(tokenizer_config)
    if cfg.tokenizer_config:
        tok = Path(cfg.tokenizer_config)
        if not tok.is_absolute():
            tok = Path(root) / tok if root is not None else path.resolve().parent.parent / tok
        try:
            cfg.aligner = apply_tokenizer_config(cfg.aligner, read_tokenizer_fields(tok))
        except (FileNotFoundError, ValueError, ImportError, KeyError) as exc:
            if require_tokenizer:
                raise FileNotFoundError(
                    f"cannot read the tokenizer geometry from {tok} (named in {path}): {exc}"
                ) from exc
    cfg.sync()
    return cfg
