"""The motion classifier that judges the semantic gesture hit rate: motion window -> gesture class.

It looks only at motion (never at audio or the generator's semantic head): a window of
``window_frames`` (default 60 = 2 s) x 41 joints, normalized per joint, with the normalized frame
velocity as extra channels, goes through three temporal conv layers (time / 4) and a bidirectional
GRU; the mean and max over time feed a linear layer over ``num_outputs`` = gesture classes + 1
(id 0 = no semantic gesture).

Training data (:func:`library_training_set`): instances of every class of the gesture library
(:class:`robogesture.gestures.generator.GestureGenerator`) blended, as the data pipeline does, onto
beat motion (:class:`robogesture.data.beat.BeatMotion` driven by random prosody), with windows
placed around the stroke; "none" windows are beat motion alone. ``robogesture eval
--train-classifier`` trains and ships it to ``models/gesture_classifier``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

from robogesture.evaluation.motion_metrics import MetricError, fix_length, sliding_windows
from robogesture.evaluation.training import FitConfig, TrainLog, fit, joint_statistics

KIND = "gesture_motion_classifier"


@dataclass
class ClassifierConfig:
    num_outputs: int  # gesture classes + 1 (id 0 = none)
    window_frames: int = 60
    num_joints: int = 41
    fps: int = 30
    channels: tuple[int, ...] = (64, 96, 128)
    kernel: int = 5
    hidden: int = 64  # GRU hidden size per direction
    dropout: float = 0.1
    noise_std: float = 0.01  # rad, Gaussian noise added to training windows
    std_floor: float = 0.02
    names: list[str] = field(default_factory=list)  # class id -> name (optional)
    family_ids: list[int] = field(default_factory=list)  # class id -> family index (optional)

    def __post_init__(self) -> None:
        self.channels = tuple(int(c) for c in self.channels)
        if self.num_outputs < 2:
            raise ValueError("num_outputs must be at least 2 (none + one class)")
        if self.window_frames < 8 or self.num_joints < 1 or self.fps < 1:
            raise ValueError("window_frames must be >= 8; num_joints and fps positive")
        if len(self.channels) != 3 or min(self.channels) < 1:
            raise ValueError("channels must list three positive ints")
        if self.kernel < 1 or self.kernel % 2 == 0:
            raise ValueError("kernel must be a positive odd number")
        if not 0 <= self.dropout < 1 or self.noise_std < 0 or self.std_floor <= 0:
            raise ValueError("dropout in [0, 1), noise_std >= 0, std_floor > 0")
        for name, lst in (("names", self.names), ("family_ids", self.family_ids)):
            if lst and len(lst) != self.num_outputs:
                raise ValueError(f"{name} has {len(lst)} entries for {self.num_outputs} outputs")


class MotionClassifier(nn.Module):
    def __init__(self, cfg: ClassifierConfig) -> None:
        super().__init__()
        self.cfg = cfg
        D, k, (c1, c2, c3) = cfg.num_joints, cfg.kernel, cfg.channels
        self.register_buffer("mean", torch.zeros(D))
        self.register_buffer("std", torch.ones(D))
        self.register_buffer("vel_std", torch.ones(D))
        self.conv = nn.Sequential(
            nn.Conv1d(2 * D, c1, k, padding=k // 2),
            nn.GELU(),
            nn.Conv1d(c1, c2, k, stride=2, padding=k // 2),
            nn.GELU(),
            nn.Conv1d(c2, c3, k, stride=2, padding=k // 2),
            nn.GELU(),
        )
        self.gru = nn.GRU(c3, cfg.hidden, batch_first=True, bidirectional=True)
        self.drop = nn.Dropout(cfg.dropout)
        self.head = nn.Linear(4 * cfg.hidden, cfg.num_outputs)

    def set_statistics(self, mean, std, vel_std) -> None:
        for buf, v in ((self.mean, mean), (self.std, std), (self.vel_std, vel_std)):
            buf.copy_(torch.tensor(np.asarray(v, dtype=np.float32)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Windows (B, T, D) in radians -> logits (B, num_outputs)."""
        pos = (x - self.mean) / self.std
        vel = torch.diff(x, dim=1, prepend=x[:, :1]) / self.vel_std
        h = self.conv(torch.cat([pos, vel], dim=2).transpose(1, 2)).transpose(1, 2)
        h, _ = self.gru(h)
        pooled = torch.cat([h.mean(dim=1), h.amax(dim=1)], dim=1)
        return self.head(self.drop(pooled))

    def _check(self, windows) -> np.ndarray:
        X = np.asarray(windows, dtype=np.float32)
        T, D = self.cfg.window_frames, self.cfg.num_joints
        if X.ndim != 3 or X.shape[1:] != (T, D):
            raise MetricError(f"motion classifier: expected windows of shape (N, {T}, {D}), got {X.shape}")
        if not np.all(np.isfinite(X)):
            raise MetricError("motion classifier: windows contain NaN or Inf")
        return X

    @torch.no_grad()
    def predict_proba(self, windows, batch_size: int = 256) -> np.ndarray:
        """Class probabilities (N, num_outputs) of windows (N, window_frames, D)."""
        X = self._check(windows)
        self.eval()
        out = [
            torch.softmax(self(torch.from_numpy(X[s : s + batch_size])), dim=1).numpy()
            for s in range(0, len(X), batch_size)
        ]
        return np.concatenate(out) if out else np.zeros((0, self.cfg.num_outputs), np.float32)

    def predict_windows(self, motion, stride: int = 5) -> tuple[np.ndarray, np.ndarray]:
        """Slide the classifier over a whole motion (T, D): window centre times (s) and probabilities.

        A motion shorter than one window is edge-padded to one window (centre at its own midpoint).
        """
        Q = np.asarray(motion, dtype=np.float32)
        if Q.ndim != 2 or len(Q) == 0:
            raise MetricError(f"predict_windows: expected a non-empty (frames, joints) array, got {Q.shape}")
        W, fps = self.cfg.window_frames, self.cfg.fps
        if len(Q) < W:
            return np.array([len(Q) / 2 / fps]), self.predict_proba(fix_length(Q, W, "edge")[None])
        wins = sliding_windows(Q, W, stride)
        centres = (np.arange(len(wins)) * stride + W / 2) / fps
        return centres, self.predict_proba(wins)


