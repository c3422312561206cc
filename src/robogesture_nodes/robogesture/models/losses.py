"""Training objectives (paper, "Training Recipes and Objectives").

Stage 1:  lambda_beat * MSE(B_hat, B_target) + CE(Y_hat, Y_target)
Stage 2:  L_vel + lambda_kin * L_kin + lambda_sem * CE(Y_hat, Y_target)

L_vel = E[ sum_t sum_d W_t[t] W_s[d] (v_theta - (M1 - M0))^2 ]
L_kin = E[ sum_{t<T} sum_d Wbar_t[t] W_s[d] (dM1_hat[t] - dM1[t])^2 ],  M1_hat = M_tau + (1 - tau) v_theta,
        dM[t] = M[t+1] - M[t], Wbar_t[t] = (W_t[t] + W_t[t+1]) / 2
Optional (not in the paper): + lambda_limit * L_limit,
L_limit = E[ sum_t sum_d W_s[d] (relu(lo[d] - M1_hat[t, d]) + relu(M1_hat[t, d] - hi[d]))^2 ], the part of
        the predicted clean motion beyond the joint limits (in normalized units), for tau >= limit_tau_min
The sums are taken as means over frames and joints (a constant factor), so the loss scale does
not depend on T or D.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def spatial_weights(hand: torch.Tensor, hand_weight: float) -> torch.Tensor:
    """W_s (D,): ``hand_weight`` on hand joints, 1 elsewhere."""
    return torch.where(hand.bool(), torch.full(hand.shape, float(hand_weight)), torch.ones(hand.shape))


def temporal_weights(semantic_mask: torch.Tensor, frame_weight: float) -> torch.Tensor:
    """W_t (B, T): ``frame_weight`` on frames inside semantic intervals, 1 elsewhere."""
    return 1.0 + (float(frame_weight) - 1.0) * semantic_mask.float()


def velocity_loss(v_pred: torch.Tensor, v_target: torch.Tensor, w_t: torch.Tensor, w_s: torch.Tensor) -> torch.Tensor:
    err = (v_pred - v_target).square()
    return (err * w_t[:, :, None] * w_s[None, None, :]).mean()


def kinetic_loss(
    m1_hat: torch.Tensor,
    m1: torch.Tensor,
    w_t: torch.Tensor,
    w_s: torch.Tensor,
    tau: torch.Tensor | None = None,
    tau_min: float = 0.0,
) -> torch.Tensor:
    """Kinetic consistency on first temporal differences; samples with tau < tau_min are left out."""
    d_hat = m1_hat[:, 1:] - m1_hat[:, :-1]
    d_ref = m1[:, 1:] - m1[:, :-1]
    w_bar = 0.5 * (w_t[:, 1:] + w_t[:, :-1])
    per_sample = ((d_hat - d_ref).square() * w_bar[:, :, None] * w_s[None, None, :]).mean(dim=(1, 2))
    return _gated_mean(per_sample, tau, tau_min)


def limit_loss(
    m1_hat: torch.Tensor,
    lower: torch.Tensor,
    upper: torch.Tensor,
    w_s: torch.Tensor,
    tau: torch.Tensor | None = None,
    tau_min: float = 0.0,
) -> torch.Tensor:
    """Squared excess of ``m1_hat`` (B, T, D) beyond [lower, upper] (D,); 0 inside the limits."""
    excess = F.relu(lower[None, None, :] - m1_hat) + F.relu(m1_hat - upper[None, None, :])
    per_sample = (excess.square() * w_s[None, None, :]).mean(dim=(1, 2))
    return _gated_mean(per_sample, tau, tau_min)


def _gated_mean(per_sample: torch.Tensor, tau: torch.Tensor | None, tau_min: float) -> torch.Tensor:
    """Mean over the samples with tau >= tau_min (all of them when tau_min <= 0)."""
    if tau is None or tau_min <= 0.0:
        return per_sample.mean()
    keep = (tau >= tau_min).float()
    return (per_sample * keep).sum() / keep.sum().clamp_min(1.0)


def beat_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return F.mse_loss(pred, target)


def semantic_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    return F.cross_entropy(logits, labels)


def keyword_loss(token_logits: torch.Tensor, keyword: torch.Tensor) -> torch.Tensor:
    """CE of per-token logits (B, n, C) against per-token keyword classes (B, n); -1 = ignored."""
    if not bool((keyword >= 0).any()):
        return token_logits.sum() * 0.0
    return F.cross_entropy(token_logits.flatten(0, 1), keyword.flatten(), ignore_index=-1)


def topk_accuracy(logits: torch.Tensor, labels: torch.Tensor, k: int) -> float:
    k = min(k, logits.shape[-1])
    top = logits.topk(k, dim=-1).indices
    return float((top == labels[:, None]).any(dim=-1).float().mean())
