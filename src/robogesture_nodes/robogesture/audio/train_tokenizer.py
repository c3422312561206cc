"""Train the ``rvq_mel`` tokenizer: corpus -> causal log-mel frames -> residual k-means.

Corpus: either a folder of audio files (``*.wav``, ``*.flac``, ``*.ogg``, searched recursively) or
speech synthesised here: sentences from a small template generator, spoken by Piper and espeak-ng
with varied voices and prosody (``tts.random_settings``), each kept clean and once augmented
(speed/pitch, reverb, noise, gain, pauses; see ``augment.py``). A tenth of the utterances is held
out to measure the reconstruction error of the normalised log-mel per number of codebooks.

Quantiser training is residual k-means: stage 1 clusters the normalised log-mel frames, every
later stage the residual of the stages before it (k-means++ seeding on a subsample, Lloyd
iterations on all frames, empty clusters re-seeded on the worst-fit frames).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .augment import augment
from .resample import resample, to_mono
from .tokenizer.rvq_mel import LogMelFrontEnd, RvqMelConfig, RvqMelTokenizer, mel_filterbank

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg")

# --------------------------------------------------------------------------------------------
# sentences

_LEX = {
    "name": ["Alex", "Maria", "Sam", "Robo", "Doctor Chen", "Priya", "Tom", "Yuki", "Omar", "Lena"],
    "place": ["the kitchen", "the station", "the park", "the lab", "the market", "my office", "the river", "the museum"],
    "thing": ["the red box", "a cup of tea", "your umbrella", "the big map", "this little robot", "the keys", "a bicycle", "the newspaper"],
    "time": ["tomorrow morning", "at noon", "in five minutes", "last Friday", "tonight", "every Sunday", "right now", "next year"],
    "feel": ["happy", "surprised", "a bit tired", "really excited", "worried", "proud", "curious", "calm"],
    "adj": ["huge", "tiny", "beautiful", "strange", "wonderful", "heavy", "bright", "quiet"],
    "verb": ["carry", "find", "show", "open", "build", "paint", "clean", "count"],
    "num": ["two", "three", "seven", "twelve", "twenty", "one hundred", "forty two", "a thousand"],
    "dir": ["left", "right", "up there", "over here", "behind you", "far away"],
    "greet": ["Hello", "Hi there", "Good morning", "Welcome back", "Hey", "Good evening"],
}

_TEMPLATES = [
    "{greet}, {name}! It is so nice to see you.",
    "Could you {verb} {thing} for me, please?",
    "I saw {name} near {place} {time}.",
    "Look {dir}! There is something {adj} over there.",
    "We need {num} of them before {time}.",
    "Honestly, I feel {feel} about the whole thing.",
    "Wait, you mean {thing} was in {place} the entire time?",
    "First we {verb} it, then we go to {place}, and finally we rest.",
    "No, no, no. That is not what I said at all!",
    "Let me think about it for a moment.",
    "The {adj} one is mine, and the small one belongs to {name}.",
    "Why would anyone {verb} {thing} {time}?",
    "Yes! We did it! I am so {feel} right now.",
    "Turn {dir}, walk about {num} steps, and you will find {place}.",
    "It was {adj}, absolutely {adj}, I promise you.",
    "Do you remember when we went to {place} with {name}?",
    "Please stop. Take a deep breath. Everything is fine.",
    "{name} told me that {thing} costs {num} dollars.",
    "Imagine a {adj} city, full of lights and music.",
    "On the one hand it is {adj}; on the other hand it is expensive.",
    "I will {verb} {thing} {time}, I promise.",
    "Hmm, I am not sure. Maybe {name} knows?",
    "Everyone, please welcome {name}!",
    "The answer is simple: {verb} it slowly and carefully.",
    "Bye for now, see you {time}.",
]


def make_sentences(n: int, seed: int = 0) -> list[str]:
    """``n`` varied sentences from the templates (deterministic for a seed)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        k = int(rng.integers(1, 3))  # one or two sentences per utterance
        parts = []
        for _ in range(k):
            template = _TEMPLATES[int(rng.integers(len(_TEMPLATES)))]
            slots = {key: str(rng.choice(vals)) for key, vals in _LEX.items()}
            parts.append(template.format(**slots))
        out.append(" ".join(parts))
    return out


# --------------------------------------------------------------------------------------------
# corpus


