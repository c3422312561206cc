"""Training batches from the synthesized corpora: the adapter ``data.loader`` names in config/train_stage*.yaml.

    bundle = gesture_data(options, model_cfg, train_cfg)     # -> models.train.DataBundle

For each source of ``train.sources`` with a positive weight (stage 1 ``semantic``; stage 2
``semantic`` + ``beat`` upsampled 3x) the adapter opens its corpus and checks that it fits the model
(:mod:`~robogesture.data.corpus_checks`), loads the whole-utterance codes and beat targets from
their cache (:mod:`~robogesture.data.target_cache`), and makes the training windows of the split
(:mod:`~robogesture.data.windows`, which says what a window holds); the sources are mixed by
:class:`~robogesture.models.data_sources.SourceMixture`, and the motion normalization is computed
over the training windows (:mod:`~robogesture.data.normalization`). Validation: the ``split_val``
windows of every source that has any, in one fixed order (a permutation drawn once from the seed,
so the first ``val_batches`` batches are a spread sample), every window once. The options
(``data.options``) are in :mod:`~robogesture.data.training_options`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np

from robogesture import paths
from robogesture.data.corpus_checks import check_corpus, check_tokenizer, joint_order, open_corpus, synth_command
from robogesture.data.normalization import motion_normalization
from robogesture.data.target_cache import load_targets
from robogesture.data.training_options import beat_settings, cache_dir, corpus_path, training_options
from robogesture.data.windows import WindowSource
from robogesture.models.config import ModelConfig, TrainConfig
from robogesture.models.data_sources import SourceMixture
from robogesture.models.joints import JointSpace
from robogesture.models.templates import build_template_bank
from robogesture.models.train import DataBundle

log = logging.getLogger(__name__)


def _tokenizer_config(model_cfg: ModelConfig) -> dict[str, Any]:
    """The backend selector the model's codes come from (config/tokenizer.yaml or the model's own)."""
    from robogesture.audio.tokenizer import load_config

    path = paths.resolve(model_cfg.tokenizer_config) if model_cfg.tokenizer_config else None
    if path is not None and path.suffix == ".json":
        raise ValueError(
            f"model tokenizer_config {path} is a model config.json: the corpus adapter needs the backend "
            "selector (config/tokenizer.yaml)"
        )
    return load_config(path)


def _tokenizer_name(tok_cfg: Mapping[str, Any]) -> str:
    from robogesture.audio.tokenizer import tokenizer_spec

    return tokenizer_spec(dict(tok_cfg)).name


def gesture_data(options: Mapping[str, Any] | None, model_cfg: ModelConfig, train_cfg: TrainConfig) -> DataBundle:
    """The corpus adapter: ``DataBundle(train, joints, val, normalization, info)`` for ``train_cfg``'s sources."""
    from robogesture.robot import RobotConfig

    opts = training_options(options)
    cfg = model_cfg.aligner
    robot = RobotConfig.load()
    joints = JointSpace.from_robot(robot)
    if joints.dim != model_cfg.generator.num_joints:
        raise ValueError(f"config/robot.yaml has {joints.dim} joints, the generator {model_cfg.generator.num_joints}")
    tok_cfg = _tokenizer_config(model_cfg)
    check_tokenizer(tok_cfg, cfg)
    cache = cache_dir(opts)
    beat_cfg = beat_settings(opts)
    names = [n for n, w in train_cfg.sources.items() if w > 0]
    weights = {n: train_cfg.sources[n] for n in names}
    split_train, split_val = opts["split_train"], opts["split_val"]
    train_sources: dict[str, WindowSource] = {}
    val_sources: dict[str, WindowSource] = {}
    info: dict[str, Any] = {
        "kind": "corpus",
        "sources": {},
        "beat_norm": {"per_utterance": True, **beat_cfg},
        "tokenizer": {"name": _tokenizer_name(tok_cfg), "config": dict(tok_cfg)},
    }
    loaded: list = []
    templates = None
    if train_cfg.stage == 2 and model_cfg.generator.with_ablations(train_cfg.ablations).template_input:
        templates = build_template_bank(cfg.num_outputs, robot)
        info["templates"] = {"classes": templates.num_classes, "frames": templates.frames}
        log.info(
            f"[data] gesture templates: {templates.num_classes - 1} classes x 2 variants, "
            f"up to {templates.frames - 1} frames"
        )

    def tokenizer():  # loaded once, and only when some cache must be (re)built
        if not loaded:
            from robogesture.audio.tokenizer import make_tokenizer

            loaded.append(make_tokenizer(dict(tok_cfg)))
        return loaded[0]

    for index, name in enumerate(names):
        path = corpus_path(opts, name)
        corpus = open_corpus(name, path)
        check_corpus(corpus, name, cfg)
        order = joint_order(corpus, robot.joint_names, name)
        targets, cache_path, status = load_targets(corpus, tok_cfg, cache, beat_cfg, bool(opts["progress"]), tokenizer)
        common = dict(
            cfg=cfg,
            joint_order=order,
            batch_size=train_cfg.batch_size,
            seed=train_cfg.seed,
            source_index=index,
            source_names=names,
            templates=templates,
        )
        src = WindowSource(name, corpus, targets, split_train, **common)
        if src.num_windows == 0:
            raise ValueError(
                f"corpus {path} has no {split_train!r} utterances (splits: "
                f"{sorted({e['split'] for e in corpus.entries})}); synthesize more: {synth_command(name, path)}"
            )
        train_sources[name] = src
        entry: dict[str, Any] = {
            "corpus": str(path),
            "cache": str(cache_path),
            "cache_status": status,
            "train": {
                "utterances": len(src.entries),
                "windows": src.num_windows,
                "batches": len(src),
                "hours": round(src.seconds / 3600, 4),
            },
        }
        if split_val:
            v = WindowSource(name, corpus, targets, split_val, fixed_order=True, **common)
            if v.num_windows:
                val_sources[name] = v
                entry["val"] = {"utterances": len(v.entries), "windows": v.num_windows, "batches": len(v)}
            else:
                log.warning(
                    f"[data] {name}: no {split_val!r} utterances in {path}; validating on the other sources only"
                )
        info["sources"][name] = entry
        if "classes" not in info and corpus.meta.get("classes"):
            info["classes"] = corpus.meta["classes"]  # exported with the model: the aligner node's labels
        log.info(
            f"[data] {name}: {path} ({status} codes: {cache_path.name}); {split_train} {len(src.entries)} utt / "
            f"{src.num_windows} windows / {len(src)} batches"
            + (f"; {split_val} {val_sources[name].num_windows} windows" if name in val_sources else "")
        )
    if split_val and not val_sources:
        raise ValueError(
            f"no {split_val!r} windows in any training corpus ({', '.join(names)}): synthesize a larger corpus "
            f"({synth_command(names[0], info['sources'][names[0]]['corpus'])}) or set data.options.split_val: null"
        )
    train = SourceMixture(train_sources, weights, seed=train_cfg.seed)
    val = SourceMixture(val_sources, {n: 1.0 for n in val_sources}, seed=train_cfg.seed) if val_sources else None
    normalization = motion_normalization(train_sources, weights, float(opts["std_floor"]), np.asarray(robot.rest))
    info["mixture_batches"] = train.counts()
    info["train_windows"] = sum(s.num_windows for s in train_sources.values())
    return DataBundle(train, joints, val, normalization, info, templates)
