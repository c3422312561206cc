"""Whole-utterance codes and beat targets of a corpus, computed once and cached on disk.

Every utterance is tokenized WHOLE, once, with the configured backend (config/tokenizer.yaml;
resampled to its rate first and the last partial frame zero-padded, as the streaming tokenizer's
``flush`` does), and gets its beat target (:mod:`robogesture.data.beat_target`). Both are kept in
``<cache_dir>/<kind>_<key>.safetensors``: the file name is a hash of the corpus path, the tokenizer
(:func:`~robogesture.audio.tokenizer.fingerprint.tokenizer_fingerprint`: backend, config, weights)
and the beat settings, and the file remembers a hash of the corpus' ``index.jsonl`` + ``meta.json``,
so a re-synthesized corpus is recomputed. A build saves its progress every :data:`PARTIAL_EVERY`
utterances (``<name>.partial.npz``); an interrupted build resumes from there.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robogesture.audio.tokenizer.fingerprint import tokenizer_fingerprint
from robogesture.data.beat_target import beat_target
from robogesture.data.corpus import Corpus

CACHE_VERSION = 1
PARTIAL_EVERY = 250  # utterances between two saves of a cache being built (an interrupted build resumes)
log = logging.getLogger(__name__)


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@dataclass
class UtteranceTargets:
    """Whole-utterance codes and beat targets of every utterance of a corpus (index order)."""

    ids: list[str]
    codes: np.ndarray  # (total code frames, K) int16/int32
    code_offsets: np.ndarray  # (U + 1,) int64
    beat: np.ndarray  # (total motion frames, 2) float32
    frame_offsets: np.ndarray  # (U + 1,) int64

    def utterance_codes(self, i: int) -> np.ndarray:
        return self.codes[self.code_offsets[i] : self.code_offsets[i + 1]]

    def utterance_beat(self, i: int) -> np.ndarray:
        return self.beat[self.frame_offsets[i] : self.frame_offsets[i + 1]]


def corpus_stamp(corpus: Corpus) -> str:
    """Hash of the corpus' index and meta: changes whenever the corpus is (re)written."""
    return _sha((corpus.root / "index.jsonl").read_bytes() + b"\0" + (corpus.root / "meta.json").read_bytes())


def _read_partial(path: Path, key: str) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The per-utterance codes and beat targets an interrupted build saved (none if stale or unreadable)."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return [], []
            n, c_off, f_off = int(z["count"]), z["code_offsets"], z["frame_offsets"]
            codes, beat = z["codes"], z["beat"]
            return (
                [codes[c_off[i] : c_off[i + 1]] for i in range(n)],
                [beat[f_off[i] : f_off[i + 1]] for i in range(n)],
            )
    except (OSError, KeyError, ValueError):
        return [], []


def _write_partial(path: Path, key: str, codes: list[np.ndarray], beats: list[np.ndarray]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp.npz")
    np.savez(
        tmp,
        key=np.asarray(key),
        count=np.asarray(len(codes)),
        codes=np.concatenate(codes),
        beat=np.concatenate(beats),
        code_offsets=np.cumsum([0] + [len(c) for c in codes]),
        frame_offsets=np.cumsum([0] + [len(b) for b in beats]),
    )
    tmp.replace(path)


def _compute_targets(
    corpus: Corpus, tokenizer, beat_cfg: Mapping[str, float], progress: bool, partial: tuple[Path, str] | None = None
) -> UtteranceTargets:
    """Codes and beat targets of every utterance. ``partial`` = (file, key): progress is saved there
    every :data:`PARTIAL_EVERY` utterances, and a build interrupted before resumes from it."""
    from robogesture.audio.resample import resample

    codes, beats = _read_partial(*partial) if partial and partial[0].is_file() else ([], [])
    entries = corpus.entries
    done = len(codes)
    if done:
        log.info(
            f"[data] {corpus.root}: resuming the cache build after {done} of {len(entries)} utterances "
            f"({partial[0].name})"
        )
    c_off, f_off = [0], [0]
    for c, e in zip(codes, entries):
        c_off.append(c_off[-1] + len(c))
        f_off.append(f_off[-1] + int(e["num_frames"]))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=len(entries), initial=done, desc=f"codes+beat {corpus.root.name}", unit="utt", dynamic_ncols=True
        )
    try:
        for i, e in enumerate(entries[done:], start=done):
            if partial and i > done and i % PARTIAL_EVERY == 0:
                _write_partial(*partial, codes, beats)
            audio = corpus.audio(e)
            motion = corpus.motion(e)
            if not (np.isfinite(audio).all() and np.isfinite(motion).all()):
                raise ValueError(f"{corpus.root}: utterance {e['id']} has NaN/Inf audio or motion (corrupt corpus)")
            x = (
                audio
                if corpus.sample_rate == tokenizer.sample_rate
                else resample(audio, corpus.sample_rate, tokenizer.sample_rate)
            )
            c = np.asarray(tokenizer.encode(x, pad_end=True))
            if c.size and (c.min() < 0 or c.max() >= tokenizer.codebook_size):
                raise ValueError(f"tokenizer {tokenizer.name} produced codes outside [0, {tokenizer.codebook_size})")
            codes.append(c.astype(np.int16 if tokenizer.codebook_size <= 32768 else np.int32))
            beats.append(beat_target(motion, audio, corpus.sample_rate, corpus.fps, **beat_cfg))
            c_off.append(c_off[-1] + len(c))
            f_off.append(f_off[-1] + len(motion))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    K = tokenizer.num_codebooks
    return UtteranceTargets(
        [e["id"] for e in entries],
        np.concatenate(codes) if codes else np.zeros((0, K), np.int16),
        np.asarray(c_off, np.int64),
        np.concatenate(beats).astype(np.float32) if beats else np.zeros((0, 2), np.float32),
        np.asarray(f_off, np.int64),
    )