@dataclass
class Clip:
    samples: np.ndarray  # float32 mono at the tokenizer rate
    source: str
    held_out: bool


def tts_corpus(
    n: int, seed: int, sample_rate: int, engines: tuple[str, ...] = ("piper", "espeak"), progress: bool = True
) -> Iterator[Clip]:
    """``n`` synthesised utterances (alternating engines), each clean and once augmented."""
    from tqdm import tqdm

    from . import tts

    rng = np.random.default_rng(seed + 1)
    sentences = make_sentences(n, seed)
    for i, text in enumerate(tqdm(sentences, desc="tts corpus", unit="utt", disable=not progress)):
        engine = engines[i % len(engines)]
        settings = tts.random_settings(engine, rng)
        voice = settings.pop("voice", None)
        utt = tts.synthesize(text, engine=engine, voice=voice, seed=seed + i, **settings)
        clean = resample(utt.samples, utt.sample_rate, sample_rate)
        held = i % 10 == 9
        yield Clip(clean, f"{engine}:{voice or 'joe'}", held)
        yield Clip(augment(clean, sample_rate, rng), f"{engine}:{voice or 'joe'}+aug", held)


def folder_corpus(folder: str | Path, sample_rate: int, progress: bool = True) -> Iterator[Clip]:
    """Every audio file under ``folder``, mono, resampled; every tenth file held out."""
    import soundfile as sf
    from tqdm import tqdm

    files = sorted(p for p in Path(folder).rglob("*") if p.suffix.lower() in AUDIO_SUFFIXES)
    if not files:
        raise FileNotFoundError(f"no {'/'.join(AUDIO_SUFFIXES)} files under {folder}")
    for i, path in enumerate(tqdm(files, desc="corpus", unit="file", disable=not progress)):
        try:
            data, sr = sf.read(str(path), dtype="float32", always_2d=True)
        except (RuntimeError, sf.LibsndfileError) as exc:
            print(f"skipping unreadable {path}: {exc}")
            continue
        mono, _ = to_mono(data)
        if not np.isfinite(mono).all() or mono.size < sr // 10:
            print(f"skipping {path}: non-finite or shorter than 0.1 s")
            continue
        yield Clip(resample(mono, sr, sample_rate), f"folder:{path}", i % 10 == 9)


# --------------------------------------------------------------------------------------------
# residual k-means


def _assign(x: np.ndarray, centers: np.ndarray, block: int = 32768) -> tuple[np.ndarray, np.ndarray]:
    """Nearest center and squared distance of each row (BLAS; training only)."""
    c2 = np.sum(centers.astype(np.float64) ** 2, axis=1).astype(np.float32)
    labels = np.empty(x.shape[0], np.int64)
    dist = np.empty(x.shape[0], np.float32)
    for b in range(0, x.shape[0], block):
        xb = x[b : b + block]
        d = c2[None, :] - 2.0 * (xb @ centers.T)
        lab = np.argmin(d, axis=1)
        labels[b : b + block] = lab
        dist[b : b + block] = np.maximum(d[np.arange(len(xb)), lab] + np.sum(xb * xb, axis=1), 0.0)
    return labels, dist


