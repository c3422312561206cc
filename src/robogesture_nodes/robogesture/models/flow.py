"""Conditional flow matching on a linear path, ODE sampling and guidance.

Path: M_tau = (1 - tau) M0 + tau M1 with M0 ~ N(0, I), tau in [0, 1]; velocity target M1 - M0.
Sampling integrates dM/dtau = v(M, tau) from tau = 0 (noise) to tau = 1 (motion).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from .config import GUIDANCE_MODES, SOLVERS


def sample_tau(
    n: int, generator: torch.Generator | None = None, mode: str = "uniform", device: torch.device | str = "cpu"
) -> torch.Tensor:
    """Flow times for a batch: uniform on [0, 1), or logit-normal (more mass mid-path)."""
    if mode == "uniform":
        return torch.rand(n, generator=generator, device=device)
    if mode == "logit_normal":
        return torch.sigmoid(torch.randn(n, generator=generator, device=device))
    raise ValueError(f"unknown tau sampling {mode!r}")


def interpolate(m0: torch.Tensor, m1: torch.Tensor, tau: torch.Tensor) -> torch.Tensor:
    """M_tau on the linear path; ``tau`` has shape (B,)."""
    t = tau.view(-1, *([1] * (m0.dim() - 1)))
    return (1.0 - t) * m0 + t * m1


def velocity_target(m0: torch.Tensor, m1: torch.Tensor) -> torch.Tensor:
    return m1 - m0


def predicted_clean(m_tau: torch.Tensor, tau: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """One Euler step to tau = 1: M1_hat = M_tau + (1 - tau) v."""
    t = tau.view(-1, *([1] * (m_tau.dim() - 1)))
    return m_tau + (1.0 - t) * v


@dataclass(frozen=True)
class Guidance:
    """How the batched condition variants are combined into one velocity.

    Passes, in batch order (each of the original batch size):

    - ``none``: [full] -> v_full
    - ``history``: [full, no-history] -> v_nohist + s_h (v_full - v_nohist)
    - ``history_audio``: [full, no-history, neither] ->
      v_null + s_a (v_nohist - v_null) + s_h (v_full - v_nohist)
      (needs a generator trained with audio dropout)
    """

    mode: str = "history"
    history_scale: float = 0.8
    audio_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.mode not in GUIDANCE_MODES:
            raise ValueError(f"guidance mode must be one of {GUIDANCE_MODES}, got {self.mode!r}")

    @property
    def passes(self) -> int:
        return {"none": 1, "history": 2, "history_audio": 3}[self.mode]

    def drop_flags(self, batch: int, device: torch.device | str = "cpu") -> tuple[torch.Tensor, torch.Tensor]:
        """(history_drop, audio_drop) bool vectors for the stacked batch of ``passes * batch``."""
        hist = {"none": [False], "history": [False, True], "history_audio": [False, True, True]}[self.mode]
        audio = {"none": [False], "history": [False, False], "history_audio": [False, False, True]}[self.mode]

        def rep(flags):
            return torch.tensor(flags, device=device).repeat_interleave(batch)

        return rep(hist), rep(audio)

    def combine(self, v: torch.Tensor) -> torch.Tensor:
        parts = v.chunk(self.passes, dim=0)
        if self.mode == "none":
            return parts[0]
        if self.mode == "history":
            full, nohist = parts
            return nohist + self.history_scale * (full - nohist)
        full, nohist, null = parts
        return null + self.audio_scale * (nohist - null) + self.history_scale * (full - nohist)


VelocityFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def step_times(steps: int, solver: str = "euler") -> list[float]:
    """The flow times at which :func:`integrate` evaluates the velocity, in order."""
    dt = 1.0 / steps
    if solver == "euler":
        return [i * dt for i in range(steps)]
    return [t for i in range(steps) for t in (i * dt, i * dt + 0.5 * dt)]


def integrate(velocity: VelocityFn, x0: torch.Tensor, steps: int, solver: str = "euler") -> torch.Tensor:
    """Integrate dx/dtau = velocity(x, tau) from tau = 0 to 1 with ``steps`` uniform steps.

    ``velocity`` receives x (B, ...) and tau (B,). Midpoint costs two evaluations per step.
    """
    if steps < 1:
        raise ValueError("integrate: steps must be >= 1")
    if solver not in SOLVERS:
        raise ValueError(f"integrate: solver must be one of {SOLVERS}, got {solver!r}")
    x = x0
    B = x0.shape[0]
    dt = 1.0 / steps
    for i in range(steps):
        t = torch.full((B,), i * dt, dtype=x.dtype, device=x.device)
        if solver == "euler":
            x = x + dt * velocity(x, t)
        else:
            xm = x + 0.5 * dt * velocity(x, t)
            x = x + dt * velocity(xm, t + 0.5 * dt)
    return x
