"""Hierarchical semantic-acoustic aligner.

A transformer over the tokenizer's codes of one audio window (current chunk + 2 s history).
Input: the sum of one embedding per codebook plus a learned position (counted from the window end).
Every layer attends over the whole window (the window holds only audio that has already arrived,
so no causal mask is needed; padding before an utterance start is masked out).

Outputs (:class:`AlignerOutput`), all resampled by linear interpolation along time from the token
frame rate to the motion frame rate, so the generator sees one feature per motion frame whatever
the tokenizer is:

- ``first``   output of layer ``first_layer`` (injected into the generator's first block),
- ``shallow`` output of layer ``shallow_layer`` -> beat head: B_hat (T x 2) for the current chunk,
- ``deep``    final layer -> attention-pooled over the current chunk -> semantic head logits
  (gesture classes + "none") and the compressed global semantic vector (the generator's FiLM input).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from .attention import EncoderLayer
from .config import AlignerConfig

TIME_EPS = 1e-6


def window_resample_matrix(
    num_tokens: int, frame_rate: float, num_motion: int, fps: float, token_end_offset: float = 0.0
) -> np.ndarray:
    """Linear-interpolation matrix R (num_motion, num_tokens): motion_feats = R @ token_feats.

    Times are measured from the motion window's end. Token ``i`` covers
    ``[offset - (L - i) / frame_rate, offset - (L - i - 1) / frame_rate)`` (``offset`` =
    ``token_end_offset``, >= 0 when the last token reaches past the window end), motion frame ``j``
    covers ``[-(M - j) / fps, -(M - j - 1) / fps)``; values are taken at the interval centres and
    held constant beyond the first/last token.
    """
    if num_tokens < 1 or num_motion < 1:
        raise ValueError("window_resample_matrix: need at least one token and one motion frame")
    t0 = token_end_offset - (num_tokens - 0.5) / frame_rate  # centre of token 0
    s = -(num_motion - np.arange(num_motion) - 0.5) / fps  # motion frame centres
    u = np.clip((s - t0) * frame_rate, 0.0, num_tokens - 1)
    i0 = np.floor(u).astype(int)
    w = u - i0
    i1 = np.minimum(i0 + 1, num_tokens - 1)
    R = np.zeros((num_motion, num_tokens), dtype=np.float32)
    rows = np.arange(num_motion)
    np.add.at(R, (rows, i0), 1.0 - w)
    np.add.at(R, (rows, i1), w)
    return R


def chunk_code_window(cfg: AlignerConfig, k: int) -> tuple[int, int, float]:
    """Token frames of chunk ``k``'s audio window: (first index, end index (exclusive), offset in s).

    Indices count token frames from the utterance start (negative = before it, i.e. padding);
    ``offset`` is how far the last token frame reaches past the chunk end (0 when a chunk is a
    whole number of token frames and the model has no lookahead; with ``cfg.lookahead_s`` the window
    moves :func:`lookahead_frames` later). Training windows must be cut the same way.
    """
    fr = cfg.frame_rate
    end_t = (k + 1) * cfg.chunk_frames / cfg.fps
    start_t = end_t - cfg.window_seconds
    shift = lookahead_frames(cfg)
    i_end = int(math.ceil(end_t * fr - TIME_EPS)) + shift
    i_start = int(math.floor(start_t * fr + TIME_EPS)) + shift
    return i_start, i_end, i_end / fr - end_t


def lookahead_frames(cfg: AlignerConfig, lookahead_s: float | None = None) -> int:
    """Token frames a window reaches past its chunk's end: ``lookahead_s`` (default the model's), rounded up."""
    s = cfg.lookahead_s if lookahead_s is None else lookahead_s
    return int(math.ceil(s * cfg.frame_rate - TIME_EPS)) if s > 0 else 0


def _subsampled(length: int, stride: int) -> int:
    """Tokens left after a stride-``stride`` convolution with "same" padding."""
    return (length - 1) // stride + 1


@dataclass
class AlignerOutput:
    first: torch.Tensor  # (B, H + T, d) per motion frame of the window
    shallow: torch.Tensor  # (B, H + T, d)
    deep: torch.Tensor  # (B, H + T, d)
    beat: torch.Tensor  # (B, T, 2) in [0, 1]
    logits: torch.Tensor  # (B, num_classes + 1)
    global_semantic: torch.Tensor  # (B, semantic_dim)
    tokens: torch.Tensor | None = None  # (B, n, d) deep features per (subsampled) token, before resampling
    pooled: torch.Tensor | None = None  # (B, d) the semantic head's pooled input (see global_semantic_of)


class Aligner(nn.Module):
    def __init__(self, cfg: AlignerConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, K, V = cfg.d_model, cfg.num_codebooks, cfg.codebook_size
        # one table holds every codebook's embeddings (and a padding row each): sum over codebooks
        self.embed = nn.Embedding(K * (V + 1), d)
        self.register_buffer("code_offsets", torch.arange(K) * (V + 1), persistent=False)
        self.max_tokens = cfg.window_frames + 2  # room for the phase of fractional frame rates
        self.stride = cfg.conv_stride
        self.front = nn.ModuleList(
            nn.Conv1d(d, d, cfg.conv_kernel, stride=cfg.conv_stride if i == 0 else 1, padding=cfg.conv_kernel // 2)
            for i in range(cfg.conv_layers)
        )
        self.front_norm = nn.LayerNorm(d) if self.front else nn.Identity()
        self.pos = nn.Parameter(torch.zeros(1, _subsampled(self.max_tokens, self.stride), d))
        self.layers = nn.ModuleList(
            EncoderLayer(d, cfg.num_heads, cfg.ff_mult, cfg.dropout) for _ in range(cfg.num_layers)
        )
        self.norm_first = nn.LayerNorm(d)
        self.norm_shallow = nn.LayerNorm(d)
        self.norm_deep = nn.LayerNorm(d)
        self.beat_head = nn.Sequential(nn.Linear(d, d // 2), nn.GELU(), nn.Linear(d // 2, 2))
        self.pool_query = nn.Parameter(torch.zeros(d))
        self.pool_key = nn.Linear(d, d)
        self.semantic_head = nn.Sequential(
            nn.Linear(d, d), nn.GELU(), nn.Dropout(cfg.dropout), nn.Linear(d, cfg.num_outputs)
        )
        self.semantic_proj = nn.Linear(d + cfg.num_outputs, cfg.semantic_dim)
        S = cfg.semantic_bag
        if S:
            # code histograms, standardised per entry by running statistics (rare, word-specific codes
            # count as much as frequent ones), then an MLP
            self.register_buffer("bag_offsets", torch.arange(S) * V, persistent=False)
            self.bag_norm = nn.BatchNorm1d(2 * S * V)
            self.bag_proj = nn.Sequential(nn.Linear(2 * S * V, d), nn.GELU(), nn.Dropout(cfg.dropout), nn.Linear(d, d))
        # code frames of the current chunk at the window's end (the bag's second half; with a lookahead,
        # the last chunk's length of audio heard)
        self.chunk_tokens = max(1, int(round(cfg.chunk_frames / cfg.fps * cfg.frame_rate)))
        self.keyword_head = nn.Linear(d, cfg.num_outputs)  # training only: per-token keyword spotting
        # the window's end past the chunk's end that ``default_resample`` is for: the lookahead
        self.default_offset = lookahead_frames(cfg) / cfg.frame_rate
        R = window_resample_matrix(
            cfg.window_frames, cfg.frame_rate, cfg.window_motion_frames, cfg.fps, self.default_offset
        )
        self.register_buffer("default_resample", torch.from_numpy(R), persistent=False)
        self._init_weights()

    def _upsample(self, length: int, n: int, device: torch.device) -> torch.Tensor:
        """(length, n) linear interpolation from the subsampled tokens (token j at input frame j * stride)."""
        length, n = int(length), int(n)  # plain ints also while tracing (a constant of the exported graph)
        key = (length, n)
        cache = self.__dict__.setdefault("_up_cache", {})
        if key not in cache:
            u = np.clip(np.arange(length) / self.stride, 0.0, n - 1)
            i0 = np.floor(u).astype(int)
            w = u - i0
            i1 = np.minimum(i0 + 1, n - 1)
            U = np.zeros((length, n), dtype=np.float32)
            np.add.at(U, (np.arange(length), i0), 1.0 - w)
            np.add.at(U, (np.arange(length), i1), w)
            cache[key] = torch.from_numpy(U)
        return cache[key].to(device)

    def _init_weights(self) -> None:
        # the code embeddings sum to unit scale, well above the position embedding, so that what was
        # said (not only where in the window) drives the first layers from the start
        nn.init.normal_(self.embed.weight, std=1.0 / math.sqrt(self.cfg.num_codebooks))
        nn.init.normal_(self.pos, std=0.02)
        nn.init.normal_(self.pool_query, std=0.02)
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                nn.init.zeros_(m.bias)

    def forward(
        self, codes: torch.Tensor, code_pad: torch.Tensor | None = None, resample: torch.Tensor | None = None
    ) -> AlignerOutput:
        """``codes`` (B, L, K) int; ``code_pad`` (B, L) bool (True = padding); ``resample`` (M, L) or
        (B, M, L), default: the matrix for a window of exactly ``cfg.window_frames`` tokens."""
        cfg = self.cfg
        B, L, K = codes.shape
        if K != cfg.num_codebooks:
            raise ValueError(f"aligner expects {cfg.num_codebooks} codebooks, got {K}")
        if L > self.max_tokens:
            raise ValueError(f"aligner window holds at most {self.max_tokens} token frames, got {L}")
        code_pad_in = code_pad
        idx = codes.long().clamp(0, cfg.codebook_size - 1)
        if code_pad is not None:
            idx = torch.where(code_pad[..., None], torch.full_like(idx, cfg.codebook_size), idx)
        x = self.embed(idx + self.code_offsets).sum(dim=2)
        if self.front:
            x = x.transpose(1, 2)
            for conv in self.front:
                x = F.gelu(conv(x))
            x = self.front_norm(x.transpose(1, 2))  # unit scale: the content dominates the position at init
            if code_pad is not None and self.stride > 1:
                code_pad = code_pad[:, :: self.stride]  # a subsampled token is padding if its centre frame is
        n = x.shape[1]
        x = x + self.pos[:, self.pos.shape[1] - n :]
        key_mask = None
        if code_pad is not None:
            valid = ~code_pad
            # a window that is all padding attends to everything rather than producing NaN
            key_mask = valid | ~valid.any(dim=1, keepdim=True)
        hidden = []
        for layer in self.layers:
            x = layer(x, key_mask)
            hidden.append(x)
        if resample is None:
            if L != cfg.window_frames:
                raise ValueError(
                    f"window of {L} token frames needs an explicit resample matrix (default is for {cfg.window_frames})"
                )
            resample = self.default_resample
        if self.stride > 1:  # back from the subsampled tokens to the token grid the matrix expects
            resample = resample @ self._upsample(L, n, x.device)
        first = resample @ self.norm_first(hidden[cfg.first_layer - 1])
        shallow = resample @ self.norm_shallow(hidden[cfg.shallow_layer - 1])
        tokens = self.norm_deep(x)
        deep = resample @ tokens
        T = cfg.chunk_frames
        beat = torch.sigmoid(self.beat_head(shallow[:, -T:]))
        current = deep[:, -T:]
        scores = (self.pool_key(current) @ self.pool_query) / math.sqrt(cfg.d_model)
        pooled = (F.softmax(scores, dim=1)[..., None] * current).sum(dim=1)
        if cfg.semantic_bag:
            pooled = pooled + self.bag_proj(self.bag_norm(self._bag(codes, code_pad_in)))
        logits = self.semantic_head(pooled)
        global_semantic = self.global_semantic_of(pooled, F.softmax(logits, dim=-1))
        return AlignerOutput(first, shallow, deep, beat, logits, global_semantic, tokens, pooled)

    def global_semantic_of(self, pooled: torch.Tensor, probs: torch.Tensor) -> torch.Tensor:
        """The compressed global semantic vector (FiLM input) of pooled features and class probabilities
        (the oracle diagnostic passes a one-hot ground-truth class instead of the head's output)."""
        return self.semantic_proj(torch.cat([pooled, probs], dim=-1))

    def _bag(self, codes: torch.Tensor, code_pad: torch.Tensor | None) -> torch.Tensor:
        """(B, 2 S V): the histograms of the first ``S = semantic_bag`` codebooks over the window's real
        frames and over the current chunk's (each normalised by its number of frames)."""
        S, V = self.cfg.semantic_bag, self.cfg.codebook_size
        B, L = codes.shape[:2]
        idx = codes[..., :S].long().clamp(0, V - 1) + self.bag_offsets  # (B, L, S)
        valid = torch.ones(B, L, device=codes.device) if code_pad is None else (~code_pad).float()
        n = self.chunk_tokens
        in_chunk = torch.zeros(B, L, device=codes.device)
        in_chunk[:, -n:] = 1.0
        out = []
        for w in (valid, valid * in_chunk):
            h = torch.zeros(B, S * V, device=codes.device)
            h.scatter_add_(1, idx.reshape(B, -1), w[..., None].expand(B, L, S).reshape(B, -1))
            out.append(h / w.sum(1, keepdim=True).clamp(min=1.0))
        return torch.cat(out, dim=1)

    def keyword_logits(self, out: AlignerOutput) -> torch.Tensor:
        """Per-token class logits (B, n, C) of the deep features (the auxiliary keyword loss)."""
        return self.keyword_head(out.tokens)

    def token_targets(self, per_frame: torch.Tensor) -> torch.Tensor:
        """Per-code-frame targets (B, L) on the token grid the transformer runs at (B, n)."""
        return per_frame[:, :: self.stride] if self.stride > 1 else per_frame
