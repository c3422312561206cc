"""``rvq_mel``: the project's embedded tokenizer, a residual VQ over causal log-mel frames.

Front end: 16 kHz audio, 20 ms frames (320 samples, 50 Hz). Frame ``k`` is analysed over a causal
window of the last ``window`` samples ending at the frame's end (the frame plus left context only),
Hann-weighted, power spectrum, mel filterbank, ``log(mel + floor)``, then per-bin normalisation with
corpus statistics. Quantiser: ``num_codebooks`` stages of residual k-means; stage 1 quantises the
normalised log-mel (coarse: spectral envelope and energy), each later stage the residual left by
the stages before it (fine detail), like Mimi's split into a first and residual codebooks.

Streaming equals offline bit for bit: every operation is row-wise (FFT per row, mel bands as a
gathered multiply-sum, squared distances as an elementwise difference summed over the contiguous
last axis), so a frame's result does not depend on how many frames are processed together. The
streaming state is the left-context samples only.

The artifact (``models/tokenizer_rvq``): ``model.safetensors`` (mel filterbank, normalisation, the
codebooks) and ``config.json``; training lives in ``robogesture.audio.tokenizer_training.rvq_mel``.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from .base import Tokenizer, TokenizerSpec, check_wav

MODEL_FILE = "model.safetensors"
CONFIG_FILE = "config.json"
_DIST_BLOCK = 128  # frames per block in the offline distance computation (memory bound)


@dataclass
class RvqMelConfig:
    sample_rate: int = 16000
    hop: int = 320  # frame size: 20 ms
    window: int = 640  # causal analysis window: the frame and one frame of left context
    n_mels: int = 64
    fmin: float = 40.0
    fmax: float = 7600.0
    log_floor: float = 1e-6
    num_codebooks: int = 8
    codebook_size: int = 256
    extra: dict = field(default_factory=dict)  # training record (corpus, errors): not used at run time

    def __post_init__(self) -> None:
        if self.window < self.hop or self.window % self.hop:
            raise ValueError("RvqMelConfig: window must be a multiple of hop")
        if self.num_codebooks < 1 or self.codebook_size < 2:
            raise ValueError("RvqMelConfig: need >= 1 codebook of >= 2 entries")
        if not 0 <= self.fmin < self.fmax <= self.sample_rate / 2:
            raise ValueError("RvqMelConfig: need 0 <= fmin < fmax <= sample_rate / 2")


def mel_filterbank(cfg: RvqMelConfig) -> np.ndarray:
    """(n_mels, window // 2 + 1) Slaney-normalised mel filterbank (librosa's definition)."""
    import librosa

    fb = librosa.filters.mel(
        sr=cfg.sample_rate, n_fft=cfg.window, n_mels=cfg.n_mels, fmin=cfg.fmin, fmax=cfg.fmax, htk=False
    )
    return fb.astype(np.float32)


class LogMelFrontEnd:
    """Causal log-mel analysis; ``features`` maps analysis windows to log-mel rows."""

    def __init__(self, cfg: RvqMelConfig, filterbank: np.ndarray) -> None:
        n_bins = cfg.window // 2 + 1
        if filterbank.shape != (cfg.n_mels, n_bins):
            raise ValueError(f"filterbank shape {filterbank.shape} != {(cfg.n_mels, n_bins)}")
        self.cfg = cfg
        self.filterbank = filterbank.astype(np.float32)
        n = np.arange(cfg.window)
        self.window_fn = (0.5 - 0.5 * np.cos(2 * np.pi * n / cfg.window)).astype(np.float32)  # periodic Hann
        # sparse filterbank: each band's non-zero bins, padded with weight-0 taps on bin 0
        nz = [np.nonzero(row)[0] for row in self.filterbank]
        taps = max(1, max(len(b) for b in nz))
        self.tap_bins = np.zeros((cfg.n_mels, taps), np.intp)
        self.tap_weights = np.zeros((cfg.n_mels, taps), np.float32)
        for m, bins in enumerate(nz):
            self.tap_bins[m, : len(bins)] = bins
            self.tap_weights[m, : len(bins)] = self.filterbank[m, bins]
        self.floor = np.float32(cfg.log_floor)

    def features(self, windows: np.ndarray) -> np.ndarray:
        """``(n, window)`` float32 analysis windows -> ``(n, n_mels)`` float32 log-mel."""
        spec = np.fft.rfft(windows * self.window_fn, axis=1)
        power = np.ascontiguousarray(spec.real * spec.real + spec.imag * spec.imag, dtype=np.float32)
        mel = (power[:, self.tap_bins] * self.tap_weights).sum(axis=-1)
        return np.log(mel + self.floor).astype(np.float32)

    def windows(self, wav: np.ndarray, context: np.ndarray | None = None) -> np.ndarray:
        """Causal analysis windows of every complete frame of ``wav`` (left context before it)."""
        cfg = self.cfg
        left = cfg.window - cfg.hop
        ctx = np.zeros(left, np.float32) if context is None else context
        x = np.concatenate([ctx, wav])
        n = wav.size // cfg.hop
        idx = np.arange(n)[:, None] * cfg.hop + np.arange(cfg.window)[None, :]
        return np.ascontiguousarray(x[idx])


class ResidualVQ:
    """Residual vector quantiser: ``codebooks`` is ``(stages, size, dim)`` float32."""

    def __init__(self, codebooks: np.ndarray) -> None:
        if codebooks.ndim != 3:
            raise ValueError(f"codebooks must be (stages, size, dim), got {codebooks.shape}")
        self.codebooks = np.ascontiguousarray(codebooks, dtype=np.float32)

    @property
    def num_stages(self) -> int:
        return self.codebooks.shape[0]

    def encode(self, z: np.ndarray, stages: int | None = None) -> np.ndarray:
        """``(n, dim)`` -> ``(n, stages)`` int32 codes (nearest entry per stage, residually)."""
        k = self.num_stages if stages is None else stages
        n = z.shape[0]
        codes = np.zeros((n, k), np.int32)
        for b in range(0, n, _DIST_BLOCK):
            r = np.array(z[b : b + _DIST_BLOCK], dtype=np.float32, copy=True)
            for s in range(k):
                cb = self.codebooks[s]
                d = np.square(r[:, None, :] - cb[None, :, :]).sum(axis=-1)
                c = np.argmin(d, axis=1)
                codes[b : b + len(r), s] = c
                r -= cb[c]
        return codes

    def decode(self, codes: np.ndarray, stages: int | None = None) -> np.ndarray:
        """Sum of the first ``stages`` codewords of each row."""
        k = codes.shape[1] if stages is None else stages
        out = np.zeros((codes.shape[0], self.codebooks.shape[2]), np.float32)
        for s in range(k):
            out += self.codebooks[s][codes[:, s]]
        return out


class RvqMelTokenizer(Tokenizer):
    """Residual VQ over causal normalised log-mel frames (see the module docstring)."""

    def __init__(
        self,
        cfg: RvqMelConfig,
        filterbank: np.ndarray,
        mean: np.ndarray,
        std: np.ndarray,
        codebooks: np.ndarray,
    ) -> None:
        if codebooks.shape != (cfg.num_codebooks, cfg.codebook_size, cfg.n_mels):
            raise ValueError(
                f"codebooks shape {codebooks.shape} != {(cfg.num_codebooks, cfg.codebook_size, cfg.n_mels)}"
            )
        self.cfg = cfg
        self.frontend = LogMelFrontEnd(cfg, filterbank)
        self.mean = np.asarray(mean, np.float32).reshape(cfg.n_mels)
        self.inv_std = (1.0 / np.maximum(np.asarray(std, np.float32), 1e-4)).reshape(cfg.n_mels).astype(np.float32)
        self.std = np.asarray(std, np.float32).reshape(cfg.n_mels)
        self.rvq = ResidualVQ(codebooks)
        self.spec = TokenizerSpec("rvq_mel", cfg.sample_rate, cfg.hop, cfg.num_codebooks, cfg.codebook_size)

    # ----------------------------------------------------------------- features

    def normalize(self, logmel: np.ndarray) -> np.ndarray:
        return ((logmel - self.mean) * self.inv_std).astype(np.float32)

    def features(self, wav: np.ndarray) -> np.ndarray:
        """Normalised log-mel ``(frames, n_mels)`` of a whole clip (what the codes quantise)."""
        x = check_wav(wav)
        return self.normalize(self.frontend.features(self.frontend.windows(x)))

    def decode_features(self, codes: np.ndarray, stages: int | None = None) -> np.ndarray:
        """Normalised log-mel reconstructed from the first ``stages`` codebooks."""
        return self.rvq.decode(np.asarray(codes), stages)

    # ----------------------------------------------------------------- Tokenizer

    def _encode_offline(self, wav: np.ndarray) -> np.ndarray:
        return self.rvq.encode(self.features(wav))

    def new_state(self) -> np.ndarray:
        return np.zeros(self.cfg.window - self.cfg.hop, np.float32)  # left context

    def encode_frames(self, state: np.ndarray, frames: np.ndarray) -> np.ndarray:
        wav = frames.reshape(-1)
        windows = self.frontend.windows(wav, context=state)
        left = state.size
        state[:] = np.concatenate([state, wav])[-left:] if left else state
        return self.rvq.encode(self.normalize(self.frontend.features(windows)))

    # ----------------------------------------------------------------- artifact

    def save(self, model_dir: str | Path) -> Path:
        from safetensors.numpy import save_file

        model_dir = Path(model_dir)
        model_dir.mkdir(parents=True, exist_ok=True)
        save_file(
            {
                "mel_filterbank": self.frontend.filterbank,
                "mean": self.mean,
                "std": self.std,
                "codebooks": self.rvq.codebooks,
            },
            str(model_dir / MODEL_FILE),
            metadata={"format": "robogesture.rvq_mel", "version": "1"},
        )
        (model_dir / MODEL_FILE).chmod(0o644)
        # frame_rate / frame_size / backend are derived, for readers that do not know this class
        record = {
            "backend": "rvq_mel",
            "frame_rate": self.frame_rate,
            "frame_size": self.frame_size,
            **asdict(self.cfg),
        }
        (model_dir / CONFIG_FILE).write_text(json.dumps(record, indent=2) + "\n")
        return model_dir

    @classmethod
    def load(cls, model_dir: str | Path) -> RvqMelTokenizer:
        from safetensors.numpy import load_file

        model_dir = Path(model_dir)
        cfg_path, weights = model_dir / CONFIG_FILE, model_dir / MODEL_FILE
        if not cfg_path.is_file() or not weights.is_file():
            raise FileNotFoundError(
                f"rvq_mel tokenizer artifact not found in {model_dir} (expected {CONFIG_FILE} and {MODEL_FILE}; "
                "train one with `robogesture train-tokenizer`)"
            )
        known = {f.name for f in fields(RvqMelConfig)}
        cfg = RvqMelConfig(**{k: v for k, v in json.loads(cfg_path.read_text()).items() if k in known})
        t = load_file(str(weights))
        return cls(cfg, t["mel_filterbank"], t["mean"], t["std"], t["codebooks"])
