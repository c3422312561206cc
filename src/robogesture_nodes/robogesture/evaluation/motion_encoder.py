"""The FGD feature extractor: a temporal convolutional motion autoencoder over fixed-length clips.

A clip is ``clip_frames`` (default 120 = 4 s at 30 fps) x 41 joints in radians, normalized per joint
with statistics of the training motion. The encoder downsamples time by 2 per block (120 -> 15
frames at the default three blocks) and a final linear layer pools the latent frames into one
``latent_dim`` vector (default 128): that vector is the FGD feature. The decoder reconstructs the
clip from it alone, so the feature has to carry the whole clip. Loss: MSE of the positions plus
``velocity_weight`` x MSE of the frame differences (both normalized), which makes the features
sensitive to jitter as well as to poses.

The project trains it on training-split motion (``robogesture eval --train-fgd-encoder``) and
freezes it; the shipped copy lives in ``models/fgd_encoder`` (safetensors + config.json + card).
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

KIND = "fgd_motion_encoder"


@dataclass
class MotionEncoderConfig:
    clip_frames: int = 120
    num_joints: int = 41
    fps: int = 30
    channels: tuple[int, ...] = (64, 128, 256)
    kernel: int = 5
    latent_dim: int = 128
    velocity_weight: float = 1.0
    std_floor: float = 0.02  # rad: joints that barely move in training are not blown up by 1/std

    def __post_init__(self) -> None:
        self.channels = tuple(int(c) for c in self.channels)
        if not self.channels or min(self.channels) < 1:
            raise ValueError("channels must be a non-empty list of positive ints")
        if self.clip_frames % (2 ** len(self.channels)):
            raise ValueError(f"clip_frames {self.clip_frames} must be divisible by 2^{len(self.channels)}")
        if self.kernel < 1 or self.kernel % 2 == 0:
            raise ValueError("kernel must be a positive odd number")
        if self.latent_dim < 1 or self.num_joints < 1 or self.fps < 1:
            raise ValueError("latent_dim, num_joints and fps must be positive")
        if self.velocity_weight < 0 or self.std_floor <= 0:
            raise ValueError("velocity_weight must be >= 0 and std_floor > 0")

    @property
    def latent_frames(self) -> int:
        return self.clip_frames // (2 ** len(self.channels))


def _block(c_in: int, c_out: int, k: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv1d(c_in, c_out, k, stride=stride, padding=k // 2),
        nn.LeakyReLU(0.2),
        nn.Conv1d(c_out, c_out, k, padding=k // 2),
        nn.LeakyReLU(0.2),
    )


class MotionAutoencoder(nn.Module):
    """Conv encoder -> pooled latent (B, latent_dim) -> conv decoder (see the module docstring)."""

    def __init__(self, cfg: MotionEncoderConfig) -> None:
        super().__init__()
        self.cfg = cfg
        D, k, ch = cfg.num_joints, cfg.kernel, cfg.channels
        self.register_buffer("mean", torch.zeros(D))
        self.register_buffer("std", torch.ones(D))
        enc, c_prev = [], D
        for c in ch:
            enc.append(_block(c_prev, c, k, stride=2))
            c_prev = c
        self.encoder = nn.Sequential(*enc)
        flat = ch[-1] * cfg.latent_frames
        self.to_latent = nn.Linear(flat, cfg.latent_dim)
        self.from_latent = nn.Linear(cfg.latent_dim, flat)
        dec = []
        for c_out in [*reversed(ch[:-1]), ch[0]]:
            dec.append(nn.Sequential(nn.Upsample(scale_factor=2, mode="nearest"), _block(c_prev, c_out, k, stride=1)))
            c_prev = c_out
        self.decoder = nn.Sequential(*dec)
        self.out = nn.Conv1d(c_prev, D, k, padding=k // 2)

    # ---- normalization
    def set_statistics(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.mean.copy_(torch.tensor(np.asarray(mean, dtype=np.float32)))
        self.std.copy_(torch.tensor(np.asarray(std, dtype=np.float32)))

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.mean) / self.std

    # ---- model
    def encode(self, x_norm: torch.Tensor) -> torch.Tensor:
        """Normalized clips (B, T, D) -> latent (B, latent_dim)."""
        h = self.encoder(x_norm.transpose(1, 2))
        return self.to_latent(h.flatten(1))

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        """Latent (B, latent_dim) -> normalized clips (B, T, D)."""
        h = self.from_latent(z).view(z.shape[0], self.cfg.channels[-1], self.cfg.latent_frames)
        return self.out(self.decoder(h)).transpose(1, 2)

    def forward(self, x_norm: torch.Tensor) -> torch.Tensor:
        return self.decode(self.encode(x_norm))

    def loss(self, x_norm: torch.Tensor) -> torch.Tensor:
        rec = self(x_norm)
        loss = torch.mean((rec - x_norm) ** 2)
        if self.cfg.velocity_weight > 0:
            dv = torch.diff(rec, dim=1) - torch.diff(x_norm, dim=1)
            loss = loss + self.cfg.velocity_weight * torch.mean(dv**2)
        return loss

    # ---- features (numpy in, numpy out)
    def _check_clips(self, clips) -> np.ndarray:
        X = np.asarray(clips, dtype=np.float32)
        T, D = self.cfg.clip_frames, self.cfg.num_joints
        if X.ndim != 3 or X.shape[1:] != (T, D):
            raise MetricError(f"FGD encoder: expected clips of shape (N, {T}, {D}), got {X.shape}")
        if not np.all(np.isfinite(X)):
            raise MetricError("FGD encoder: clips contain NaN or Inf")
        return X

    @torch.no_grad()
    def features(self, clips, batch_size: int = 256) -> np.ndarray:
        """FGD features (N, latent_dim) of clips (N, clip_frames, D) in radians."""
        X = self._check_clips(clips)
        self.eval()
        out = [
            self.encode(self.normalize(torch.from_numpy(X[s : s + batch_size]))).numpy()
            for s in range(0, len(X), batch_size)
        ]
        return np.concatenate(out, axis=0) if out else np.zeros((0, self.cfg.latent_dim), np.float32)

    def clip_features(self, motions: Sequence[np.ndarray], stride: int | None = None) -> np.ndarray:
        """FGD features of every window of every motion (see :func:`cut_clips`)."""
        return self.features(cut_clips(motions, self.cfg.clip_frames, stride))

    @torch.no_grad()
    def reconstruct(self, clips) -> np.ndarray:
        """Round trip (N, T, D) radians -> radians."""
        X = torch.from_numpy(self._check_clips(clips))
        self.eval()
        return (self(self.normalize(X)) * self.std + self.mean).numpy()


def cut_clips(motions: Sequence[np.ndarray], clip_frames: int, stride: int | None = None) -> np.ndarray:
    """Fixed-length FGD clips from motions of any length: windows of ``clip_frames`` every ``stride``
    frames (default: non-overlapping); a motion shorter than one clip is edge-padded (its last pose
    held) to one clip."""
    stride = clip_frames if stride is None else int(stride)
    parts = []
    for i, m in enumerate(motions):
        m = np.asarray(m, dtype=np.float32)
        if m.ndim != 2 or len(m) == 0:
            raise MetricError(f"motion {i}: expected a non-empty (frames, joints) array, got {m.shape}")
        if len(m) < clip_frames:
            parts.append(fix_length(m, clip_frames, "edge")[None])
        else:
            parts.append(sliding_windows(m, clip_frames, stride))
    if not parts:
        raise MetricError("no motion to cut into clips")
    return np.concatenate(parts, axis=0)


# ------------------------------------------------------------------------------------------ training
@dataclass
class EncoderTraining:
    model: MotionAutoencoder
    log: TrainLog
    fit_config: FitConfig
    meta: dict = field(default_factory=dict)


def train_autoencoder(
    windows,
    config: MotionEncoderConfig | None = None,
    fit_config: FitConfig | None = None,
    val_windows=None,
    progress: bool = True,
) -> EncoderTraining:
    """Train the FGD autoencoder on training clips ``windows`` (N, clip_frames, D) in radians.

    ``val_windows`` (optional, same shape) are scored every ``fit_config.val_every`` steps (the
    reconstruction loss and RMSE in radians go into the log).
    """
    cfg = config or MotionEncoderConfig()
    fc = fit_config or FitConfig()
    model = MotionAutoencoder(cfg)
    X = model._check_clips(windows)
    mean, std = joint_statistics(X, cfg.std_floor)
    model.set_statistics(mean, std)
    Xn = model.normalize(torch.from_numpy(X))
    Vn = None
    if val_windows is not None:
        Vn = model.normalize(torch.from_numpy(model._check_clips(val_windows)))

    def loss_fn(idx: np.ndarray, _gen: torch.Generator) -> torch.Tensor:
        return model.loss(Xn[torch.from_numpy(idx)])

    def validate() -> dict:
        if Vn is None:
            return {}
        rec = model(Vn)
        rmse = torch.sqrt(torch.mean(((rec - Vn) * model.std) ** 2))
        return {"val_loss": float(model.loss(Vn)), "val_rmse_rad": float(rmse)}

    log = fit(model, len(X), loss_fn, fc, validate if Vn is not None else None, progress, desc="fgd encoder")
    return EncoderTraining(model, log, fc)


# ------------------------------------------------------------------------------------------ storage
def save_motion_encoder(directory: str | Path, model: MotionAutoencoder, meta: dict | None = None) -> Path:
    from robogesture.models.checkpoint import save_weights

    cfg = asdict(model.cfg)
    cfg["channels"] = list(cfg["channels"])
    return save_weights(directory, model, {"kind": KIND, "config": cfg, "meta": meta or {}})


def load_motion_encoder(directory: str | Path) -> MotionAutoencoder:
    """Load a saved encoder (FileNotFoundError / ValueError with the reason if it cannot)."""
    from robogesture.models.checkpoint import load_weights, read_config

    data = read_config(directory, KIND)
    model = MotionAutoencoder(MotionEncoderConfig(**data["config"]))
    load_weights(directory, model)
    return model.eval()


# ------------------------------------------------------------------------------------- corpus input
def corpus_clips(
    corpus, split: str = "train", clip_frames: int = 120, stride: int = 30, max_clips: int | None = None, seed: int = 0
) -> np.ndarray:
    """Training clips from a corpus split: windows every ``stride`` frames; a random subset of at most
    ``max_clips`` (seeded) keeps memory bounded."""
    from robogesture.data.corpus import Corpus

    c = corpus if isinstance(corpus, Corpus) else Corpus(corpus)
    entries = c.split(split)
    if not entries:
        raise MetricError(f"{c.root}: no utterances in split {split!r}")
    spans = [(e, s) for e in entries for s in range(0, e["num_frames"] - clip_frames + 1, stride)]
    if not spans:
        raise MetricError(f"{c.root}: no utterance of split {split!r} is {clip_frames} frames long")
    if max_clips is not None and len(spans) > max_clips:
        pick = np.sort(np.random.default_rng(seed).choice(len(spans), size=max_clips, replace=False))
        spans = [spans[i] for i in pick]
    return np.stack([c.motion(e, s, s + clip_frames) for e, s in spans]).astype(np.float32)
