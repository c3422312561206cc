"""Attention and MLP building blocks shared by the aligner and the DiT generator.

Cross-attention separates the K/V projection (:meth:`CrossAttention.project_kv`) from the query
side so the generator can project its conditioning once per chunk and reuse it at every ODE step.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def _split_heads(x: torch.Tensor, heads: int) -> torch.Tensor:
    B, N, C = x.shape
    return x.view(B, N, heads, C // heads).transpose(1, 2)


def _merge_heads(x: torch.Tensor) -> torch.Tensor:
    B, H, N, D = x.shape
    return x.transpose(1, 2).reshape(B, N, H * D)


class SelfAttention(nn.Module):
    def __init__(self, dim: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.out = nn.Linear(dim, dim)
        self.dropout = dropout

    def forward(
        self, x: torch.Tensor, key_mask: torch.Tensor | None = None, bias: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``key_mask``: (B, N) bool, True = may be attended to; ``bias``: additive (heads, N, N)."""
        q, k, v = self.qkv(x).chunk(3, dim=-1)
        q, k, v = (_split_heads(t, self.heads) for t in (q, k, v))
        mask = None if key_mask is None else key_mask[:, None, None, :]
        if bias is not None:
            mask = bias if mask is None else bias.masked_fill(~mask, float("-inf"))
        y = F.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=self.dropout if self.training else 0.0)
        return self.out(_merge_heads(y))


class CrossAttention(nn.Module):
    def __init__(self, dim: int, heads: int, dropout: float = 0.0) -> None:
        super().__init__()
        self.heads = heads
        self.q = nn.Linear(dim, dim)
        self.kv = nn.Linear(dim, 2 * dim)
        self.out = nn.Linear(dim, dim)
        self.dropout = dropout

    def project_kv(self, memory: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-head keys and values of ``memory`` (B, S, dim), each (B, heads, S, dim/heads)."""
        k, v = self.kv(memory).chunk(2, dim=-1)
        return _split_heads(k, self.heads), _split_heads(v, self.heads)

    def forward(
        self, x: torch.Tensor, kv: tuple[torch.Tensor, torch.Tensor], bias: torch.Tensor | None = None
    ) -> torch.Tensor:
        """``bias``: additive attention bias (heads, N, S) or None."""
        q = _split_heads(self.q(x), self.heads)
        y = F.scaled_dot_product_attention(
            q, kv[0], kv[1], attn_mask=bias, dropout_p=self.dropout if self.training else 0.0
        )
        return self.out(_merge_heads(y))


def temporal_bias(query_pos: torch.Tensor, key_pos: torch.Tensor, slopes: torch.Tensor) -> torch.Tensor:
    """ALiBi-style additive bias (heads, Nq, Nk) = -slope_h * |t_q - t_k| (positions in frames).

    Heads with a large slope look at frames near their own time (framewise alignment, recent
    history); heads with a small slope see the whole window.
    """
    dist = (query_pos[:, None] - key_pos[None, :]).abs().float()
    return -slopes[:, None, None] * dist[None]


def head_slopes(heads: int, steepest: float = 1.0, flattest: float = 1.0 / 64.0) -> torch.Tensor:
    """Geometric slopes from ``steepest`` to ``flattest`` (one per head)."""
    if heads == 1:
        return torch.tensor([steepest**0.5 * flattest**0.5])
    return torch.logspace(torch.log2(torch.tensor(steepest)), torch.log2(torch.tensor(flattest)), heads, base=2.0)


class MLP(nn.Module):
    def __init__(self, dim: int, mult: float, dropout: float = 0.0) -> None:
        super().__init__()
        hidden = int(round(dim * mult))
        self.fc1 = nn.Linear(dim, hidden)
        self.fc2 = nn.Linear(hidden, dim)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc2(self.drop(F.gelu(self.fc1(x), approximate="tanh")))


class EncoderLayer(nn.Module):
    """Pre-LayerNorm transformer encoder layer (the aligner's layers)."""

    def __init__(self, dim: int, heads: int, ff_mult: float, dropout: float) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim)
        self.attn = SelfAttention(dim, heads, dropout)
        self.norm2 = nn.LayerNorm(dim)
        self.mlp = MLP(dim, ff_mult, dropout)
        self.drop = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, key_mask: torch.Tensor | None = None) -> torch.Tensor:
        x = x + self.drop(self.attn(self.norm1(x), key_mask))
        return x + self.drop(self.mlp(self.norm2(x)))
