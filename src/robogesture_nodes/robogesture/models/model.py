"""The aligner and the generator together: the two training objectives and the eclipse diagnostic."""

from __future__ import annotations

import math

import torch
from torch import nn

from . import flow, losses
from .aligner import Aligner, AlignerOutput
from .batch import GestureBatch
from .config import AlignerConfig, GeneratorConfig, LossConfig, TrainConfig
from .dit import Generator, GeneratorInputs
from .joints import JointSpace


def code_span_mask(
    shape: tuple[int, int],
    p: float,
    max_span: int,
    code_pad: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """(B, L) bool: ``code_pad`` (or all False) plus spans of 1..``max_span`` frames starting at random
    frames, as many per window as cover about ``p`` of its frames (spans may overlap)."""
    B, L = int(shape[0]), int(shape[1])
    mask = torch.zeros(B, L, dtype=torch.bool) if code_pad is None else code_pad.clone()
    n_spans = int(round(p * L / ((1 + max_span) / 2)))
    if n_spans <= 0:
        return mask
    starts = torch.randint(0, L, (B, n_spans), generator=generator)
    lengths = torch.randint(1, max_span + 1, (B, n_spans), generator=generator)
    frames = torch.arange(L)
    hit = (frames >= starts[..., None]) & (frames < (starts + lengths)[..., None])  # (B, n_spans, L)
    return mask | hit.any(dim=1).to(mask.device)


def _f(t: torch.Tensor) -> float:
    return float(t.detach())


def topk_probs(logits: torch.Tensor, k: int) -> torch.Tensor:
    """Softmax probabilities with all but the ``k`` largest set to 0: the class input a generator
    gets from a /gesture/features message (which carries the top-k ids and probabilities)."""
    probs = torch.softmax(logits.detach().float(), dim=-1)
    k = min(int(k), probs.shape[-1])
    top = probs.topk(k, dim=-1)
    return torch.zeros_like(probs).scatter(-1, top.indices, top.values)


def generator_inputs(
    features: AlignerOutput | None,
    history_norm: torch.Tensor,
    class_probs: torch.Tensor | None = None,
    template: torch.Tensor | None = None,
) -> GeneratorInputs:
    if features is None:
        return GeneratorInputs(history_norm, class_probs=class_probs, template=template)
    return GeneratorInputs(
        history_norm,
        features.first,
        features.shallow,
        features.deep,
        features.global_semantic,
        class_probs,
        template,
        features.beat.detach(),
    )


class GestureModel(nn.Module):
    """Aligner + generator. ``generator_cfg`` must already carry the ablations (``with_ablations``)."""

    def __init__(self, aligner_cfg: AlignerConfig, generator_cfg: GeneratorConfig, joints: JointSpace) -> None:
        super().__init__()
        if joints.dim != generator_cfg.num_joints:
            raise ValueError(f"joint space has {joints.dim} joints, generator expects {generator_cfg.num_joints}")
        if generator_cfg.audio_dim != aligner_cfg.d_model or generator_cfg.semantic_dim != aligner_cfg.semantic_dim:
            raise ValueError("generator audio_dim/semantic_dim must match the aligner's d_model/semantic_dim")
        if (generator_cfg.chunk_frames, generator_cfg.history_frames) != (
            aligner_cfg.chunk_frames,
            aligner_cfg.history_frames,
        ):
            raise ValueError("generator and aligner disagree on chunk/history frames")
        self.aligner = Aligner(aligner_cfg)
        self.generator = Generator(generator_cfg)
        if generator_cfg.limit_margin > 0:  # the bounded coordinate bends at the robot's limits
            self.generator.set_limits(joints.lower, joints.upper)
        self.joints = joints
        self.register_buffer("hand_mask", torch.tensor(joints.hand, dtype=torch.bool), persistent=False)
        self.register_buffer("coupled_mask", torch.tensor(joints.coupled, dtype=torch.bool), persistent=False)

    @property
    def uses_aligner_in_generator(self) -> bool:
        return self.generator.cfg.use_audio or self.generator.cfg.use_film or self.generator.cfg.class_input

    CLASS_TOPK = 5  # the top-k a /gesture/features message carries (InferenceConfig.topk)

    def class_input(
        self, out: AlignerOutput | None, labels: torch.Tensor, p_teacher: float, rng: torch.Generator | None
    ) -> torch.Tensor | None:
        """The generator's class input: the aligner's top-k probabilities, or (with probability
        ``p_teacher`` per sample) the one-hot ground-truth chunk class."""
        if not self.generator.cfg.class_input:
            return None
        C = self.generator.cfg.num_class_outputs
        onehot = torch.nn.functional.one_hot(labels.long().clamp(0, C - 1), C).float()
        if out is None or p_teacher >= 1.0:
            return onehot
        probs = topk_probs(out.logits, self.CLASS_TOPK)
        if p_teacher <= 0.0:
            return probs
        teach = torch.rand(labels.shape[0], generator=rng) < p_teacher
        return torch.where(teach[:, None], onehot, probs)

    def template_input(self, batch: GestureBatch, p_drop: float, rng: torch.Generator | None) -> torch.Tensor | None:
        """The batch's template track, with the template removed from a share ``p_drop`` of the
        samples (the generator must still move without one: the aligner may miss the class)."""
        if not self.generator.cfg.template_input or batch.template is None:
            return None
        if p_drop <= 0:
            return batch.template
        drop = torch.rand(batch.size, generator=rng) < p_drop
        track = batch.template.clone()
        track[..., 0] = torch.where(drop[:, None], torch.zeros_like(track[..., 0]), track[..., 0])
        return track

    def spatial_weights(self, lc: LossConfig) -> torch.Tensor:
        """W_s (D,): hand_weight on hand joints, times coupled_weight on joints that follow a driver."""
        w = losses.spatial_weights(self.hand_mask, lc.hand_weight)
        return torch.where(self.coupled_mask, w * float(lc.coupled_weight), w)

    # ----- stage 1 -----------------------------------------------------------------------
    def stage1_loss(self, batch: GestureBatch, cfg: TrainConfig) -> tuple[torch.Tensor, dict[str, float]]:
        code_pad = batch.code_pad
        if self.training and cfg.code_mask_p > 0:
            code_pad = code_span_mask(batch.codes.shape[:2], cfg.code_mask_p, cfg.code_mask_span, code_pad)
        out = self.aligner(batch.codes, code_pad)
        l_beat = losses.beat_loss(out.beat, batch.beat)
        l_cls = losses.semantic_loss(out.logits, batch.label)
        w_cls = 0.0 if cfg.ablations.no_semantic_cls else cfg.losses.lambda_cls
        loss = cfg.losses.lambda_beat * l_beat + w_cls * l_cls
        metrics = {
            "beat_mse": _f(l_beat),
            "ce": _f(l_cls),
            "top1": losses.topk_accuracy(out.logits, batch.label, 1),
            "top5": losses.topk_accuracy(out.logits, batch.label, 5),
        }
        loss = loss + self._keyword_term(out, batch, cfg, metrics)
        return loss, {"loss": _f(loss), **metrics}

    def _keyword_term(self, out: AlignerOutput, batch: GestureBatch, cfg: TrainConfig, metrics: dict) -> torch.Tensor:
        """lambda_keyword x the auxiliary keyword-spotting CE (0 without keyword targets)."""
        lam = 0.0 if cfg.ablations.no_semantic_cls else cfg.losses.lambda_keyword
        if lam <= 0 or batch.keyword is None:
            return out.logits.new_zeros(())
        l_kw = losses.keyword_loss(self.aligner.keyword_logits(out), self.aligner.token_targets(batch.keyword))
        metrics["kw_ce"] = _f(l_kw)
        return lam * l_kw

    # ----- stage 2 -----------------------------------------------------------------------
    def _aligner_for_stage2(self, batch: GestureBatch, cfg: TrainConfig) -> AlignerOutput | None:
        need_features = self.uses_aligner_in_generator
        need_heads = cfg.effective_lambda_sem > 0 or cfg.losses.stage2_lambda_beat > 0
        if not (need_features or need_heads):
            return None
        if cfg.freeze_aligner:
            with torch.no_grad():
                return self.aligner(batch.codes, batch.code_pad)
        return self.aligner(batch.codes, batch.code_pad)

    def stage2_loss(
        self, batch: GestureBatch, cfg: TrainConfig, rng: torch.Generator | None = None
    ) -> tuple[torch.Tensor, dict[str, float]]:
        gen = self.generator
        H = gen.cfg.history_frames
        B = batch.size
        lc: LossConfig = cfg.losses
        out = self._aligner_for_stage2(batch, cfg)
        m_hist = gen.normalize(batch.motion[:, :H].float())
        m1 = gen.normalize(batch.motion[:, H:].float())
        if cfg.history_noise > 0:
            m_hist = self.noisy_history(m_hist, cfg.history_noise, rng)
        m0 = torch.randn(m1.shape, generator=rng)
        tau = flow.sample_tau(B, rng, lc.tau_sampling)
        m_tau = flow.interpolate(m0, m1, tau)
        hist_drop = torch.rand(B, generator=rng) < cfg.effective_p_history_drop
        if batch.history_valid is not None:
            hist_drop = hist_drop | ~batch.history_valid
        audio_drop = torch.rand(B, generator=rng) < cfg.p_audio_drop if cfg.p_audio_drop > 0 else None
        features = out if self.uses_aligner_in_generator else None
        classes = self.class_input(out, batch.label, cfg.p_class_teacher, rng)
        template = self.template_input(batch, cfg.p_template_drop, rng)
        v = gen(m_tau, tau, generator_inputs(features, m_hist, classes, template), hist_drop, audio_drop)
        w_t = losses.temporal_weights(batch.semantic_mask, lc.semantic_frame_weight)
        w_s = self.spatial_weights(lc)
        l_vel = losses.velocity_loss(v, flow.velocity_target(m0, m1), w_t, w_s)
        loss = l_vel
        metrics = {"vel": _f(l_vel)}
        m1_hat = flow.predicted_clean(m_tau, tau, v)
        lam_kin = cfg.effective_lambda_kin
        if lam_kin > 0:
            l_kin = losses.kinetic_loss(m1_hat, m1, w_t, w_s, tau, lc.kin_tau_min)
            loss = loss + lam_kin * l_kin
            metrics["kin"] = _f(l_kin)
        if lc.lambda_limit > 0:
            lower, upper = (gen.normalize(torch.tensor(b)) for b in (self.joints.lower, self.joints.upper))
            l_lim = losses.limit_loss(m1_hat, lower, upper, w_s, tau, lc.limit_tau_min)
            loss = loss + lc.lambda_limit * l_lim
            metrics["limit"] = _f(l_lim)
        if out is not None:
            lam_sem = cfg.effective_lambda_sem
            l_ce = losses.semantic_loss(out.logits, batch.label)
            metrics["ce"] = _f(l_ce)
            metrics["top1"] = losses.topk_accuracy(out.logits, batch.label, 1)
            if lam_sem > 0:
                loss = loss + lam_sem * l_ce
                loss = loss + self._keyword_term(out, batch, cfg, metrics)
            if lc.stage2_lambda_beat > 0:
                l_beat = losses.beat_loss(out.beat, batch.beat)
                loss = loss + lc.stage2_lambda_beat * l_beat
                metrics["beat_mse"] = _f(l_beat)
        metrics["loss"] = _f(loss)
        metrics["hist_drop_frac"] = float(hist_drop.float().mean())
        return loss, metrics

    def noisy_history(self, m_hist: torch.Tensor, std: float, rng: torch.Generator | None) -> torch.Tensor:
        """History augmentation: a per-sample offset of ``std`` per joint, and per-frame noise of
        ``std / HISTORY_VELOCITY_SCALE``, so the frames and their scaled changes (the history
        features) both carry noise of about ``std``."""
        B, H, D = m_hist.shape
        offset = torch.randn((B, 1, D), generator=rng) * std
        jitter = torch.randn((B, H, D), generator=rng) * (std / self.generator.HISTORY_VELOCITY_SCALE)
        return m_hist + offset + jitter

    # ----- modality-eclipse diagnostic ---------------------------------------------------
    def conditioning_grad_norms(
        self, batch: GestureBatch, cfg: LossConfig | None = None, seed: int = 0
    ) -> dict[str, float]:
        """G_hist = |dL/dE_hist| and G_audio = |dL/dE_audio| for the velocity loss L.

        E_hist / E_audio are the generator's history and audio token embeddings (the cross-attention
        memory before the K/V projections). Per-sample L2 norms of the gradient, averaged over the
        batch; L is summed over samples so the figures do not depend on the batch size. Noise and
        flow times come from ``seed``; no history masking. For an ``only_dit`` generator G_audio and
        the ratio are NaN (it has no audio input).
        """
        cfg = cfg or LossConfig()
        gen = self.generator
        H = gen.cfg.history_frames
        was_training = self.training
        self.eval()
        try:
            rng = torch.Generator().manual_seed(seed)
            with torch.no_grad():
                out = self.aligner(batch.codes, batch.code_pad) if self.uses_aligner_in_generator else None
                m_hist = gen.normalize(batch.motion[:, :H].float())
                m1 = gen.normalize(batch.motion[:, H:].float())
            m0 = torch.randn(m1.shape, generator=rng)
            tau = flow.sample_tau(batch.size, rng, cfg.tau_sampling)
            m_tau = flow.interpolate(m0, m1, tau)
            with torch.enable_grad():
                classes = self.class_input(out, batch.label, 0.0, None)
                template = self.template_input(batch, 0.0, None)
                audio, hist, first, semantic = gen.embed_conditions(generator_inputs(out, m_hist, classes, template))
                hist = hist.detach().requires_grad_(True)
                leaves = [hist]
                if audio is not None:
                    audio = audio.detach().requires_grad_(True)
                    leaves.append(audio)
                first = None if first is None else first.detach()
                semantic = None if semantic is None else semantic.detach()
                v = gen.velocity(m_tau, tau, gen.encode_embeddings(audio, hist, first, semantic))
                w_t = losses.temporal_weights(batch.semantic_mask, cfg.semantic_frame_weight)
                w_s = self.spatial_weights(cfg)
                err = (v - flow.velocity_target(m0, m1)).square() * w_t[:, :, None] * w_s
                loss = err.mean(dim=(1, 2)).sum()
                grads = torch.autograd.grad(loss, leaves)
        finally:
            self.train(was_training)
        g_hist = float(grads[0].flatten(1).norm(dim=1).mean())
        g_audio = float(grads[1].flatten(1).norm(dim=1).mean()) if audio is not None else math.nan
        ratio = g_hist / g_audio if audio is not None and g_audio > 0 else math.nan
        return {"G_hist": g_hist, "G_audio": g_audio, "ratio": ratio}
