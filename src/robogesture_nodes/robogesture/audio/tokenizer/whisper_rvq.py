"""``whisper_rvq``: semantic codebooks from whisper-base's encoder + the acoustic codebooks of rvq_mel.

Mimi's first codebook is distilled from a self-supervised speech model (WavLM) so that it carries
what was said rather than who said it; its other codebooks carry the acoustics. This backend
builds the same hierarchy from what this environment has:

- codebooks ``0 .. S-1`` (semantic): a residual k-means over the 512-d encoder states of
  whisper-base (the weights shipped on PyPI, see ``robogesture.dialogue.asr``; CTranslate2, int8).
  Whisper's encoder is bidirectional, so it runs in blocks: every ``hop_frames`` token frames (1 s)
  it encodes the last ``window_frames`` (3 s) of the utterance's audio and the states of the block's
  newest ``hop_frames`` frames are quantised. Blocks start at the utterance's first frame, so with
  the aligner's 1 s chunks a block completes exactly when a chunk does: the semantic codes cost the
  encoder's compute (~20 ms per block on this CPU), not extra latency, for chunked consumers.
- codebooks ``S .. K-1`` (acoustic): the first ``K - S`` codebooks of the rvq_mel tokenizer
  (causal log-mel, coarse to fine), frame by frame, held back until their block is complete.

Streaming equals offline by construction: ``encode`` runs the same block procedure over the clip.
Codes come out one block at a time (``block_frames``); the streaming encoder's ``flush`` emits the
last partial block. Trained by ``robogesture train-tokenizer --backend whisper_rvq`` on TTS speech
that is not the gesture corpus (``robogesture.audio.tokenizer_training.whisper_rvq``).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .base import Tokenizer, TokenizerSpec
from .rvq_mel import RvqMelTokenizer

MODEL_FILE = "model.safetensors"
CONFIG_FILE = "config.json"
FEATURE_DIM = 512  # whisper-base d_model


@dataclass
class WhisperRvqConfig:
    semantic_codebooks: int = 3
    acoustic_codebooks: int = 5
    codebook_size: int = 256
    hop_frames: int = 50  # token frames per block (1 s at 50 Hz)
    window_frames: int = 150  # audio the encoder sees per block (3 s)
    acoustic_model_dir: str = "../tokenizer_rvq"  # relative to this model's folder, or absolute
    compute_type: str = "int8"
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.semantic_codebooks < 1 or self.acoustic_codebooks < 1:
            raise ValueError("need at least one semantic and one acoustic codebook")
        if not 1 <= self.hop_frames <= self.window_frames <= 1500:
            raise ValueError(
                f"need 1 <= hop_frames <= window_frames <= 1500, got {self.hop_frames}, {self.window_frames}"
            )


class WhisperEncoder:
    """whisper-base's encoder states (50 Hz, 512-d) of a short clip: the semantic front end."""

    def __init__(self, compute_type: str = "int8", threads: int = 1) -> None:
        from faster_whisper import WhisperModel

        from ...dialogue.asr import whisper_base_dir

        self.model = WhisperModel(
            str(whisper_base_dir()), device="cpu", compute_type=compute_type, cpu_threads=max(1, int(threads))
        )
        self.features = self.model.feature_extractor

    def __call__(self, wav: np.ndarray, frame_size: int) -> np.ndarray:
        """States ``(n, 512)`` for ``wav`` of ``n`` whole token frames (2 mel frames each)."""
        n = wav.size // frame_size
        mel = np.ascontiguousarray(self.features(wav[: n * frame_size])[:, : 2 * n], dtype=np.float32)
        return np.asarray(self.model.encode(mel), dtype=np.float32)[0, :n]


def quantize(books: np.ndarray, z: np.ndarray, norms: np.ndarray | None = None) -> np.ndarray:
    """Residual VQ codes ``(n, stages)`` of ``z`` ``(n, dim)``: nearest entry per stage by squared distance.

    ``norms``: the squared entry norms ``(stages, size)`` (computed when not given).
    """
    norms = (books * books).sum(axis=2) if norms is None else norms
    r = np.array(z, dtype=np.float32, copy=True)
    codes = np.zeros((len(r), len(books)), np.int32)
    for s, cb in enumerate(books):
        c = np.argmin(norms[s][None, :] - 2.0 * (r @ cb.T), axis=1)  # |r|^2 is the same for every entry
        codes[:, s] = c
        r -= cb[c]
    return codes


def block_states(encoder: WhisperEncoder, wav: np.ndarray, frame_size: int, hop: int, window: int) -> np.ndarray:
    """Encoder states ``(n, 512)`` of a clip's ``n`` whole frames, computed block by block as the
    streaming tokenizer does: block ``b`` (frames ``[b hop, (b + 1) hop)``, the last one partial) is
    encoded within the ``window`` frames that end with it."""
    n = wav.size // frame_size
    out = []
    for end in range(hop, n + hop, hop):
        end = min(end, n)
        m = end - (end - 1) // hop * hop
        start = max(0, end - window)
        out.append(encoder(wav[start * frame_size : end * frame_size], frame_size)[-m:])
    return np.concatenate(out) if out else np.zeros((0, FEATURE_DIM), np.float32)


@dataclass
class _State:
    acoustic: np.ndarray  # rvq_mel's streaming state
    audio: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))  # the last window's samples
    codes: list = field(default_factory=list)  # acoustic codes of the block in progress
    pending: int = 0  # frames of the block in progress