def _read_cache(path: Path, key: str, corpus: Corpus) -> UtteranceTargets | None:
    from safetensors import safe_open

    try:
        with safe_open(str(path), framework="numpy") as f:
            meta = f.metadata() or {}
            if meta.get("key") != key:
                return None
            t = UtteranceTargets(
                json.loads(meta["ids"]),
                f.get_tensor("codes"),
                f.get_tensor("code_offsets"),
                f.get_tensor("beat"),
                f.get_tensor("frame_offsets"),
            )
    except (OSError, KeyError, ValueError, json.JSONDecodeError):
        return None
    ids = [e["id"] for e in corpus.entries]
    frames = np.diff(t.frame_offsets)
    if (
        t.ids != ids
        or len(frames) != len(ids)
        or any(int(n) != e["num_frames"] for n, e in zip(frames, corpus.entries))
    ):
        return None
    return t


def _write_cache(path: Path, key: str, t: UtteranceTargets) -> None:
    from safetensors.numpy import save_file

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    tensors = {"codes": t.codes, "code_offsets": t.code_offsets, "beat": t.beat, "frame_offsets": t.frame_offsets}
    save_file(
        {k: np.ascontiguousarray(v) for k, v in tensors.items()},  # save_file writes raw buffers: C order only
        str(tmp),
        metadata={"key": key, "ids": json.dumps(t.ids)},
    )
    tmp.replace(path)


def load_targets(
    corpus: Corpus,
    tok_cfg: Mapping[str, Any],
    cache_dir: Path,
    beat_cfg: Mapping[str, float],
    progress: bool = True,
    tokenizer: Callable[[], Any] | None = None,
) -> tuple[UtteranceTargets, Path, str]:
    """The corpus' codes and beat targets from the cache, computed (and cached) when missing or stale.

    Returns (targets, cache file, status): status is ``"cached"``, ``"built"`` (no cache yet) or
    ``"rebuilt"`` (the cache was stale: the corpus changed). ``tokenizer``: a function returning
    the tokenizer (default: ``make_tokenizer(tok_cfg)``), called only when the codes are computed.
    """
    ident = json.dumps(
        {
            "version": CACHE_VERSION,
            "corpus": str(corpus.root.resolve()),
            "tokenizer": tokenizer_fingerprint(tok_cfg),
            "beat": dict(beat_cfg),
        },
        sort_keys=True,
        default=str,
    )
    kind = str(corpus.meta.get("kind", "corpus"))
    path = Path(cache_dir) / f"{kind}_{_sha(ident.encode())[:16]}.safetensors"
    key = _sha((ident + corpus_stamp(corpus)).encode())
    if path.is_file():
        cached = _read_cache(path, key, corpus)
        if cached is not None:
            return cached, path, "cached"
    status = "rebuilt" if path.is_file() else "built"
    if tokenizer is None:
        from robogesture.audio.tokenizer import make_tokenizer

        tok = make_tokenizer(dict(tok_cfg))
    else:
        tok = tokenizer()
    log.info(f"[data] {corpus.root}: tokenizing {len(corpus)} utterances ({tok.name}) + beat targets -> {path}")
    partial = path.with_name(f"{path.stem}.partial.npz")
    targets = _compute_targets(corpus, tok, beat_cfg, progress, (partial, key))
    _write_cache(path, key, targets)
    partial.unlink(missing_ok=True)
    return targets, path, status