def _kmeans_pp(x: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    centers = np.empty((k, x.shape[1]), np.float32)
    centers[0] = x[rng.integers(len(x))]
    d2 = np.sum((x - centers[0]) ** 2, axis=1).astype(np.float64)
    for i in range(1, k):
        total = d2.sum()
        idx = int(rng.choice(len(x), p=d2 / total)) if total > 0 else int(rng.integers(len(x)))
        centers[i] = x[idx]
        d2 = np.minimum(d2, np.sum((x - centers[i]) ** 2, axis=1))
    return centers


def kmeans(x: np.ndarray, k: int, iters: int, rng: np.random.Generator, init_sample: int = 20000) -> np.ndarray:
    """Lloyd's k-means with k-means++ seeding; returns ``(k, dim)`` float32 centers."""
    sub = x[rng.choice(len(x), size=min(init_sample, len(x)), replace=False)]
    centers = _kmeans_pp(sub, k, rng)
    for _ in range(iters):
        labels, dist = _assign(x, centers)
        counts = np.bincount(labels, minlength=k)
        sums = np.stack([np.bincount(labels, weights=x[:, j], minlength=k) for j in range(x.shape[1])], axis=1)
        alive = counts > 0
        centers[alive] = (sums[alive] / counts[alive, None]).astype(np.float32)
        dead = np.nonzero(~alive)[0]
        if dead.size:  # re-seed empty clusters on the frames that fit worst
            worst = np.argsort(dist)[-dead.size :]
            centers[dead] = x[worst]
    return centers


def residual_kmeans(
    x: np.ndarray, stages: int, k: int, iters: int, rng: np.random.Generator, log: Callable[[str], None] = print
) -> np.ndarray:
    from tqdm import tqdm

    residual = x.astype(np.float32, copy=True)
    books = []
    for s in tqdm(range(stages), desc="residual k-means", unit="stage"):
        cb = kmeans(residual, k, iters, rng)
        labels, _ = _assign(residual, cb)
        residual -= cb[labels]
        books.append(cb)
        log(f"stage {s + 1}: residual MSE {float(np.mean(residual**2)):.4f}")
    return np.stack(books)


# --------------------------------------------------------------------------------------------
# training entry point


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
    log: Callable[[str], None] = print,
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
        corpus_info["tts_engines"] = ["piper (joe voice)", "espeak-ng (gmw English voices and variants)"]
    if not clips:
        raise ValueError("train: give a corpus folder and/or a number of TTS utterances")

    train_feats, held_feats = [], []
    seconds = 0.0
    sources: dict[str, int] = {}
    for gen in clips:
        for clip in gen:
            seconds += clip.samples.size / cfg.sample_rate
            feats = front.features(front.windows(clip.samples))
            (held_feats if clip.held_out else train_feats).append(feats)
            key = clip.source.split(":")[0] + ("+aug" if clip.source.endswith("+aug") else "")
            sources[key] = sources.get(key, 0) + 1
    corpus_info["clips"] = sources
    x_train = np.concatenate(train_feats)
    x_held = np.concatenate(held_feats) if held_feats else x_train[: max(1, len(x_train) // 10)]
    if len(x_train) > max_frames:
        x_train = x_train[rng.choice(len(x_train), size=max_frames, replace=False)]
    log(f"corpus: {seconds:.0f} s of audio, {len(x_train)} training frames, {len(x_held)} held-out frames")

    mean = x_train.mean(axis=0).astype(np.float32)
    std = np.maximum(x_train.std(axis=0), 1e-3).astype(np.float32)
    z_train = ((x_train - mean) / std).astype(np.float32)
    books = residual_kmeans(z_train, cfg.num_codebooks, cfg.codebook_size, iters, rng, log)
    tok = RvqMelTokenizer(cfg, fb, mean, std, books)
    z_held = tok.normalize(x_held)

    codes = tok.rvq.encode(z_held)
    usage, perplexity = [], []
    for s in range(cfg.num_codebooks):
        counts = np.bincount(codes[:, s], minlength=cfg.codebook_size).astype(np.float64)
        p = counts / counts.sum()
        usage.append(float(np.mean(counts > 0)))
        perplexity.append(float(np.exp(-np.sum(p[p > 0] * np.log(p[p > 0])))))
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
    (out_dir / "MODEL_CARD.md").write_text(model_card(tok, report))
    log(f"wrote {out_dir} in {report.wall_s:.0f} s; held-out MSE by codebooks: "
        + ", ".join(f"{q}:{e:.3f}" for q, e in enumerate(report.recon_mse_heldout)))
    return report


def model_card(tok: RvqMelTokenizer, r: TrainReport) -> str:
    cfg = tok.cfg
    rows = "\n".join(
        f"| {q} | {h:.4f} | {t:.4f} |" for q, (h, t) in enumerate(zip(r.recon_mse_heldout, r.recon_mse_train))
    )
    usage = "\n".join(
        f"| {s + 1} | {u * 100:.0f} % | {p:.0f} |" for s, (u, p) in enumerate(zip(r.codebook_usage, r.perplexity))
    )
    corpus = json.dumps(r.corpus, indent=1)
    return f"""# rvq_mel audio tokenizer

The project's embedded streaming audio tokenizer (backend `rvq_mel`, the default in
`config/tokenizer.yaml`): a residual vector quantiser over causal, normalised log-mel frames.
Code: `robogesture/audio/tokenizer/rvq_mel.py`; training: `robogesture/audio/train_tokenizer.py`.

## Interface
- input: mono audio at {cfg.sample_rate} Hz (the chunker resamples and mixes down)
- frames: {cfg.hop} samples = {1e3 * cfg.hop / cfg.sample_rate:.0f} ms ({cfg.sample_rate / cfg.hop:g} Hz); causal
  analysis window {cfg.window} samples (the frame and {cfg.window - cfg.hop} samples of left context)
- output: {cfg.num_codebooks} codes per frame, each in [0, {cfg.codebook_size}); codebook 1 coarse, 2..{cfg.num_codebooks} residual
- streaming equals offline bit for bit (test/test_audio_tokenizer.py)

## Front end
Periodic Hann window, {cfg.window}-point power spectrum, {cfg.n_mels} Slaney mel bands
{cfg.fmin:g}-{cfg.fmax:g} Hz, `log(mel + {cfg.log_floor:g})`, per-band mean/std from the training frames.

## Training
Residual k-means ({cfg.num_codebooks} stages x {cfg.codebook_size}, k-means++ seeding, Lloyd iterations)
over {r.frames_train} frames; {r.seconds_audio:.0f} s of audio in total; wall time {r.wall_s:.0f} s on 2 CPU cores.

Corpus (synthetic speech: sentences from the template generator, Piper and espeak-ng with
random voices and prosody, each utterance clean and once augmented with speed/pitch, reverb,
noise, gain and pauses; every tenth utterance held out):

```
{corpus}
```

Reproduce: `robogesture train-tokenizer --tts {r.corpus.get("tts_utterances", 0) or "N"} --seed {r.corpus.get("seed", 0)} --out models/tokenizer_rvq`
(or `--corpus DIR` for a folder of wav/flac/ogg files, e.g. the semi-synthetic corpus once it exists).

## Reconstruction error
Mean squared error of the normalised log-mel (unit variance per band) reconstructed from the
first q codebooks; q = 0 is the error of predicting zero (the feature variance).

| codebooks q | held-out MSE ({r.frames_heldout} frames) | train MSE |
|---|---|---|
{rows}

Codebook use on the held-out frames:

| stage | entries used | perplexity |
|---|---|---|
{usage}

## Limits
Trained on synthetic speech only (two TTS engines); real human speech, music and far-field
recordings are out of its training distribution: retrain on real recordings with `--corpus`.
The codes carry spectral envelope and energy, not phonetic identity learnt from data the way
Mimi's WavLM-distilled first codebook does. License: the project's (Apache-2.0); the training
speech was generated by Piper's joe voice (CC0 voice data) and espeak-ng (GPL-3.0 program, audio
output unrestricted).
"""


# --------------------------------------------------------------------------------------------
# whisper_rvq: semantic codebooks over whisper-base encoder states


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
    log: Callable[[str], None] = print,
) -> SemanticReport:
    """Fit the semantic codebooks of a ``whisper_rvq`` tokenizer on synthesised speech and save it.

    The clips are ``tts_corpus`` (template sentences, Piper + espeak-ng voices, clean and augmented:
    not the gesture corpus), their encoder states computed block by block exactly as the streaming
    tokenizer computes them; the acoustic codebooks are those of ``cfg.acoustic_model_dir``.
    """
    from .tokenizer.whisper_rvq import WhisperEncoder, WhisperRvqConfig, WhisperRvqTokenizer, block_states, quantize

    t_start = time.perf_counter()
    cfg = cfg or WhisperRvqConfig()
    out_dir = Path(out_dir)
    acoustic_dir = Path(cfg.acoustic_model_dir)
    acoustic = RvqMelTokenizer.load(acoustic_dir if acoustic_dir.is_absolute() else (out_dir / acoustic_dir).resolve())
    encoder = WhisperEncoder(cfg.compute_type, threads)
    rng = np.random.default_rng(seed)
    train_states, held_states, seconds, sources = [], [], 0.0, {}
    for clip in tts_corpus(tts_utterances, seed, acoustic.sample_rate):
        seconds += clip.samples.size / acoustic.sample_rate
        z = block_states(encoder, clip.samples.astype(np.float32), acoustic.frame_size, cfg.hop_frames, cfg.window_frames)
        (held_states if clip.held_out else train_states).append(z)
        key = clip.source.split(":")[0] + ("+aug" if clip.source.endswith("+aug") else "")
        sources[key] = sources.get(key, 0) + 1
    x_train, x_held = np.concatenate(train_states), np.concatenate(held_states)
    if len(x_train) > max_frames:
        x_train = x_train[rng.choice(len(x_train), size=max_frames, replace=False)]
    log(f"corpus: {seconds:.0f} s of audio, {len(x_train)} training frames, {len(x_held)} held-out frames")
    books = residual_kmeans(x_train, cfg.semantic_codebooks, cfg.codebook_size, iters, rng, log)

    codes = quantize(books, x_held)
    energy = float(np.mean(x_held.astype(np.float64) ** 2))
    recon, residual, usage, perplexity = np.zeros_like(x_held), [1.0], [], []
    for s in range(cfg.semantic_codebooks):
        recon += books[s][codes[:, s]]
        residual.append(float(np.mean((x_held - recon).astype(np.float64) ** 2)) / energy)
        counts = np.bincount(codes[:, s], minlength=cfg.codebook_size).astype(np.float64)
        p = counts / counts.sum()
        usage.append(float(np.mean(counts > 0)))
        perplexity.append(float(np.exp(-np.sum(p[p > 0] * np.log(p[p > 0])))))
    corpus = {"seed": seed, "tts_utterances": tts_utterances, "clips": sources,
              "tts_engines": ["piper (joe voice)", "espeak-ng (gmw English voices and variants)"]}  # fmt: skip
    report = SemanticReport(len(x_train), len(x_held), round(seconds, 1), residual, usage, perplexity, corpus)
    report.wall_s = round(time.perf_counter() - t_start, 1)
    cfg.extra = {"trained": time.strftime("%Y-%m-%d"), "seed": seed, "kmeans_iters": iters, "corpus": corpus,
                 "residual_heldout": [round(e, 4) for e in residual], "frames_train": report.frames_train,
                 "frames_heldout": report.frames_heldout, "seconds_audio": report.seconds_audio,
                 "wall_s": report.wall_s}  # fmt: skip
    tok = WhisperRvqTokenizer(cfg, books, acoustic, encoder=encoder)
    tok.save(out_dir)
    (out_dir / "MODEL_CARD.md").write_text(semantic_model_card(tok, report))
    log(f"wrote {out_dir} in {report.wall_s:.0f} s; held-out residual by stages: "
        + ", ".join(f"{q}:{e:.3f}" for q, e in enumerate(residual)))
    return report


def semantic_model_card(tok, r: SemanticReport) -> str:
    cfg = tok.cfg
    rows = "\n".join(f"| {q} | {e:.3f} |" for q, e in enumerate(r.residual_heldout))
    usage = "\n".join(
        f"| {s + 1} | {u * 100:.0f} % | {p:.0f} |" for s, (u, p) in enumerate(zip(r.codebook_usage, r.perplexity))
    )
    return f"""# whisper_rvq audio tokenizer

{tok.num_codebooks} codebooks x {tok.codebook_size} at {tok.frame_rate:g} Hz ({tok.sample_rate} Hz audio,
{tok.frame_size}-sample frames): codebooks 1-{cfg.semantic_codebooks} semantic (residual k-means over the
512-d encoder states of whisper-base, CTranslate2 {cfg.compute_type}), codebooks
{cfg.semantic_codebooks + 1}-{tok.num_codebooks} the first {cfg.acoustic_codebooks} codebooks of the rvq_mel tokenizer
(`{cfg.acoustic_model_dir}`). Streaming in blocks of {cfg.hop_frames} frames, each encoded within the
last {cfg.window_frames} frames of audio (robogesture/audio/tokenizer/whisper_rvq.py has the design).

Weights: whisper-base from the PyPI packages (`robogesture.dialogue.asr.whisper_base_dir`, assembled
once, no download); this folder holds only the semantic codebooks and this config.

## Data
{r.corpus.get('tts_utterances')} synthesised template sentences (seed {r.corpus.get('seed')}), each clean and
once augmented: clips {json.dumps(r.corpus.get('clips'))}; {r.seconds_audio:.0f} s of audio,
{r.frames_train} training frames, {r.frames_heldout} held-out frames (every tenth sentence). Not the
gesture corpus: its test voices stay unseen.

## Held-out quantisation (residual energy / state energy)
| stages | residual |
|---|---|
{rows}

| codebook | entries used (held-out) | perplexity |
|---|---|---|
{usage}

Wall time: {r.wall_s:.0f} s on this 2-core machine.

Reproduce: `robogesture train-tokenizer --backend whisper_rvq --tts {r.corpus.get('tts_utterances')} --seed {r.corpus.get('seed')} --out models/tokenizer_whisper_rvq`
"""
