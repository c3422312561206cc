"""Streaming conditional motion generator: a DiT over one motion chunk (one token per frame).

Conditioning paths (paper, "Streaming Conditional Motion Generator" and supplementary):

- Global macro-modulation: adaLN-Zero (FiLM on the normalised features, scale/shift/gate per
  sub-layer, zero-initialised so every block starts as the identity) from the flow-time embedding
  plus the aligner's compressed global semantic vector.
- Framewise micro-alignment: cross-attention whose K/V are the per-frame shallow + deep aligner
  features of the 3T window, and -- in the later blocks only (delayed history injection) -- the
  projected past motion (H frames). ``reversed_history_injection`` moves it to the early blocks.
- The first-layer audio features of the current chunk are added to the first block's input.
- Anti-Inertia masking: a history-dropped sample sees a learned null token at every history
  position instead of the projected past motion (no information about it remains).
- Class input (``class_input``, v3): a probability vector over the gesture classes (the aligner's
  top-k, or a one-hot class) through a linear embedding, added to the FiLM vector and to every
  frame token; audio dropout drops it too.
- Template input (``template_input``, v3): per frame, the canonical trajectory of the gesture to
  perform (blend weight per owned joint and the weighted target pose, from a bank of the library's
  classes stored in the checkpoint; :mod:`robogesture.models.templates`) through a linear map,
  added to the first block's input; audio dropout drops it too.
- Beat input (``beat_input``, v3): the aligner's beat-head prediction per frame (predicted motion
  speed, audio onset strength) through a linear map, added to the first block's input; audio
  dropout drops it too.

Motion is predicted in a normalised joint space (per-joint mean/std buffers stored in the
checkpoint); :meth:`Generator.normalize` / :meth:`Generator.denormalize` map to and from radians.
The conditioning K/V are computed once per chunk by :meth:`Generator.encode` and reused at every
ODE step by :meth:`Generator.velocity`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from .attention import MLP, CrossAttention, SelfAttention, head_slopes, temporal_bias
from .config import GeneratorConfig


def _sinusoid(length: int, dim: int) -> torch.Tensor:
    pos = torch.arange(length, dtype=torch.float32)[:, None]
    freq = torch.exp(-math.log(10000.0) * torch.arange(0, dim, 2, dtype=torch.float32) / dim)
    pe = torch.zeros(length, dim)
    pe[:, 0::2] = torch.sin(pos * freq)
    pe[:, 1::2] = torch.cos(pos * freq[: dim // 2])
    return pe


def _zero_where(drop: torch.Tensor | None, x: torch.Tensor) -> torch.Tensor:
    """``x`` (B, ...) with the rows of dropped samples (``drop`` (B,) True) set to 0."""
    return x if drop is None else torch.where(drop.view(-1, *[1] * (x.dim() - 1)), torch.zeros_like(x), x)


def _modulate(x: torch.Tensor, shift: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    return x * (1.0 + scale[:, None]) + shift[:, None]


class TimestepEmbedder(nn.Module):
    def __init__(self, freq_dim: int, dim: int) -> None:
        super().__init__()
        self.freq_dim = freq_dim
        self.mlp = nn.Sequential(nn.Linear(freq_dim, dim), nn.SiLU(), nn.Linear(dim, dim))
        half = freq_dim // 2
        self.register_buffer(
            "freqs", torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / half), persistent=False
        )

    def forward(self, tau: torch.Tensor) -> torch.Tensor:
        args = (tau.float() * 1000.0)[:, None] * self.freqs[None]
        return self.mlp(torch.cat([torch.cos(args), torch.sin(args)], dim=-1))


class DiTBlock(nn.Module):
    """Self-attention, cross-attention and MLP, each pre-normalised, modulated and gated (adaLN-Zero)."""

    MODS = 9  # (shift, scale, gate) x (self-attn, cross-attn, mlp)

    def __init__(
        self, dim: int, heads: int, mlp_mult: float, dropout: float, has_memory: bool, mixed_memory: bool = False
    ) -> None:
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.attn = SelfAttention(dim, heads, dropout)
        self.has_memory = has_memory
        if has_memory:
            self.norm2 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
            self.cross = CrossAttention(dim, heads, dropout)
        self.norm3 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.mlp = MLP(dim, mlp_mult, dropout)
        # per-head attention offset of the history keys relative to the audio keys (blocks whose
        # memory holds both): lets each head pick its source without learning it through dot products
        self.history_logit = nn.Parameter(torch.zeros(heads)) if mixed_memory else None

    def forward(
        self,
        x: torch.Tensor,
        mod: torch.Tensor,
        kv: tuple[torch.Tensor, torch.Tensor] | None,
        self_bias: torch.Tensor | None = None,
        cross_bias: torch.Tensor | None = None,
    ) -> torch.Tensor:
        s1, c1, g1, s2, c2, g2, s3, c3, g3 = mod.chunk(self.MODS, dim=-1)
        x = x + g1[:, None] * self.attn(_modulate(self.norm1(x), s1, c1), bias=self_bias)
        if kv is not None:
            x = x + g2[:, None] * self.cross(_modulate(self.norm2(x), s2, c2), kv, cross_bias)
        return x + g3[:, None] * self.mlp(_modulate(self.norm3(x), s3, c3))


@dataclass
class GeneratorInputs:
    """What the generator is conditioned on, for a batch of chunks."""

    history: torch.Tensor  # (B, H, D) past motion, NORMALISED joint space
    first: torch.Tensor | None = None  # (B, H + T, da) aligner first-layer features
    shallow: torch.Tensor | None = None  # (B, H + T, da)
    deep: torch.Tensor | None = None  # (B, H + T, da)
    global_semantic: torch.Tensor | None = None  # (B, g)
    class_probs: torch.Tensor | None = None  # (B, num_class_outputs): class_input generators
    template: torch.Tensor | None = None  # (B, T, 3) int64 template track (models/templates.py); None: none
    beat: torch.Tensor | None = None  # (B, T, 2) the aligner's beat-head prediction: beat_input generators

    def repeat(self, n: int) -> GeneratorInputs:
        def rep(t):
            return None if t is None else t.repeat(n, *([1] * (t.dim() - 1)))

        return GeneratorInputs(
            rep(self.history),
            rep(self.first),
            rep(self.shallow),
            rep(self.deep),
            rep(self.global_semantic),
            rep(self.class_probs),
            rep(self.template),
            rep(self.beat),
        )


@dataclass
class Conditioning:
    """Per-chunk cache: cross-attention K/V per block, the first block's input bias, the FiLM vector.

    With ``groups`` (guidance passes, :meth:`Generator.pass_groups`), the blocks before the first
    one that sees the past motion run once per group of identical rows instead of once per row:
    their K/V, ``x_bias`` and ``semantic`` hold one row per group (``firsts``: each group's first
    row), and ``rows`` maps every row of the batch to its group after them."""

    kv: list[tuple[torch.Tensor, torch.Tensor] | None]
    cross_bias: list[torch.Tensor | None]  # per block: additive attention bias (heads, T, S)
    x_bias: torch.Tensor  # (B, T, d), or (G, T, d) with groups
    semantic: torch.Tensor | None  # (B, d), or (G, d) with groups
    groups: tuple[torch.Tensor, torch.Tensor] | None = None  # (firsts (G,), rows (B,)) int64


class Generator(nn.Module):
    def __init__(self, cfg: GeneratorConfig) -> None:
        super().__init__()
        self.cfg = cfg
        d, D, H, T = cfg.d_model, cfg.num_joints, cfg.history_frames, cfg.chunk_frames
        self.register_buffer("joint_mean", torch.zeros(D))
        self.register_buffer("joint_std", torch.ones(D))
        self.register_buffer("rest_pose", torch.zeros(D))  # radians; the default initial history
        if cfg.limit_margin > 0:  # radians; the range the bounded coordinate bends into (set_limits)
            self.register_buffer("joint_lower", torch.full((D,), -math.pi))
            self.register_buffer("joint_upper", torch.full((D,), math.pi))
        self.x_in = nn.Linear(D, d)
        self.pos = nn.Parameter(_sinusoid(H + T, d)[None] * 0.1)
        # each history token sees its frame and the frame-to-frame change (the kinematic state)
        self.hist_in = nn.Linear(2 * D, d)
        self.hist_null = nn.Parameter(torch.zeros(1, 1, d))
        self.memory_type = nn.Parameter(torch.zeros(2, d))  # 0: audio tokens, 1: history tokens
        if cfg.use_audio:
            self.audio_in = nn.Linear(2 * cfg.audio_dim, d)
            self.first_in = nn.Linear(cfg.audio_dim, d)
            self.audio_null = nn.Parameter(torch.zeros(1, 1, d))
        if cfg.use_film:
            self.semantic_in = nn.Sequential(nn.Linear(cfg.semantic_dim, d), nn.SiLU(), nn.Linear(d, d))
        if cfg.class_input:
            if cfg.num_class_outputs <= 0:
                raise ValueError("GeneratorConfig.class_input needs num_class_outputs (set from the aligner config)")
            self.class_in = nn.Linear(cfg.num_class_outputs, d, bias=False)  # row c = class c's embedding
            self.class_token = nn.Linear(d, d)  # its share of every frame token
        if cfg.template_input:
            C, L = cfg.template_classes, cfg.template_frames
            if C <= 0 or L <= 1:
                raise ValueError(
                    "GeneratorConfig.template_input needs template_classes and template_frames "
                    "(set from the aligner config and the template bank)"
                )
            self.register_buffer("template_pose", torch.zeros(C, 2, L, D))  # rad (templates.TemplateBank)
            self.register_buffer("template_weight", torch.zeros(C, 2, L))
            self.register_buffer("template_mask", torch.zeros(C, 2, D))
            self.template_in = nn.Linear(2 * D, d, bias=False)  # no template: exactly no contribution
        if cfg.beat_input:
            self.beat_in = nn.Linear(2, d)
        self.t_embed = TimestepEmbedder(cfg.time_freq_dim, d)
        self.history_blocks = frozenset(cfg.blocks_with_history())
        self.blocks = nn.ModuleList(
            DiTBlock(
                d,
                cfg.num_heads,
                cfg.mlp_mult,
                cfg.dropout,
                has_memory=cfg.use_audio or i in self.history_blocks,
                mixed_memory=cfg.use_audio and i in self.history_blocks,
            )
            for i in range(cfg.num_blocks)
        )
        self._register_biases()
        self.modulation = nn.Sequential(nn.SiLU(), nn.Linear(d, cfg.num_blocks * DiTBlock.MODS * d + 2 * d))
        self.final_norm = nn.LayerNorm(d, elementwise_affine=False, eps=1e-6)
        self.out = nn.Linear(d, D)
        self._init_weights()

    def _register_biases(self) -> None:
        """Temporal attention biases (ALiBi-style, see :func:`temporal_bias`), one per memory layout."""
        cfg = self.cfg
        H, T = cfg.history_frames, cfg.chunk_frames
        self._cross_layout: list[str | None] = []
        if not cfg.temporal_bias:
            self.self_bias = None
            self._cross_layout = [None] * cfg.num_blocks
            return
        slopes = head_slopes(cfg.num_heads)
        q = torch.arange(H, H + T)
        audio, hist = torch.arange(H + T), torch.arange(H)
        self.register_buffer("self_bias", temporal_bias(q, q, slopes), persistent=False)
        self.register_buffer("bias_audio", temporal_bias(q, audio, slopes), persistent=False)
        self.register_buffer("bias_audio_hist", temporal_bias(q, torch.cat([audio, hist]), slopes), persistent=False)
        self.register_buffer("bias_hist", temporal_bias(q, hist, slopes), persistent=False)
        for i in range(cfg.num_blocks):
            has_hist = i in self.history_blocks
            if cfg.use_audio:
                self._cross_layout.append("bias_audio_hist" if has_hist else "bias_audio")
            else:
                self._cross_layout.append("bias_hist" if has_hist else None)

    def _cross_bias(self, i: int) -> torch.Tensor | None:
        name = self._cross_layout[i]
        bias = None if name is None else getattr(self, name)
        if name == "bias_audio_hist":
            A = self.cfg.history_frames + self.cfg.chunk_frames  # audio keys first, then history keys
            bias = torch.cat([bias[..., :A], bias[..., A:] + self.blocks[i].history_logit[:, None, None]], dim=-1)
        return bias

    def _init_weights(self) -> None:
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)
        nn.init.normal_(self.hist_null, std=0.02)
        nn.init.normal_(self.memory_type, std=0.02)
        if self.cfg.use_audio:
            nn.init.normal_(self.audio_null, std=0.02)
        if self.cfg.class_input:
            nn.init.normal_(self.class_in.weight, std=self.cfg.d_model**-0.5)  # unit-norm rows
        for lin in self.t_embed.mlp:
            if isinstance(lin, nn.Linear):
                nn.init.normal_(lin.weight, std=0.02)
        # adaLN-Zero: every block (and the output layer) starts as the identity / zero
        nn.init.zeros_(self.modulation[-1].weight)
        nn.init.zeros_(self.modulation[-1].bias)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    # ----- joint-space normalisation -------------------------------------------------------
    def set_normalization(
        self, mean: torch.Tensor, std: torch.Tensor, rest_pose: torch.Tensor | None = None, min_std: float = 1e-3
    ) -> None:
        with torch.no_grad():
            self.joint_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
            self.joint_std.copy_(torch.as_tensor(std, dtype=torch.float32).clamp_min(min_std))
            self.rest_pose.copy_(torch.as_tensor(mean if rest_pose is None else rest_pose, dtype=torch.float32))

    def set_limits(self, lower, upper) -> None:
        """Joint limits (radians) of a bounded generator (``cfg.limit_margin`` > 0)."""
        lower, upper = (torch.as_tensor(b, dtype=torch.float32) for b in (lower, upper))
        m = self.cfg.limit_margin
        if m <= 0:
            raise ValueError("set_limits: this generator is not bounded (GeneratorConfig.limit_margin is 0)")
        if lower.shape != self.joint_lower.shape or upper.shape != self.joint_upper.shape:
            raise ValueError(f"set_limits: {tuple(lower.shape)} limits for {self.cfg.num_joints} joints")
        if bool(torch.any(upper - lower < 4 * m)):
            raise ValueError(f"set_limits: a joint range is narrower than 4 x limit_margin ({4 * m} rad)")
        with torch.no_grad():
            self.joint_lower.copy_(lower)
            self.joint_upper.copy_(upper)

    # The bounded coordinate u of a joint with limits [lo, hi] and margin m: q = u inside
    # [lo + m, hi - m]; beyond, q = knee + 2m tanh((u - knee) / 2m), which is smooth (slope 1 at the
    # knee) and never passes lo - m or hi + m. A frame resting on a limit sits 0.1 m past it in u,
    # so the coordinate is the angle almost everywhere and the stats of the data in radians serve it.
    def _to_angle(self, u: torch.Tensor) -> torch.Tensor:
        m = self.cfg.limit_margin
        if m <= 0:
            return u
        top, bottom = self.joint_upper - m, self.joint_lower + m
        w = 2 * m
        above = top + w * torch.tanh((u - top) / w)
        below = bottom + w * torch.tanh((u - bottom) / w)
        return torch.where(u > top, above, torch.where(u < bottom, below, u))

    def _from_angle(self, q: torch.Tensor) -> torch.Tensor:
        m = self.cfg.limit_margin
        if m <= 0:
            return q
        top, bottom = self.joint_upper - m, self.joint_lower + m
        w = 2 * m
        edge = 1.0 - 1e-3  # an angle at or past limit + m maps to a finite u

        def atanh(x: torch.Tensor) -> torch.Tensor:  # (ONNX opset 17 has no exporter for aten::atanh)
            return 0.5 * torch.log((1.0 + x) / (1.0 - x))

        above = top + w * atanh(((q - top) / w).clamp(0.0, edge))
        below = bottom + w * atanh(((q - bottom) / w).clamp(-edge, 0.0))
        return torch.where(q > top, above, torch.where(q < bottom, below, q))

    def normalize(self, q: torch.Tensor) -> torch.Tensor:
        """Radians -> the generator's normalised coordinate."""
        return (self._from_angle(q) - self.joint_mean) / self.joint_std

    def denormalize(self, m: torch.Tensor) -> torch.Tensor:
        """The generator's normalised coordinate -> radians (within ``limit_margin`` of the limits
        when bounded)."""
        return self._to_angle(m * self.joint_std + self.joint_mean)

    def angle_bounds(self) -> tuple[torch.Tensor, torch.Tensor] | None:
        """(lower, upper) radians no output passes, or None for an unbounded generator."""
        m = self.cfg.limit_margin
        return None if m <= 0 else (self.joint_lower - m, self.joint_upper + m)

    def set_templates(self, bank) -> None:
        """Copy a :class:`robogesture.models.templates.TemplateBank` into the buffers."""
        with torch.no_grad():
            for name, value in (("pose", bank.pose), ("weight", bank.weight), ("mask", bank.mask)):
                buf = getattr(self, f"template_{name}")
                t = torch.as_tensor(value, dtype=torch.float32)
                if t.shape != buf.shape:
                    raise ValueError(
                        f"template bank {name}: shape {tuple(t.shape)}, the generator expects {tuple(buf.shape)}"
                    )
                buf.copy_(t)

    def template_features(self, track: torch.Tensor) -> torch.Tensor:
        """(B, T, 2D) per frame: the template's blend weight per owned joint, and the normalised
        target pose times that weight (0 where no template runs)."""
        L = self.cfg.template_frames
        c, s, i = track.long().unbind(-1)
        inside = (i >= 0) & (c > 0)
        c, i = torch.where(inside, c, 0), i.clamp(0, L - 1)
        w = self.template_weight[c, s, i] * inside  # (B, T)
        wm = w[..., None] * self.template_mask[c, s]  # (B, T, D)
        return torch.cat([wm * self.normalize(self.template_pose[c, s, i]), wm], dim=-1)

    # ----- conditioning (once per chunk) ---------------------------------------------------
    HISTORY_VELOCITY_SCALE = 10.0  # brings normalised per-frame changes to about unit size

    def history_features(self, history: torch.Tensor) -> torch.Tensor:
        """(B, H, 2D): the normalised past motion and its first difference (0 for the first frame)."""
        delta = history - torch.cat([history[:, :1], history[:, :-1]], dim=1)  # exportable (no aten::diff)
        return torch.cat([history, self.HISTORY_VELOCITY_SCALE * delta], dim=-1)

    def embed_conditions(
        self, inputs: GeneratorInputs, history_drop: torch.Tensor | None = None, audio_drop: torch.Tensor | None = None
    ) -> tuple[torch.Tensor | None, torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """Token embeddings of the conditions: (audio tokens, history tokens, first-block bias, FiLM vector).

        With ``class_input`` the class embedding is part of the first-block bias and of the FiLM vector."""
        cfg = self.cfg
        H = cfg.history_frames
        hist_pos = self.pos[:, :H] + self.memory_type[1]
        hist = self.hist_in(self.history_features(inputs.history)) + hist_pos
        if history_drop is not None:
            hist = torch.where(history_drop[:, None, None], (self.hist_null + hist_pos).expand_as(hist), hist)
        audio = first = semantic = None
        if cfg.use_audio:
            if inputs.shallow is None or inputs.deep is None or inputs.first is None:
                raise ValueError(
                    "this generator is conditioned on aligner features: first, shallow and deep are required"
                )
            audio_pos = self.pos + self.memory_type[0]
            audio = self.audio_in(torch.cat([inputs.shallow, inputs.deep], dim=-1)) + audio_pos
            first = self.first_in(inputs.first[:, H:])
            if audio_drop is not None:
                audio = torch.where(audio_drop[:, None, None], (self.audio_null + audio_pos).expand_as(audio), audio)
                first = torch.where(audio_drop[:, None, None], torch.zeros_like(first), first)
        if cfg.use_film:
            if inputs.global_semantic is None:
                raise ValueError("this generator uses FiLM: global_semantic is required")
            semantic = _zero_where(audio_drop, self.semantic_in(inputs.global_semantic))
        if cfg.class_input:
            if inputs.class_probs is None:
                raise ValueError("this generator has a class input: class_probs is required")
            emb = _zero_where(audio_drop, self.class_in(inputs.class_probs))
            token = self.class_token(emb)[:, None].expand(-1, cfg.chunk_frames, -1)
            first = token if first is None else first + token
            semantic = emb if semantic is None else semantic + emb
        if cfg.template_input and inputs.template is not None:
            tpl = _zero_where(audio_drop, self.template_in(self.template_features(inputs.template)))
            first = tpl if first is None else first + tpl
        if cfg.beat_input:
            if inputs.beat is None:
                raise ValueError("this generator has a beat input: beat is required")
            beat = _zero_where(audio_drop, self.beat_in(inputs.beat))
            first = beat if first is None else first + beat
        return audio, hist, first, semantic

    @property
    def shared_blocks(self) -> int:
        """How many leading blocks do not see the past motion (rows that differ only in their
        history are identical there)."""
        return min(self.history_blocks, default=len(self.blocks))

    @staticmethod
    def pass_groups(audio_drop: torch.Tensor | None, batch: int) -> tuple[torch.Tensor, torch.Tensor]:
        """(firsts, rows) for a stacked batch of guidance passes of ONE sample whose rows differ only
        in history and audio dropout: rows with the same audio flag form a group."""
        flags = torch.zeros(batch, dtype=torch.long) if audio_drop is None else audio_drop.long()
        values, rows = torch.unique(flags, return_inverse=True)
        firsts = torch.stack([torch.nonzero(rows == g)[0, 0] for g in range(len(values))])
        return firsts, rows

    def encode_embeddings(
        self,
        audio: torch.Tensor | None,
        hist: torch.Tensor,
        first: torch.Tensor | None,
        semantic: torch.Tensor | None,
        groups: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> Conditioning:
        shared = self.shared_blocks if groups is not None else 0
        if groups is not None:
            firsts = groups[0]
            first = None if first is None else first[firsts]
            semantic = None if semantic is None else semantic[firsts]
        kv: list[tuple[torch.Tensor, torch.Tensor] | None] = []
        for i, block in enumerate(self.blocks):
            if not block.has_memory:
                kv.append(None)
                continue
            parts = []
            if audio is not None:
                parts.append(block.cross.project_kv(audio if i >= shared else audio[groups[0]]))
            if i in self.history_blocks:
                parts.append(block.cross.project_kv(hist))
            if len(parts) == 1:
                kv.append(parts[0])
            else:
                kv.append((torch.cat([p[0] for p in parts], dim=2), torch.cat([p[1] for p in parts], dim=2)))
        x_bias = self.pos[:, self.cfg.history_frames :]
        if first is not None:
            x_bias = x_bias + first
        else:  # .shape[0], not len(): a size the ONNX exporter keeps dynamic
            x_bias = x_bias.expand(hist.shape[0] if groups is None else groups[0].shape[0], -1, -1)
        return Conditioning(kv, [self._cross_bias(i) for i in range(len(self.blocks))], x_bias, semantic, groups)

    def encode(
        self,
        inputs: GeneratorInputs,
        history_drop: torch.Tensor | None = None,
        audio_drop: torch.Tensor | None = None,
        groups: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> Conditioning:
        """The per-chunk conditioning; ``groups`` (:meth:`pass_groups`): the rows are guidance passes
        of one sample, and :meth:`velocity` must then be given the same x and tau in every row."""
        return self.encode_embeddings(*self.embed_conditions(inputs, history_drop, audio_drop), groups=groups)

    # ----- velocity (every ODE step) -------------------------------------------------------
    def modulations(self, tau: torch.Tensor, semantic: torch.Tensor | None) -> torch.Tensor:
        """The adaLN modulation vectors (..., P) at flow times ``tau`` (any shape) with the FiLM
        vector ``semantic`` (broadcast against ``tau``'s shape + (d,)), or the flow time's alone."""
        c = self.t_embed(tau.reshape(-1)).reshape(*tau.shape, -1)
        if semantic is not None:
            c = c + semantic
        return self.modulation(c)

    def velocity(self, x: torch.Tensor, tau: torch.Tensor, cond: Conditioning) -> torch.Tensor:
        """v_theta(M_tau, tau, C): ``x`` (B, T, D) normalised, ``tau`` (B,)."""
        d = self.cfg.d_model
        shared = 0
        if cond.groups is not None:  # one row per group through the blocks that do not see the history
            firsts, rows = cond.groups
            shared = self.shared_blocks
            x, tau = x[firsts], tau[firsts]
        h = self.x_in(x) + cond.x_bias
        mods = self.modulations(tau, cond.semantic)
        step = DiTBlock.MODS * d
        for i, block in enumerate(self.blocks):
            if i == shared and cond.groups is not None:
                h, mods = h[rows], mods[rows]
            h = block(h, mods[:, i * step : (i + 1) * step], cond.kv[i], self.self_bias, cond.cross_bias[i])
        if cond.groups is not None and shared == len(self.blocks):
            h, mods = h[rows], mods[rows]
        shift, scale = mods[:, len(self.blocks) * step :].chunk(2, dim=-1)
        return self.out(_modulate(self.final_norm(h), shift, scale))

    def forward(
        self,
        x: torch.Tensor,
        tau: torch.Tensor,
        inputs: GeneratorInputs,
        history_drop: torch.Tensor | None = None,
        audio_drop: torch.Tensor | None = None,
    ) -> torch.Tensor:
        return self.velocity(x, tau, self.encode(inputs, history_drop, audio_drop))
