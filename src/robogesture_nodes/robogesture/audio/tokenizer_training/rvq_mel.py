"""Train the ``rvq_mel`` tokenizer: clips -> causal, normalised log-mel frames -> residual k-means.

The clips (:mod:`.corpus`) are split into training and held-out frames; the per-band mean/std
come from the training frames; the reconstruction error of the normalised log-mel per number of
codebooks is measured on both and written to the tokenizer's config (``extra``) and card.
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robogesture.models.card import write_model_card

from ..tokenizer.rvq_mel import LogMelFrontEnd, RvqMelConfig, RvqMelTokenizer, mel_filterbank
from .corpus import TTS_ENGINE_NOTES, Clip, count_sources, folder_corpus, tts_corpus
from .kmeans import codebook_use, residual_kmeans

log = logging.getLogger(__name__)


@dataclass
class TrainReport:
    frames_train: int
    frames_heldout: int
    seconds_audio: float
    recon_mse_heldout: list[float]  # index q: MSE of the normalised log-mel with the first q codebooks
    recon_mse_train: list[float]
    codebook_usage: list[float]  # fraction of entries used per stage on held-out frames
    perplexity: list[float]
    corpus: dict = field(default_factory=dict)
    wall_s: float = 0.0


def recon_errors(tok: RvqMelTokenizer, feats: np.ndarray) -> list[float]:
    """MSE of normalised log-mel ``feats`` reconstructed from the first q codebooks, q = 0 .. all."""
    codes = tok.rvq.encode(feats)
    errs = [float(np.mean(feats.astype(np.float64) ** 2))]
    for q in range(1, tok.num_codebooks + 1):
        errs.append(float(np.mean((feats - tok.decode_features(codes, q)).astype(np.float64) ** 2)))
    return errs


def train(
    out_dir: str | Path,
    corpus_dir: str | Path | None = None,
    tts_utterances: int = 0,
    seed: int = 0,
    cfg: RvqMelConfig | None = None,
    iters: int = 20,
    max_frames: int = 200_000,
) -> TrainReport:
    """Train and save an rvq_mel tokenizer to ``out_dir``; returns the report written to its card."""
    t_start = time.perf_counter()
    cfg = cfg or RvqMelConfig()
    rng = np.random.default_rng(seed)
    fb = mel_filterbank(cfg)
    front = LogMelFrontEnd(cfg, fb)

    clips: list[Iterator[Clip]] = []
    corpus_info: dict = {"seed": seed}
    if corpus_dir:
        clips.append(folder_corpus(corpus_dir, cfg.sample_rate))
        corpus_info["folder"] = str(corpus_dir)
    if tts_utterances:
        clips.append(tts_corpus(tts_utterances, seed, cfg.sample_rate))
        corpus_info["tts_utterances"] = tts_utterances
        corpus_info["tts_engines"] = TTS_ENGINE_NOTES
    if not clips:
        raise ValueError("train: give a corpus folder and/or a number of TTS utterances")

    train_feats, held_feats = [], []
    seconds = 0.0
    sources: dict[str, int] = {}
    for gen in clips:
        for clip in count_sources(gen, sources):
            seconds += clip.samples.size / cfg.sample_rate
            feats = front.features(front.windows(clip.samples))
            (held_feats if clip.held_out else train_feats).append(feats)
    corpus_info["clips"] = sources
    x_train = np.concatenate(train_feats)
    x_held = np.concatenate(held_feats) if held_feats else x_train[: max(1, len(x_train) // 10)]
    if len(x_train) > max_frames:
        x_train = x_train[rng.choice(len(x_train), size=max_frames, replace=False)]
    log.info(f"corpus: {seconds:.0f} s of audio, {len(x_train)} training frames, {len(x_held)} held-out frames")

    mean = x_train.mean(axis=0).astype(np.float32)
    std = np.maximum(x_train.std(axis=0), 1e-3).astype(np.float32)
    z_train = ((x_train - mean) / std).astype(np.float32)
    books = residual_kmeans(z_train, cfg.num_codebooks, cfg.codebook_size, iters, rng)
    tok = RvqMelTokenizer(cfg, fb, mean, std, books)
    z_held = tok.normalize(x_held)

    usage, perplexity = codebook_use(tok.rvq.encode(z_held), cfg.codebook_size)
    sub = z_train[rng.choice(len(z_train), size=min(len(z_train), 50_000), replace=False)]
    report = TrainReport(
        frames_train=int(len(z_train)),
        frames_heldout=int(len(z_held)),
        seconds_audio=round(seconds, 1),
        recon_mse_heldout=recon_errors(tok, z_held),
        recon_mse_train=recon_errors(tok, sub),
        codebook_usage=usage,
        perplexity=perplexity,
        corpus=corpus_info,
    )
    report.wall_s = round(time.perf_counter() - t_start, 1)
    tok.cfg.extra = {
        "trained": time.strftime("%Y-%m-%d"),
        "seed": seed,
        "kmeans_iters": iters,
        "corpus": corpus_info,
        "recon_mse_heldout": [round(e, 5) for e in report.recon_mse_heldout],
        "recon_mse_train": [round(e, 5) for e in report.recon_mse_train],
        "frames_train": report.frames_train,
        "frames_heldout": report.frames_heldout,
        "seconds_audio": report.seconds_audio,
        "wall_s": report.wall_s,
    }
    out_dir = Path(out_dir)
    tok.save(out_dir)
    write_card(out_dir, tok, report)
    log.info(
        f"wrote {out_dir} in {report.wall_s:.0f} s; held-out MSE by codebooks: "
        + ", ".join(f"{q}:{e:.3f}" for q, e in enumerate(report.recon_mse_heldout))
    )
    return report


def write_card(out_dir: Path, tok: RvqMelTokenizer, r: TrainReport) -> Path:
    """The tokenizer's MODEL_CARD.md: interface, front end, training corpus, reconstruction error, limits."""
    cfg = tok.cfg
    rows = "\n".join(
        f"| {q} | {h:.4f} | {t:.4f} |" for q, (h, t) in enumerate(zip(r.recon_mse_heldout, r.recon_mse_train))
    )
    usage = "\n".join(
        f"| {s + 1} | {u * 100:.0f} % | {p:.0f} |" for s, (u, p) in enumerate(zip(r.codebook_usage, r.perplexity))
    )
    intro = (
        "The project's embedded streaming audio tokenizer (backend `rvq_mel`, the default in\n"
        "`config/tokenizer.yaml`): a residual vector quantiser over causal, normalised log-mel frames.\n"
        "Code: `robogesture/audio/tokenizer/rvq_mel.py`; training: `robogesture/audio/tokenizer_training/rvq_mel.py`."
    )
    interface = f"""- input: mono audio at {cfg.sample_rate} Hz (the chunker resamples and mixes down)
- frames: {cfg.hop} samples = {1e3 * cfg.hop / cfg.sample_rate:.0f} ms ({cfg.sample_rate / cfg.hop:g} Hz); causal
  analysis window {cfg.window} samples (the frame and {cfg.window - cfg.hop} samples of left context)
- output: {cfg.num_codebooks} codes per frame, each in [0, {cfg.codebook_size}); \
codebook 1 coarse, 2..{cfg.num_codebooks} residual
- streaming equals offline bit for bit (test/test_audio_tokenizer.py)"""
    front_end = f"""Periodic Hann window, {cfg.window}-point power spectrum, {cfg.n_mels} Slaney mel bands
{cfg.fmin:g}-{cfg.fmax:g} Hz, `log(mel + {cfg.log_floor:g})`, per-band mean/std from the training frames."""
    training = f"""Residual k-means ({cfg.num_codebooks} stages x {cfg.codebook_size}, \
k-means++ seeding, Lloyd iterations)
over {r.frames_train} frames; {r.seconds_audio:.0f} s of audio in total; wall time {r.wall_s:.0f} s on 2 CPU cores.

Corpus (synthetic speech: train-split sentences of the corpora's script generator, robogesture/data/scripts.py,
spoken by Piper and espeak-ng with random voices and prosody, each utterance clean and once augmented with
speed/pitch, reverb, noise, gain and pauses; every tenth utterance held out):

```
{json.dumps(r.corpus, indent=1)}
```

Reproduce: `robogesture train-tokenizer --tts {r.corpus.get("tts_utterances", 0) or "N"} \
--seed {r.corpus.get("seed", 0)} --out models/tokenizer_rvq`
(or `--corpus DIR` for a folder of wav/flac/ogg files)."""
    errors = f"""Mean squared error of the normalised log-mel (unit variance per band) reconstructed from the
first q codebooks; q = 0 is the error of predicting zero (the feature variance).

| codebooks q | held-out MSE ({r.frames_heldout} frames) | train MSE |
|---|---|---|
{rows}

Codebook use on the held-out frames:

| stage | entries used | perplexity |
|---|---|---|
{usage}"""
    limits = """Trained on synthetic speech only (two TTS engines); real human speech, music and far-field
recordings are out of its training distribution: retrain on real recordings with `--corpus`.
The codes carry spectral envelope and energy, not phonetic identity learnt from data the way
Mimi's WavLM-distilled first codebook does. License: the project's (Apache-2.0); the training
speech was generated by Piper's joe voice (CC0 voice data) and espeak-ng (GPL-3.0 program, audio
output unrestricted)."""
    return write_model_card(
        out_dir,
        "rvq_mel audio tokenizer",
        [
            ("Interface", interface),
            ("Front end", front_end),
            ("Training", training),
            ("Reconstruction error", errors),
            ("Limits", limits),
        ],
        intro=[intro],
    )
