"""Training loop for both stages.

Stage 1 trains the aligner alone (lambda_beat * MSE + CE). Stage 2 loads the stage-1 aligner and
trains the generator with it (aligner frozen, or unfrozen at ``aligner_lr_scale`` x the LR).

The loop takes its data as a :class:`DataBundle`: ``train`` and ``val`` are either a callable
``epoch -> iterable of GestureBatch`` (preferred: deterministic per epoch, cheap to resume) or a
plain re-iterable. Everything that makes a run reproducible is in the checkpoint: weights (+ EMA),
optimizer, scheduler, step, epoch position and RNG states, so ``resume=True`` continues a run
exactly where its last checkpoint left it.

Outputs in ``out_dir``: ``checkpoints/step_XXXXXXX/`` (the last ``keep_checkpoints``),
``train_log.csv`` (one row per log interval and per validation), ``train_log.json`` (config,
rows, throughput, status), and at the end ``aligner/`` (+ ``generator/`` for stage 2) in the
shipped layout.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import shutil
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from .batch import GestureBatch
from .checkpoint import export_stages, load_aligner, load_weights, save_aligner, save_gesture_model
from .config import ModelConfig, TrainConfig, to_dict
from .joints import JointSpace
from .losses import topk_accuracy
from .model import GestureModel

log = logging.getLogger(__name__)

DataSource = Callable[[int], Iterable[GestureBatch]] | Iterable[GestureBatch]
TRAINER_STATE = "trainer_state.pt"
EMA_WEIGHTS = "ema.safetensors"
STAGE_COLUMNS = {
    1: ["loss", "beat_mse", "ce", "top1", "top5", "kw_ce"],
    2: ["loss", "vel", "kin", "limit", "ce", "top1", "beat_mse", "kw_ce", "hist_drop_frac"],
}


@dataclass
class DataBundle:
    """What a data adapter (the corpus loader, or the synthetic task) hands to :func:`train`."""

    train: DataSource
    joints: JointSpace
    val: DataSource | None = None
    # per-joint (mean, std) of the training motion and the rest pose; None: computed from ``train``
    normalization: tuple[np.ndarray, np.ndarray, np.ndarray | None] | None = None
    info: dict[str, Any] = field(default_factory=dict)
    templates: Any = None  # models.templates.TemplateBank for template_input generators


@dataclass
class TrainResult:
    out_dir: Path
    step: int
    last_val: dict[str, float]
    samples_per_s: float
    exported: list[Path]


def iterate_source(source: DataSource, epoch: int) -> Iterator[GestureBatch]:
    return iter(source(epoch) if callable(source) else source)


def lr_factor(step: int, cfg: TrainConfig) -> float:
    """Linear warmup, then (``schedule``) cosine decay to ``min_lr_ratio`` at ``max_steps``, or
    warmup-stable-decay: constant until the last ``decay_fraction`` of ``max_steps``, then linear."""
    if cfg.warmup_steps > 0 and step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    if cfg.schedule == "wsd":
        decay_start = max(cfg.max_steps - int(round(cfg.decay_fraction * cfg.max_steps)), cfg.warmup_steps)
        if step < decay_start:
            return 1.0
        progress = min((step - decay_start) / max(cfg.max_steps - decay_start, 1), 1.0)
        return 1.0 - (1.0 - cfg.min_lr_ratio) * progress
    span = max(cfg.max_steps - cfg.warmup_steps, 1)
    progress = min(max(step - cfg.warmup_steps, 0) / span, 1.0)
    return cfg.min_lr_ratio + (1.0 - cfg.min_lr_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


def _decays(name: str, p: torch.Tensor) -> bool:
    return p.dim() >= 2 and not any(k in name for k in ("embed", "pos", "null", "memory_type", "pool_query"))


def _param_groups(named: list[tuple[str, nn.Parameter]], lr: float, wd: float) -> list[dict[str, Any]]:
    decay = [p for n, p in named if _decays(n, p)]
    other = [p for n, p in named if not _decays(n, p)]
    groups = []
    if decay:
        groups.append({"params": decay, "lr": lr, "base_lr": lr, "weight_decay": wd})
    if other:
        groups.append({"params": other, "lr": lr, "base_lr": lr, "weight_decay": 0.0})
    return groups


class EMA:
    """Exponential moving average of a module's floating-point parameters."""

    def __init__(self, module: nn.Module, decay: float) -> None:
        self.decay = decay
        self.shadow = {k: v.detach().clone() for k, v in module.state_dict().items() if v.is_floating_point()}

    @torch.no_grad()
    def update(self, module: nn.Module, decay: float | None = None) -> None:
        """One averaging step (``decay`` None: this EMA's; 0: the average becomes the weights)."""
        weight = 1.0 - (self.decay if decay is None else decay)
        for k, v in module.state_dict().items():
            if k in self.shadow:
                self.shadow[k].lerp_(v.detach(), weight)  # exact for values that do not change

    def swap(self, module: nn.Module) -> None:
        """Exchange the module's weights with the averaged ones (call twice to restore)."""
        state = module.state_dict()
        with torch.no_grad():
            for k, v in self.shadow.items():
                tmp = state[k].detach().clone()
                state[k].copy_(v)
                v.copy_(tmp)


