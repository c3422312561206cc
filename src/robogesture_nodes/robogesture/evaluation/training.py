"""The small training loop shared by the evaluation models (FGD motion encoder, motion classifier).

AdamW with a linear warm-up and cosine decay, gradient clipping, a seeded batch sampler, a tqdm
progress bar, and a periodic validation callback. Non-finite losses stop training with an error
instead of silently corrupting the weights.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn


@dataclass
class FitConfig:
    steps: int = 2000
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-4
    warmup: int = 100
    grad_clip: float = 1.0
    seed: int = 0
    val_every: int = 250
    num_threads: int | None = None  # torch threads (None: leave as is)

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1:
            raise ValueError("steps and batch_size must be positive")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"lr must be a positive number, got {self.lr}")
        if self.warmup < 0 or self.val_every < 1:
            raise ValueError("warmup must be >= 0 and val_every >= 1")


@dataclass
class TrainLog:
    """What a training run did: per-step losses, validation figures, wall time."""

    losses: list[float] = field(default_factory=list)
    val: list[dict] = field(default_factory=list)
    steps: int = 0
    wall_s: float = 0.0
    samples: int = 0

    def as_dict(self) -> dict:
        k = max(1, len(self.losses) // 20)
        return {
            "steps": self.steps,
            "wall_s": round(self.wall_s, 2),
            "train_samples": self.samples,
            "loss_first": self.losses[0] if self.losses else None,
            "loss_last": float(np.mean(self.losses[-k:])) if self.losses else None,
            "val": self.val,
        }


def lr_factor(step: int, cfg: FitConfig) -> float:
    if cfg.warmup and step < cfg.warmup:
        return (step + 1) / cfg.warmup
    span = max(1, cfg.steps - cfg.warmup)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, (step - cfg.warmup) / span)))


def fit(
    model: nn.Module,
    num_samples: int,
    loss_fn: Callable[[np.ndarray, torch.Generator], torch.Tensor],
    cfg: FitConfig,
    validate: Callable[[], dict] | None = None,
    progress: bool = True,
    desc: str = "train",
) -> TrainLog:
    """Train ``model`` for ``cfg.steps`` steps on batches of sample indices.

    ``loss_fn(indices, generator)`` returns the scalar loss of the samples ``indices``; the
    generator is seeded from ``cfg.seed`` for any randomness the loss needs (augmentation).
    """
    from tqdm import tqdm

    if num_samples < 1:
        raise ValueError("no training samples")
    if cfg.num_threads:
        torch.set_num_threads(cfg.num_threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    decay = [p for n, p in model.named_parameters() if p.requires_grad and p.ndim >= 2]
    other = [p for n, p in model.named_parameters() if p.requires_grad and p.ndim < 2]
    opt = torch.optim.AdamW(
        [{"params": decay, "weight_decay": cfg.weight_decay}, {"params": other, "weight_decay": 0.0}], lr=cfg.lr
    )
    log = TrainLog(samples=num_samples)
    t0 = time.perf_counter()
    bar = tqdm(range(cfg.steps), desc=desc, disable=not progress, dynamic_ncols=True, leave=False)
    for step in bar:
        model.train()
        for g in opt.param_groups:
            g["lr"] = cfg.lr * lr_factor(step, cfg)
        idx = rng.integers(0, num_samples, size=min(cfg.batch_size, num_samples))
        loss = loss_fn(idx, gen)
        value = float(loss.detach())
        if not math.isfinite(value):
            raise FloatingPointError(f"{desc}: loss became {value} at step {step}")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip > 0:
            nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        opt.step()
        log.losses.append(value)
        log.steps = step + 1
        if progress and step % 10 == 0:
            bar.set_postfix(loss=f"{value:.4f}")
        if validate is not None and ((step + 1) % cfg.val_every == 0 or step + 1 == cfg.steps):
            model.eval()
            with torch.no_grad():
                log.val.append({"step": step + 1, **validate()})
    model.eval()
    log.wall_s = time.perf_counter() - t0
    return log


def joint_statistics(windows: np.ndarray, std_floor: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint mean and std (floored) over every frame of ``windows`` (N, T, D)."""
    flat = np.asarray(windows, dtype=np.float64).reshape(-1, windows.shape[-1])
    return flat.mean(axis=0), np.maximum(flat.std(axis=0), std_floor)