# ------------------------------------------------------------------------------------------ training
@dataclass
class ClassifierTraining:
    model: MotionClassifier
    log: TrainLog
    fit_config: FitConfig
    meta: dict = field(default_factory=dict)


def train_classifier(
    windows,
    labels,
    config: ClassifierConfig,
    fit_config: FitConfig | None = None,
    val: tuple[np.ndarray, np.ndarray] | None = None,
    balanced: bool = True,
    progress: bool = True,
) -> ClassifierTraining:
    """Train the classifier on windows (N, window_frames, D) with class ids ``labels`` (N,).

    ``balanced`` weights the cross-entropy by inverse class frequency (the "none" windows usually
    outnumber any one class). ``val`` = (windows, labels) is scored (accuracy) during training.
    """
    fc = fit_config or FitConfig()
    model = MotionClassifier(config)
    X = model._check(windows)
    y = np.asarray(labels, dtype=np.int64)
    if y.shape != (len(X),):
        raise MetricError(f"labels: expected ({len(X)},), got {y.shape}")
    if y.min() < 0 or y.max() >= config.num_outputs:
        raise MetricError(f"labels outside [0, {config.num_outputs})")
    mean, std = joint_statistics(X, config.std_floor)
    _, vel_std = joint_statistics(np.diff(X, axis=1), config.std_floor / config.fps)
    model.set_statistics(mean, std, vel_std)
    counts = np.bincount(y, minlength=config.num_outputs).astype(np.float64)
    w = np.where(counts > 0, counts.sum() / np.maximum(counts, 1) / (counts > 0).sum(), 0.0) if balanced else None
    ce = nn.CrossEntropyLoss(weight=None if w is None else torch.as_tensor(w, dtype=torch.float32))
    Xt, yt = torch.from_numpy(X), torch.from_numpy(y)

    def loss_fn(idx: np.ndarray, gen: torch.Generator) -> torch.Tensor:
        xb = Xt[torch.from_numpy(idx)]
        if config.noise_std > 0:
            xb = xb + config.noise_std * torch.randn(xb.shape, generator=gen)
        return ce(model(xb), yt[torch.from_numpy(idx)])

    validate = None
    if val is not None:
        Xv, yv = model._check(val[0]), np.asarray(val[1], dtype=np.int64)

        def validate() -> dict:
            pred = model.predict_proba(Xv).argmax(axis=1)
            return {"val_accuracy": float(np.mean(pred == yv))}

    log = fit(model, len(X), loss_fn, fc, validate, progress, desc="motion classifier")
    return ClassifierTraining(model, log, fc)


# ------------------------------------------------------------------------------------------ storage
def save_classifier(directory: str | Path, model: MotionClassifier, meta: dict | None = None) -> Path:
    from robogesture.models.checkpoint import save_weights

    cfg = asdict(model.cfg)
    cfg["channels"] = list(cfg["channels"])
    return save_weights(directory, model, {"kind": KIND, "config": cfg, "meta": meta or {}})