def motion_statistics(
    source: DataSource, history_frames: int, max_batches: int = 200
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-joint mean/std of the motion in the first ``max_batches`` batches; rest pose = mean."""
    total = None
    sq = None
    n = 0
    for i, batch in enumerate(iterate_source(source, 0)):
        if i >= max_batches:
            break
        m = batch.motion.double().reshape(-1, batch.motion.shape[-1])
        total = m.sum(0) if total is None else total + m.sum(0)
        sq = (m * m).sum(0) if sq is None else sq + (m * m).sum(0)
        n += m.shape[0]
    if n == 0:
        raise ValueError("motion_statistics: the training data yielded no batches")
    mean = total / n
    std = (sq / n - mean * mean).clamp_min(0).sqrt()
    return mean.float().numpy(), std.float().numpy(), mean.float().numpy()


class Trainer:
    def __init__(
        self,
        model_cfg: ModelConfig,
        cfg: TrainConfig,
        data: DataBundle,
        out_dir: str | Path,
        progress: bool = True,
    ) -> None:
        self.model_cfg = model_cfg
        self.cfg = cfg
        self.data = data
        self.out_dir = Path(out_dir)
        self.progress = progress
        torch.set_num_threads(cfg.num_threads)
        torch.manual_seed(cfg.seed)
        gen_cfg = model_cfg.generator.with_ablations(cfg.ablations)
        if gen_cfg.template_input and cfg.stage == 1:  # stage 1 trains the aligner alone
            gen_cfg = dataclasses.replace(gen_cfg, template_input=False)
        elif gen_cfg.template_input:
            if data.templates is None:
                raise ValueError("a template_input generator needs the data's template bank (DataBundle.templates)")
            gen_cfg = dataclasses.replace(gen_cfg, template_frames=data.templates.frames)
        self.model = GestureModel(model_cfg.aligner, gen_cfg, data.joints)
        if gen_cfg.template_input:
            self.model.generator.set_templates(data.templates)
        self.rng = torch.Generator().manual_seed(cfg.seed + 1)
        self.step = 0
        self.epoch = 0
        self.batch_in_epoch = 0
        self.rows: list[dict[str, Any]] = []
        self.last_val: dict[str, float] = {}
        self.train_time = 0.0
        self.samples_seen = 0
        self._setup_stage()
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(self.optimizer, lambda s: lr_factor(s, cfg))
        self.ema = EMA(self.trained_module, cfg.ema_decay) if cfg.ema_decay > 0 else None

    # ----- set-up -------------------------------------------------------------------------
    @property
    def trained_module(self) -> nn.Module:
        return self.model.aligner if self.cfg.stage == 1 else self.model

    def _setup_stage(self) -> None:
        cfg, model = self.cfg, self.model
        if cfg.stage == 1:
            groups = _param_groups(list(model.aligner.named_parameters()), cfg.lr, cfg.weight_decay)
        else:
            if cfg.init_aligner:
                loaded = load_aligner(cfg.init_aligner)
                if to_dict(loaded.cfg) != to_dict(model.aligner.cfg):
                    raise ValueError(f"stage-1 aligner at {cfg.init_aligner} has a different config than model.yaml")
                model.aligner.load_state_dict(loaded.state_dict())
            elif model.uses_aligner_in_generator:
                log.warning("[train] warning: stage 2 without init_aligner: the aligner starts from random weights")
            norm = self.data.normalization or motion_statistics(self.data.train, model.generator.cfg.history_frames)
            model.generator.set_normalization(
                *(torch.as_tensor(np.asarray(x)) if x is not None else None for x in norm)
            )
            groups = _param_groups(list(model.generator.named_parameters()), cfg.lr, cfg.weight_decay)
            train_aligner = (
                not cfg.freeze_aligner
                and cfg.aligner_lr_scale > 0
                and (model.uses_aligner_in_generator or cfg.effective_lambda_sem > 0)
            )
            if train_aligner:
                groups += _param_groups(
                    list(model.aligner.named_parameters()), cfg.lr * cfg.aligner_lr_scale, cfg.weight_decay
                )
            else:
                model.aligner.requires_grad_(False)
                cfg = dataclasses.replace(cfg, freeze_aligner=True)
                self.cfg = cfg
        self.optimizer = torch.optim.AdamW(groups, lr=cfg.lr, betas=(0.9, 0.98))

    # ----- checkpoints ----------------------------------------------------------------------
    @property
    def ckpt_root(self) -> Path:
        return self.out_dir / "checkpoints"

    def _meta(self) -> dict[str, Any]:
        meta = {"stage": self.cfg.stage, "step": self.step, "train": to_dict(self.cfg)}
        for key in ("tokenizer", "classes", "command"):  # what the nodes and the model cards read
            if key in self.data.info:
                meta[key] = self.data.info[key]
        return meta

    def save_checkpoint(self) -> Path:
        d = self.ckpt_root / f"step_{self.step:07d}"
        tmp = d.with_name(d.name + ".tmp")
        if tmp.exists():
            shutil.rmtree(tmp)
        if self.cfg.stage == 1:
            save_aligner(tmp, self.model.aligner, self._meta())
        else:
            save_gesture_model(tmp, self.model, meta=self._meta())
        if self.ema is not None:
            from safetensors.torch import save_file

            save_file({k: v.contiguous() for k, v in self.ema.shadow.items()}, str(tmp / EMA_WEIGHTS))
            (tmp / EMA_WEIGHTS).chmod(0o644)
        torch.save(
            {
                "step": self.step,
                "epoch": self.epoch,
                "batch_in_epoch": self.batch_in_epoch,
                "optimizer": self.optimizer.state_dict(),
                "scheduler": self.scheduler.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "loss_rng": self.rng.get_state(),
                "normalization": [
                    self.model.generator.joint_mean.clone(),
                    self.model.generator.joint_std.clone(),
                    self.model.generator.rest_pose.clone(),
                ],
                "train_time": self.train_time,
                "samples_seen": self.samples_seen,
            },
            tmp / TRAINER_STATE,
        )
        if d.exists():
            shutil.rmtree(d)
        tmp.rename(d)
        (self.ckpt_root / "latest").write_text(d.name + "\n")
        for old in sorted(p for p in self.ckpt_root.glob("step_*") if p.is_dir() and not p.name.endswith(".tmp"))[
            : -self.cfg.keep_checkpoints
        ]:
            shutil.rmtree(old)
        return d

    def latest_checkpoint(self) -> Path | None:
        pointer = self.ckpt_root / "latest"
        if pointer.is_file():
            d = self.ckpt_root / pointer.read_text().strip()
            if (d / TRAINER_STATE).is_file():
                return d
        found = sorted(p for p in self.ckpt_root.glob("step_*") if (p / TRAINER_STATE).is_file())
        return found[-1] if found else None

    def load_checkpoint(self, d: Path) -> None:
        load_weights(d, self.trained_module)
        state = torch.load(d / TRAINER_STATE, weights_only=True)
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        torch.set_rng_state(state["torch_rng"])
        self.rng.set_state(state["loss_rng"])
        mean, std, rest = state["normalization"]
        with torch.no_grad():
            self.model.generator.joint_mean.copy_(mean)
            self.model.generator.joint_std.copy_(std)
            self.model.generator.rest_pose.copy_(rest)
        self.step, self.epoch, self.batch_in_epoch = state["step"], state["epoch"], state["batch_in_epoch"]
        self.train_time, self.samples_seen = state["train_time"], state["samples_seen"]
        if self.ema is not None:
            from safetensors.torch import load_file

            if (d / EMA_WEIGHTS).is_file():
                self.ema.shadow = load_file(str(d / EMA_WEIGHTS))
            else:  # EMA turned on for a run that had none: average from the loaded weights, not the init
                self.ema = EMA(self.trained_module, self.cfg.ema_decay)
                log.info(f"[train] {d} has no EMA weights: the EMA starts from its weights at step {self.step}")
        self._load_rows(self.step)

    # ----- logs -------------------------------------------------------------------------------
    @property
    def columns(self) -> list[str]:
        return ["kind", "step", "epoch", "lr", *STAGE_COLUMNS[self.cfg.stage], "samples_per_s", "elapsed_s"]

    def _load_rows(self, upto_step: int) -> None:
        path = self.out_dir / "train_log.csv"
        self.rows = []
        if path.is_file():
            with open(path, newline="") as f:
                for row in csv.DictReader(f):
                    if int(row["step"]) <= upto_step:
                        self.rows.append(row)
        self._rewrite_csv()

    def _rewrite_csv(self) -> None:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        with open(self.out_dir / "train_log.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore", restval="")
            w.writeheader()
            w.writerows(self.rows)

    def _append_row(self, row: dict[str, Any]) -> None:
        self.rows.append(row)
        path = self.out_dir / "train_log.csv"
        with open(path, "a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore", restval="").writerow(row)

    def _write_json(self, status: str) -> None:
        summary = {
            "status": status,
            "stage": self.cfg.stage,
            "step": self.step,
            "max_steps": self.cfg.max_steps,
            "samples_per_s": self.samples_per_s,
            "train_time_s": self.train_time,
            "params": {"aligner": _count(self.model.aligner), "generator": _count(self.model.generator)},
            "last_val": self.last_val,
            "train_config": to_dict(self.cfg),
            "model_config": to_dict(self.model_cfg),
            "joints": list(self.data.joints.names),
            "data": self.data.info,
            "rows": self.rows,
        }
        (self.out_dir / "train_log.json").write_text(json.dumps(summary, indent=1, default=_json_default) + "\n")

    @property
    def samples_per_s(self) -> float:
        return self.samples_seen / self.train_time if self.train_time > 0 else 0.0

    # ----- steps ------------------------------------------------------------------------------
    def _loss(self, batch: GestureBatch, rng: torch.Generator) -> tuple[torch.Tensor, dict[str, float]]:
        if self.cfg.stage == 1:
            return self.model.stage1_loss(batch, self.cfg)
        return self.model.stage2_loss(batch, self.cfg, rng)

    def _set_train_mode(self) -> None:
        self.model.train()
        if self.cfg.stage == 2 and self.cfg.freeze_aligner:
            self.model.aligner.eval()

    def train_step(self, batch: GestureBatch) -> dict[str, float] | None:
        batch.validate(self.model.aligner.cfg, self.model.generator.cfg.num_joints)
        self._set_train_mode()
        t0 = time.perf_counter()
        loss, metrics = self._loss(batch, self.rng)
        if not torch.isfinite(loss):
            self.optimizer.zero_grad(set_to_none=True)
            return None
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        params = [p for g in self.optimizer.param_groups for p in g["params"]]
        if self.cfg.grad_clip > 0:
            metrics["grad_norm"] = float(torch.nn.utils.clip_grad_norm_(params, self.cfg.grad_clip))
        self.optimizer.step()
        self.scheduler.step()
        if self.ema is not None:  # self.step is this step's number - 1
            self.ema.update(self.trained_module, 0.0 if self.step + 1 <= self.cfg.ema_start else None)
        self.train_time += time.perf_counter() - t0
        self.samples_seen += batch.size
        return metrics

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        if self.data.val is None or self.cfg.val_batches == 0:
            return {}
        if self.ema is not None:
            self.ema.swap(self.trained_module)
        self.model.eval()
        rng = torch.Generator().manual_seed(12345)  # the same noise/tau at every validation
        sums: dict[str, float] = {}
        weight = 0
        logits_all, labels_all = [], []
        try:
            for i, batch in enumerate(iterate_source(self.data.val, 0)):
                if i >= self.cfg.val_batches:
                    break
                _, metrics = self._loss(batch, rng)
                for k, v in metrics.items():
                    sums[k] = sums.get(k, 0.0) + v * batch.size
                weight += batch.size
                if self.cfg.stage == 1:
                    logits_all.append(self.model.aligner(batch.codes, batch.code_pad).logits)
                    labels_all.append(batch.label)
        finally:
            if self.ema is not None:
                self.ema.swap(self.trained_module)
        out = {k: v / max(weight, 1) for k, v in sums.items()}
        if logits_all:
            logits, labels = torch.cat(logits_all), torch.cat(labels_all)
            out["top1"] = topk_accuracy(logits, labels, 1)
            out["top5"] = topk_accuracy(logits, labels, 5)
        return out

    def run(self, resume: bool = False) -> TrainResult:
        cfg = self.cfg
        self.out_dir.mkdir(parents=True, exist_ok=True)
        if resume:
            d = self.latest_checkpoint()
            if d is None:
                log.info(f"[train] --resume: no checkpoint in {self.ckpt_root}; starting from scratch")
            else:
                self.load_checkpoint(d)
                log.info(f"[train] resumed from {d} (step {self.step})")
        if not resume or not self.rows:
            self._load_rows(self.step if resume else -1)
        from tqdm import tqdm

        bar = tqdm(
            total=cfg.max_steps,
            initial=self.step,
            disable=not self.progress,
            desc=f"stage {cfg.stage}",
            dynamic_ncols=True,
        )
        skipped_nonfinite = 0
        acc: dict[str, list[float]] = {}
        window_samples, window_time = 0, 0.0
        try:
            while self.step < cfg.max_steps:
                seen_any = False
                for i, batch in enumerate(iterate_source(self.data.train, self.epoch)):
                    if i < self.batch_in_epoch:
                        continue  # resuming inside an epoch
                    seen_any = True
                    t_before = self.train_time
                    metrics = self.train_step(batch)
                    self.batch_in_epoch = i + 1
                    if metrics is None:
                        skipped_nonfinite += 1
                        if skipped_nonfinite > 20:
                            raise RuntimeError("training diverged: more than 20 non-finite losses")
                        continue
                    skipped_nonfinite = 0
                    self.step += 1
                    window_samples += batch.size
                    window_time += self.train_time - t_before
                    for k, v in metrics.items():
                        acc.setdefault(k, []).append(v)
                    bar.update(1)
                    if self.step % cfg.log_every == 0 or self.step == cfg.max_steps:
                        row = {
                            "kind": "train",
                            "step": self.step,
                            "epoch": self.epoch,
                            "lr": self.optimizer.param_groups[0]["lr"],
                            **{k: float(np.mean(v)) for k, v in acc.items()},
                            "samples_per_s": window_samples / window_time if window_time > 0 else 0.0,
                            "elapsed_s": self.train_time,
                        }
                        self._append_row(row)
                        bar.set_postfix(loss=f"{row['loss']:.4f}")
                        acc, window_samples, window_time = {}, 0, 0.0
                        self._write_json("running")
                    if self.step % cfg.val_every == 0 or self.step == cfg.max_steps:
                        self.last_val = self.validate()
                        if self.last_val:
                            self._append_row(
                                {
                                    "kind": "val",
                                    "step": self.step,
                                    "epoch": self.epoch,
                                    "lr": self.optimizer.param_groups[0]["lr"],
                                    **self.last_val,
                                }
                            )
                            self._write_json("running")
                            self._keep_best()
                    if self.step % cfg.ckpt_every == 0 or self.step == cfg.max_steps:
                        self.save_checkpoint()
                    if self.step >= cfg.max_steps:
                        break
                else:
                    if not seen_any and self.batch_in_epoch == 0:
                        raise ValueError("the training data yielded no batches")
                    self.epoch += 1
                    self.batch_in_epoch = 0
        finally:
            bar.close()
        exported = self.export()
        self._write_json("done")
        return TrainResult(self.out_dir, self.step, self.last_val, self.samples_per_s, exported)

    def _keep_best(self) -> None:
        """Export to OUT/best/ when the validation's ``best_metric`` is the best so far (val rows of
        earlier sessions included, so a resumed run keeps comparing against them)."""
        spec = self.cfg.best_metric
        if not spec:
            return
        higher = spec.startswith("max:")
        key = spec.removeprefix("max:")
        if key not in self.last_val:
            raise ValueError(f"train.best_metric {spec!r}: validation has no {key!r} (it has {sorted(self.last_val)})")
        seen = [float(r[key]) for r in self.rows if r.get("kind") == "val" and r.get(key) not in (None, "")]
        now = float(self.last_val[key])
        if now != (max(seen) if higher else min(seen)):
            return
        best = self.out_dir / "best"
        self.export(best)
        (best / "best.json").write_text(json.dumps({"step": self.step, "metric": spec, "value": now}, indent=1) + "\n")
        log.info(f"[train] step {self.step}: best val {key} so far ({now:.4f}) -> {best}")

    def export(self, out_dir: Path | None = None) -> list[Path]:
        """Write the trained networks in the shipped layout (EMA weights when EMA is on)."""
        out_dir = self.out_dir if out_dir is None else out_dir
        if self.ema is not None:
            self.ema.swap(self.trained_module)
        try:
            meta = self._meta()
            if self.cfg.stage == 1:
                return [save_aligner(out_dir / "aligner", self.model.aligner, meta)]
            inference = self.model_cfg.inference
            if self.cfg.ablations.no_history_mask:
                inference = dataclasses.replace(inference, guidance="none")  # the null history was never trained
            elif inference.guidance == "history_audio" and (self.cfg.p_audio_drop == 0 or self.cfg.ablations.only_dit):
                inference = dataclasses.replace(inference, guidance="history")  # the null audio was never trained
            return list(export_stages(self.model, out_dir, inference, meta))
        finally:
            if self.ema is not None:
                self.ema.swap(self.trained_module)


def _count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o)}")


def train(
    model_cfg: ModelConfig,
    cfg: TrainConfig,
    data: DataBundle,
    out_dir: str | Path,
    resume: bool = False,
    progress: bool = True,
) -> TrainResult:
    """Run (or resume) one training stage; see the module docstring for the outputs."""
    return Trainer(model_cfg, cfg, data, out_dir, progress).run(resume)


__all__ = ["DataBundle", "Trainer", "TrainResult", "iterate_source", "lr_factor", "motion_statistics", "train"]
