"""The shipped gesture model as the harness sees it: the models package's streaming stages.

:class:`ModelBackend` wraps the tokenizer, :class:`robogesture.models.inference.AlignerStage` and
:class:`~robogesture.models.inference.GeneratorStage` (the same objects the ROS nodes run), so
offline figures describe the robot's behaviour. It offers what the harness needs:

- ``utterance(audio, sr)``: codes, per-chunk aligner features, the generated raw motion (chunk by
  chunk, streaming) and the semantic head's per-chunk probabilities;
- ``generate_chunks(histories, features)``: one chunk per sample from a given past-motion context
  and given aligner features, with the same noise for every call (the eclipse swaps);
- ``grad_norms(samples)``: G_hist / G_audio from ``GestureModel.conditioning_grad_norms`` on a batch
  built from corpus windows.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class UtteranceRun:
    codes: np.ndarray  # (frames, codebooks)
    features: list  # AlignerFeatures per chunk
    raw: np.ndarray  # (chunks * T, D) generated positions before the safety filter
    probs: np.ndarray  # (chunks, num_outputs) semantic head


@dataclass
class ChunkSample:
    """A validation chunk for the eclipse probes: utterance codes and motion, chunk index."""

    codes: np.ndarray
    motion: np.ndarray  # ground-truth motion of the whole utterance
    labels: np.ndarray  # per-frame class ids
    chunk: int
    features: object  # the aligner features of that chunk


def model_tokenizer(aligner_dir: str | Path) -> dict:
    """``{"name", "config"}`` of the tokenizer an exported aligner was trained with ({} if not recorded)."""
    from robogesture.models.checkpoint import read_config

    try:
        meta = read_config(aligner_dir).get("meta") or {}
    except (OSError, ValueError):
        return {}
    tok = meta.get("tokenizer")
    return tok if isinstance(tok, dict) else {}


class ModelBackend:
    """Tokenizer + aligner + generator loaded from ``model_dir`` (holding ``aligner/`` and ``generator/``)."""

    def __init__(self, model_dir: str | Path, tokenizer=None, num_threads: int = 2) -> None:
        from robogesture.models.inference import AlignerStage, GeneratorStage

        model_dir = Path(model_dir)
        for sub in ("aligner", "generator"):
            if not (model_dir / sub / "model.safetensors").is_file():
                raise FileNotFoundError(f"no trained {sub} in {model_dir / sub}")
        self.model_dir = model_dir
        self.aligner = AlignerStage.from_dir(model_dir / "aligner", num_threads=num_threads)
        self.generator = GeneratorStage.from_dir(model_dir / "generator", {"num_threads": num_threads})
        trained_with = model_tokenizer(model_dir / "aligner")
        if tokenizer is None:
            from robogesture.audio.tokenizer import make_tokenizer

            # the tokenizer the aligner was trained with (its export records it), else the configured one
            tokenizer = make_tokenizer(trained_with.get("config") or None)
        self.tokenizer = tokenizer
        if trained_with.get("name") and tokenizer.name != trained_with["name"]:
            raise ValueError(
                f"the aligner in {model_dir} was trained on {trained_with['name']} codes, not {tokenizer.name}"
            )
        a = self.aligner.cfg
        if (tokenizer.num_codebooks, tokenizer.codebook_size) != (a.num_codebooks, a.codebook_size) or abs(
            tokenizer.frame_rate - a.frame_rate
        ) > 1e-6:
            raise ValueError(
                f"tokenizer ({tokenizer.num_codebooks} x {tokenizer.codebook_size} at {tokenizer.frame_rate} Hz) "
                "does not "
                f"fit the aligner ({a.num_codebooks} x {a.codebook_size} at {a.frame_rate} Hz)"
            )
        self._model = None

    class_conditioned = True  # utterance(..., classes=...) conditions on given classes (the oracle)

    @property
    def num_outputs(self) -> int:
        return int(self.aligner.cfg.num_outputs)

    @property
    def chunk_frames(self) -> int:
        return int(self.generator.model.cfg.chunk_frames)

    @property
    def history_frames(self) -> int:
        return int(self.generator.model.cfg.history_frames)

    @property
    def num_joints(self) -> int:
        return int(self.generator.model.cfg.num_joints)

    # ------------------------------------------------------------------ whole utterances
    def codes(self, audio: np.ndarray, sr: int) -> np.ndarray:
        from robogesture.audio.resample import resample

        x = np.asarray(audio, dtype=np.float32)
        if sr != self.tokenizer.sample_rate:
            x = resample(x, sr, self.tokenizer.sample_rate)
        return self.tokenizer.encode(x, pad_end=True)

    def features(self, codes: np.ndarray) -> list:
        self.aligner.reset()
        return self.aligner.push(np.asarray(codes)) + self.aligner.flush()

    def utterance(
        self,
        audio: np.ndarray,
        sr: int,
        utterance_seed: int | None = None,
        classes: np.ndarray | None = None,
        codes: np.ndarray | None = None,
    ) -> UtteranceRun:
        """Generate one utterance; ``utterance_seed`` its noise, ``classes`` per-chunk class ids to
        condition on instead of the semantic head's (the oracle), ``codes`` when already encoded."""
        from robogesture.models.inference import generate_clip

        codes = self.codes(audio, sr) if codes is None else codes
        clip = generate_clip(self.aligner, self.generator, codes, utterance_seed=utterance_seed, classes=classes)
        probs = np.stack([f.probs for f in clip.features]) if clip.features else np.zeros((0, self.num_outputs))
        return UtteranceRun(codes, clip.features, clip.positions.astype(np.float64), probs)

    # ------------------------------------------------------------------ single chunks
    def generate_chunks(self, histories: np.ndarray, features, seeds=None) -> np.ndarray:
        """Chunk outputs (B, T, D) for past motion ``histories`` (B, H, D) and aligner ``features``.

        Sample i draws the noise of chunk 0 of utterance seed ``seeds[i]`` (default: the same noise
        for every sample), so a probe that passes each position's own seed changes only the swapped
        condition between its calls, never the noise.
        """
        out = []
        seeds = [0] * len(features) if seeds is None else [int(x) for x in seeds]
        for hist, feat, seed in zip(np.asarray(histories, dtype=np.float32), features, seeds):
            self.generator.reset(hist, utterance_seed=seed)
            out.append(self.generator.step(dataclasses.replace(feat, chunk_index=0, end_of_utterance=False)).positions)
        return np.stack(out).astype(np.float64)

    # ------------------------------------------------------------------ gradients
    def gesture_model(self):
        """The aligner + generator as one :class:`GestureModel` (for the gradient diagnostic)."""
        if self._model is None:
            from robogesture.models.model import GestureModel

            gen = self.generator.model
            m = GestureModel(self.aligner.model.cfg, gen.cfg, self.generator.joints)
            m.aligner.load_state_dict(self.aligner.model.state_dict())
            m.generator.load_state_dict(gen.state_dict())
            self._model = m.eval()
        return self._model

    def batch(self, samples: list[ChunkSample]):
        """A :class:`GestureBatch` of validation chunks (the beat target is not needed: zeros)."""
        from robogesture.models.aligner import chunk_code_window
        from robogesture.models.batch import GestureBatch

        a = self.aligner.cfg
        T, H = self.chunk_frames, self.history_frames
        rows = []
        for s in samples:
            i0, i1, _ = chunk_code_window(a, s.chunk)
            L = i1 - i0
            codes = np.zeros((L, a.num_codebooks), dtype=np.int64)
            pad = np.ones(L, dtype=bool)
            lo, hi = max(i0, 0), min(i1, len(s.codes))
            if hi > lo:
                codes[lo - i0 : hi - i0] = s.codes[lo:hi]
                pad[lo - i0 : hi - i0] = False
            f0 = s.chunk * T
            labels = s.labels[f0 : f0 + T]
            rows.append(
                {
                    "codes": codes,
                    "code_pad": pad,
                    "motion": s.motion[f0 - H : f0 + T],
                    "beat": np.zeros((T, 2), np.float32),
                    "frame_class": labels,
                    "semantic_mask": labels > 0,
                    "label": int(np.bincount(labels).argmax()),
                    "history_valid": True,
                }
            )
        return GestureBatch.collate(rows)

    def grad_norms(self, samples: list[ChunkSample], seed: int = 0) -> dict[str, float]:
        return self.gesture_model().conditioning_grad_norms(self.batch(samples), seed=seed)