def load_classifier(directory: str | Path) -> MotionClassifier:
    from robogesture.models.checkpoint import load_weights, read_config

    data = read_config(directory, KIND)
    model = MotionClassifier(ClassifierConfig(**data["config"]))
    load_weights(directory, model)
    return model.eval()


# ------------------------------------------------------------------------------ library training set
def _random_prosody(n: int, fps: int, rng: np.random.Generator):
    """Prosody features of an imaginary utterance (onsets at 2-5 Hz, speech with pauses) for BeatMotion."""
    from robogesture.data.beat import ProsodyFeatures

    onset = np.zeros(n)
    t = rng.uniform(0.1, 0.4)
    while t * fps < n:
        onset[int(t * fps)] = rng.uniform(0.3, 1.0)
        t += rng.uniform(0.2, 0.5)
    speaking = np.ones(n, dtype=bool)
    for _ in range(rng.integers(0, 3)):
        a = int(rng.integers(0, n))
        speaking[a : a + int(rng.uniform(0.3, 1.0) * fps)] = False
    energy = np.where(speaking, rng.uniform(0.4, 1.0, n), 0.0)
    accent = np.where(speaking & (rng.random(n) < 0.05), rng.uniform(0.3, 1.0, n), 0.0)
    return ProsodyFeatures(onset * speaking, energy, accent, speaking.copy(), speaking)


def library_training_set(
    generator,
    num_per_class: int = 60,
    none_windows: int | None = None,
    window_frames: int = 60,
    seed: int = 0,
    classes: Sequence[str] | None = None,
    progress: bool = True,
) -> tuple[np.ndarray, np.ndarray, dict]:
    """Windows (N, window_frames, D) float32, labels (N,) and a summary, from the gesture library.

    For each instance: beat motion of a few seconds from random prosody, the instance blended in at
    a random frame (``robogesture.data.blending.blend``), the velocity limiter of the data pipeline,
    and one window whose centre lies in the instance's stroke-to-hold span (label = its class id).
    ``none_windows`` (default: ``num_per_class``) windows of beat motion alone get label 0.
    ``generator`` is a :class:`robogesture.gestures.generator.GestureGenerator` (IK cached).
    """
    from tqdm import tqdm

    from robogesture.data.beat import BeatMotion, limit_velocity
    from robogesture.data.blending import BlendedGesture, blend
    from robogesture.gestures.generator import GestureError

    lib, cfg = generator.lib, generator.cfg
    fps = cfg.fps
    beat = BeatMotion(cfg, lib.hand_presets["relaxed"])
    rng = np.random.default_rng(seed)
    names = list(classes) if classes is not None else lib.names
    none_windows = num_per_class if none_windows is None else none_windows
    X, y, skipped = [], [], {}
    jobs = [(n, k) for n in names for k in range(num_per_class)] + [(None, k) for k in range(none_windows)]
    for name, _ in tqdm(jobs, desc="classifier data", disable=not progress, leave=False):
        emotion = str(rng.choice(["neutral", "happy", "calm", "excited", "sad"]))
        if name is None:
            n = window_frames + int(rng.integers(0, 2 * fps))
            Q, _ = beat.synthesize(_random_prosody(n, fps, rng), rng, emotion)
            s = int(rng.integers(0, n - window_frames + 1))
            X.append(limit_velocity(cfg, Q)[s : s + window_frames])
            y.append(0)
            continue
        try:
            inst = generator.instance(name, rng)
        except GestureError as exc:
            skipped[name] = str(exc)
            continue
        pad = window_frames
        n = len(inst) + 2 * pad
        Q, _ = beat.synthesize(_random_prosody(n, fps, rng), rng, emotion)
        f0 = pad + int(rng.integers(-pad // 2, pad // 2 + 1))
        Q, _, _ = blend(Q, [BlendedGesture(inst, f0)])
        Q = limit_velocity(cfg, Q)
        lo, hi = f0 + inst.stroke_start, max(f0 + inst.stroke_start, f0 + inst.hold_end)
        centre = int(rng.integers(lo, hi + 1))
        s = int(np.clip(centre - window_frames // 2, 0, n - window_frames))
        X.append(Q[s : s + window_frames])
        y.append(inst.class_id)
    if not X:
        raise MetricError("library_training_set: no windows could be made")
    summary = {
        "windows": len(X),
        "per_class": num_per_class,
        "none_windows": none_windows,
        "classes": len(names),
        "skipped": skipped,
        "seed": seed,
        "window_frames": window_frames,
    }
    return np.stack(X).astype(np.float32), np.asarray(y, dtype=np.int64), summary
