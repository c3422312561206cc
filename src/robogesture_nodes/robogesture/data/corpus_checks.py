"""Does a corpus (and the tokenizer) fit the model about to be trained on it? Errors that say how to fix it.

Every check raises ValueError naming the corpus and the command that (re)makes it
(:func:`synth_command`): a missing or unfinished corpus, joints other than config/robot.yaml's, a
frame rate or chunk other than the model's, more gesture classes than the aligner has, a corpus
of the wrong kind, or a tokenizer whose geometry is not the aligner's.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from robogesture.data.corpus import Corpus
from robogesture.data.pipeline import CORPUS_KINDS
from robogesture.models.config import AlignerConfig

_SYNTH_HOURS = {"semantic": (10, 1), "beat": (3, 2)}  # docs/DATA.md defaults: hours, seed


def synth_command(source: str, path: Path | str) -> str:
    """The ``robogesture synth`` command that makes the corpus of ``source`` at ``path``."""
    kind = source if source in CORPUS_KINDS else "semantic|beat"
    hours, seed = _SYNTH_HOURS.get(source, (1, 0))
    return f"robogesture synth --corpus {kind} --hours {hours} --out {path} --seed {seed}"


def open_corpus(source: str, path: Path) -> Corpus:
    """The finished corpus at ``path``."""
    if not path.is_dir():
        raise ValueError(f"training corpus {source!r} not found at {path}; make it with: {synth_command(source, path)}")
    if not (path / "meta.json").is_file():
        raise ValueError(
            f"{path} is not a finished corpus (no meta.json: synthesis still running or interrupted); "
            f"wait for it or re-run: {synth_command(source, path)}"
        )
    try:
        return Corpus(path)
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read corpus {path}: {exc}; re-run: {synth_command(source, path)}") from exc


def joint_order(corpus: Corpus, robot_names: Sequence[str], source: str) -> np.ndarray:
    """Indices of the corpus' joints in config/robot.yaml order."""
    names = list(corpus.meta.get("joint_names", []))
    if sorted(names) != sorted(robot_names):
        raise ValueError(
            f"{corpus.root}: its joints do not match config/robot.yaml ({len(names)} vs {len(robot_names)}); "
            f"re-synthesize it: {synth_command(source, corpus.root)}"
        )
    return np.asarray([names.index(n) for n in robot_names], dtype=np.int64)


def check_corpus(corpus: Corpus, source: str, cfg: AlignerConfig) -> None:
    """The corpus' kind, frame rate, chunk and gesture classes fit the aligner ``cfg``."""
    kind = corpus.meta.get("kind")
    if source in CORPUS_KINDS and kind != source:
        raise ValueError(f"source {source!r} points at a {kind!r} corpus ({corpus.root}); check data.options.corpora")
    if corpus.fps != int(round(cfg.fps)) or corpus.chunk != cfg.chunk_frames:
        raise ValueError(
            f"{corpus.root}: {corpus.fps} fps / chunk {corpus.chunk}, the model expects {cfg.fps:g} fps / chunk "
            f"{cfg.chunk_frames}; re-synthesize it: {synth_command(source, corpus.root)}"
        )
    classes = corpus.meta.get("classes", {})
    n_classes = int(classes.get("num_classes", max(len(classes.get("names", [])) - 1, 0)))
    top = max((int(g["class_id"]) for e in corpus.entries for g in e.get("semantic", [])), default=0)
    if max(n_classes, top) > cfg.num_classes:
        raise ValueError(
            f"{corpus.root} has {max(n_classes, top)} gesture classes, the aligner only {cfg.num_classes} "
            "(aligner.num_classes in config/model.yaml)"
        )


def check_tokenizer(tok_cfg: Mapping[str, Any], cfg: AlignerConfig) -> None:
    """The tokenizer's codebooks and frame rate are the aligner's."""
    from robogesture.audio.tokenizer import tokenizer_spec

    try:
        spec = tokenizer_spec(dict(tok_cfg))
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot read the tokenizer ({tok_cfg.get('backend')}): {exc}") from exc
    if (spec.num_codebooks, spec.codebook_size) != (cfg.num_codebooks, cfg.codebook_size) or abs(
        spec.frame_rate - cfg.frame_rate
    ) > 1e-6:
        raise ValueError(
            f"tokenizer {spec.name} ({spec.num_codebooks} x {spec.codebook_size} at {spec.frame_rate:g} Hz) does not "
            f"fit the aligner ({cfg.num_codebooks} x {cfg.codebook_size} at {cfg.frame_rate:g} Hz): load the model "
            "config with its tokenizer (model.yaml tokenizer_config: config/tokenizer.yaml), or retrain the tokenizer "
            "(robogesture train-tokenizer) / switch config/tokenizer.yaml backend"
        )
