"""Train the semantic codebooks of a ``whisper_rvq`` tokenizer over whisper-base encoder states.

The clips are :func:`.corpus.tts_corpus` (not the gesture corpus, whose audio stays unseen); their
encoder states are computed block by block exactly as the streaming tokenizer computes them, the
codebooks are residual k-means over them, and the acoustic codebooks are those of the rvq_mel
tokenizer in ``cfg.acoustic_model_dir``.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robogesture.models.card import write_model_card

from ..tokenizer.rvq_mel import RvqMelTokenizer
from .corpus import TTS_ENGINE_NOTES, count_sources, tts_corpus
from .kmeans import codebook_use, residual_kmeans

log = logging.getLogger(__name__)


@dataclass
class SemanticReport:
    frames_train: int
    frames_heldout: int
    seconds_audio: float
    residual_heldout: list[float]  # index q: held-out residual energy / state energy after q stages
    codebook_usage: list[float]
    perplexity: list[float]
    corpus: dict = field(default_factory=dict)
    wall_s: float = 0.0


def train_whisper_rvq(
    out_dir: str | Path,
    tts_utterances: int,
    seed: int = 0,
    cfg=None,
    iters: int = 20,
    max_frames: int = 200_000,
    threads: int = 2,
) -> SemanticReport:
    """Fit the semantic codebooks of a ``whisper_rvq`` tokenizer on synthesised speech and save it."""
    from ..tokenizer.whisper_rvq import WhisperEncoder, WhisperRvqConfig, WhisperRvqTokenizer, block_states, quantize

    t_start = time.perf_counter()
    cfg = cfg or WhisperRvqConfig()
    out_dir = Path(out_dir)
    acoustic_dir = Path(cfg.acoustic_model_dir)
    acoustic = RvqMelTokenizer.load(acoustic_dir if acoustic_dir.is_absolute() else (out_dir / acoustic_dir).resolve())
    encoder = WhisperEncoder(cfg.compute_type, threads)
    rng = np.random.default_rng(seed)
    train_states, held_states, seconds, sources = [], [], 0.0, {}
    for clip in count_sources(tts_corpus(tts_utterances, seed, acoustic.sample_rate), sources):
        seconds += clip.samples.size / acoustic.sample_rate
        z = block_states(
            encoder, clip.samples.astype(np.float32), acoustic.frame_size, cfg.hop_frames, cfg.window_frames
        )
        (held_states if clip.held_out else train_states).append(z)
    x_train, x_held = np.concatenate(train_states), np.concatenate(held_states)
    if len(x_train) > max_frames:
        x_train = x_train[rng.choice(len(x_train), size=max_frames, replace=False)]
    log.info(f"corpus: {seconds:.0f} s of audio, {len(x_train)} training frames, {len(x_held)} held-out frames")
    books = residual_kmeans(x_train, cfg.semantic_codebooks, cfg.codebook_size, iters, rng)

    codes = quantize(books, x_held)
    energy = float(np.mean(x_held.astype(np.float64) ** 2))
    recon, residual = np.zeros_like(x_held), [1.0]
    for s in range(cfg.semantic_codebooks):
        recon += books[s][codes[:, s]]
        residual.append(float(np.mean((x_held - recon).astype(np.float64) ** 2)) / energy)
    usage, perplexity = codebook_use(codes[:, : cfg.semantic_codebooks], cfg.codebook_size)
    corpus = {"seed": seed, "tts_utterances": tts_utterances, "clips": sources, "tts_engines": TTS_ENGINE_NOTES}
    report = SemanticReport(len(x_train), len(x_held), round(seconds, 1), residual, usage, perplexity, corpus)
    report.wall_s = round(time.perf_counter() - t_start, 1)
    cfg.extra = {
        "trained": time.strftime("%Y-%m-%d"),
        "seed": seed,
        "kmeans_iters": iters,
        "corpus": corpus,
        "residual_heldout": [round(e, 4) for e in residual],
        "frames_train": report.frames_train,
        "frames_heldout": report.frames_heldout,
        "seconds_audio": report.seconds_audio,
        "wall_s": report.wall_s,
    }
    tok = WhisperRvqTokenizer(cfg, books, acoustic, encoder=encoder)
    tok.save(out_dir)
    write_card(out_dir, tok, report)
    log.info(
        f"wrote {out_dir} in {report.wall_s:.0f} s; held-out residual by stages: "
        + ", ".join(f"{q}:{e:.3f}" for q, e in enumerate(residual))
    )
    return report


def write_card(out_dir: Path, tok, r: SemanticReport) -> Path:
    """The tokenizer's MODEL_CARD.md: geometry, weights, data, held-out quantisation, how to reproduce."""
    cfg = tok.cfg
    rows = "\n".join(f"| {q} | {e:.3f} |" for q, e in enumerate(r.residual_heldout))
    usage = "\n".join(
        f"| {s + 1} | {u * 100:.0f} % | {p:.0f} |" for s, (u, p) in enumerate(zip(r.codebook_usage, r.perplexity))
    )
    geometry = f"""{tok.num_codebooks} codebooks x {tok.codebook_size} at {tok.frame_rate:g} Hz \
({tok.sample_rate} Hz audio,
{tok.frame_size}-sample frames): codebooks 1-{cfg.semantic_codebooks} semantic (residual k-means over the
512-d encoder states of whisper-base, CTranslate2 {cfg.compute_type}), codebooks
{cfg.semantic_codebooks + 1}-{tok.num_codebooks} the first {cfg.acoustic_codebooks} codebooks of the rvq_mel tokenizer
(`{cfg.acoustic_model_dir}`). Streaming in blocks of {cfg.hop_frames} frames, each encoded within the
last {cfg.window_frames} frames of audio (robogesture/audio/tokenizer/whisper_rvq.py has the design)."""
    weights = """Weights: whisper-base from the PyPI packages (`robogesture.dialogue.asr.whisper_base_dir`, assembled
once, no download); this folder holds only the semantic codebooks and this config."""
    data = f"""{r.corpus.get("tts_utterances")} synthesised sentences (seed {r.corpus.get("seed")}; \
the train split of the corpora's
script generator, robogesture/data/scripts.py), each clean and once augmented: \
clips {json.dumps(r.corpus.get("clips"))};
{r.seconds_audio:.0f} s of audio, {r.frames_train} training frames, {r.frames_heldout} held-out frames (every tenth
sentence). Not the gesture corpus: its audio and its val/test sentences stay unseen."""
    held_out = f"""| stages | residual |
|---|---|
{rows}

| codebook | entries used (held-out) | perplexity |
|---|---|---|
{usage}

Wall time: {r.wall_s:.0f} s on this 2-core machine.

Reproduce: `robogesture train-tokenizer --backend whisper_rvq --tts {r.corpus.get("tts_utterances")} \
--seed {r.corpus.get("seed")} --out models/tokenizer_whisper_rvq`"""
    return write_model_card(
        out_dir,
        "whisper_rvq audio tokenizer",
        [
            ("Data", data),
            ("Held-out quantisation (residual energy / state energy)", held_out),
        ],
        intro=[geometry, weights],
    )