class WhisperRvqTokenizer(Tokenizer):
    """Semantic codebooks (whisper-base states, in blocks) + acoustic codebooks (rvq_mel): the module docstring."""

    def __init__(
        self,
        cfg: WhisperRvqConfig,
        semantic_books: np.ndarray,
        acoustic: RvqMelTokenizer,
        encoder: WhisperEncoder | None = None,
        threads: int = 1,
    ) -> None:
        S, C = cfg.semantic_codebooks, cfg.codebook_size
        if semantic_books.shape != (S, C, FEATURE_DIM):
            raise ValueError(f"semantic codebooks shape {semantic_books.shape} != {(S, C, FEATURE_DIM)}")
        if acoustic.codebook_size != C or acoustic.num_codebooks < cfg.acoustic_codebooks:
            raise ValueError(
                f"the acoustic tokenizer has {acoustic.num_codebooks} x {acoustic.codebook_size} codebooks; "
                f"need >= {cfg.acoustic_codebooks} x {C}"
            )
        self.cfg = cfg
        self.semantic_books = np.ascontiguousarray(semantic_books, dtype=np.float32)
        self._norms = (self.semantic_books**2).sum(axis=2)
        self.acoustic = acoustic
        self.encoder = encoder or WhisperEncoder(cfg.compute_type, threads)
        K = S + cfg.acoustic_codebooks
        self.spec = TokenizerSpec("whisper_rvq", acoustic.sample_rate, acoustic.frame_size, K, C)

    @property
    def block_frames(self) -> int:
        return self.cfg.hop_frames

    # ----------------------------------------------------------------- Tokenizer
    def new_state(self) -> _State:
        return _State(acoustic=self.acoustic.new_state())

    def encode_frames(self, state: _State, frames: np.ndarray) -> np.ndarray:
        cfg, fs = self.cfg, self.frame_size
        acoustic = self.acoustic.encode_frames(state.acoustic, frames)[:, : cfg.acoustic_codebooks]
        out, i, n = [], 0, len(frames)
        while i < n:
            take = min(n - i, cfg.hop_frames - state.pending)
            wav = frames[i : i + take].reshape(-1)
            state.audio = np.concatenate([state.audio, wav])[-cfg.window_frames * fs :]
            state.codes.append(acoustic[i : i + take])
            state.pending += take
            i += take
            if state.pending == cfg.hop_frames:
                out.append(self._emit(state))
        return np.concatenate(out) if out else np.zeros((0, self.num_codebooks), np.int32)

    def flush_state(self, state: _State) -> np.ndarray:
        return self._emit(state) if state.pending else np.zeros((0, self.num_codebooks), np.int32)

    def _emit(self, state: _State) -> np.ndarray:
        m = state.pending
        states = self.encoder(state.audio, self.frame_size)[-m:]
        codes = np.concatenate(
            [quantize(self.semantic_books, states, self._norms), np.concatenate(state.codes)], axis=1
        )
        state.codes, state.pending = [], 0
        return codes.astype(np.int32)

    def _encode_offline(self, wav: np.ndarray) -> np.ndarray:
        state = self.new_state()
        frames = wav.reshape(-1, self.frame_size)
        return np.concatenate([self.encode_frames(state, frames), self.flush_state(state)])

    def semantic_states(self, wav: np.ndarray) -> np.ndarray:
        """The encoder states the semantic codebooks quantise, block by block as streaming sees them."""
        return block_states(self.encoder, wav, self.frame_size, self.cfg.hop_frames, self.cfg.window_frames)

    # ----------------------------------------------------------------- artifact
    def save(self, model_dir: str | Path) -> Path:
        from safetensors.numpy import save_file

        model_dir = Path(model_dir)
        model_dir.mkdir(parents=True, exist_ok=True)
        save_file(
            {"semantic_codebooks": self.semantic_books},
            str(model_dir / MODEL_FILE),
            metadata={"format": "robogesture.whisper_rvq", "version": "1"},
        )
        record = {
            "backend": "whisper_rvq",
            "sample_rate": self.sample_rate,
            "frame_rate": self.frame_rate,
            "frame_size": self.frame_size,
            "num_codebooks": self.num_codebooks,
            **asdict(self.cfg),
        }
        (model_dir / CONFIG_FILE).write_text(json.dumps(record, indent=2) + "\n")
        return model_dir

    @staticmethod
    def read_config(model_dir: str | Path) -> WhisperRvqConfig:
        path = Path(model_dir) / CONFIG_FILE
        if not path.is_file() or not (Path(model_dir) / MODEL_FILE).is_file():
            raise FileNotFoundError(
                f"whisper_rvq tokenizer artifact not found in {model_dir} (expected {CONFIG_FILE} and {MODEL_FILE}; "
                "train one with `robogesture train-tokenizer --backend whisper_rvq`)"
            )
        known = set(WhisperRvqConfig.__dataclass_fields__)
        return WhisperRvqConfig(**{k: v for k, v in json.loads(path.read_text()).items() if k in known})

    @classmethod
    def load(cls, model_dir: str | Path, threads: int = 1) -> WhisperRvqTokenizer:
        from safetensors.numpy import load_file

        model_dir = Path(model_dir)
        cfg = cls.read_config(model_dir)
        acoustic_dir = Path(cfg.acoustic_model_dir)
        if not acoustic_dir.is_absolute():
            acoustic_dir = (model_dir / acoustic_dir).resolve()
        books = load_file(str(model_dir / MODEL_FILE))["semantic_codebooks"]
        return cls(cfg, books, RvqMelTokenizer.load(acoustic_dir), threads=threads)
