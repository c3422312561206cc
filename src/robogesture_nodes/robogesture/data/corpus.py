"""The corpus on disk: safetensors shards + a JSONL index, and a random-access window loader.

Layout of a corpus folder (docs/DATA.md has the full field list)::

    meta.json                 corpus kind, seed, command, fps, sample rate, joint names, class
                              ids <-> names / families, settings split table, statistics
    index.jsonl               one JSON object per utterance (id, split, shard, offsets, text,
                              words with times, emotion, voice and prosody, seed, semantic
                              intervals, chunk labels, collision frames before/after ...)
    failures.jsonl            one JSON object per rejected utterance (index, stage, error)
    shards/shard_00000.safetensors
        audio   int16   (total_samples,)      16 kHz mono, utterances concatenated
        motion  float32 (total_frames, 41)    30 fps, config joint order
        labels  int16   (total_frames,)       per-frame semantic class id (0 = none)

An utterance's audio is ``audio[audio_offset : audio_offset + num_samples]`` and its motion
``motion[frame_offset : frame_offset + num_frames]``; every utterance is a whole number of chunks
(``num_samples == num_frames / fps * sample_rate``), so chunk k of the motion and second k of the
audio line up exactly. Shards are memory-mapped (the safetensors header gives each tensor's byte
range), so reading a 3 s window touches only those bytes.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1
_DTYPES = {"I16": np.int16, "F32": np.float32, "F16": np.float16, "I32": np.int32, "U8": np.uint8}


@dataclass
class Sample:
    """One synthesized utterance as produced by the pipeline (before writing)."""

    id: str
    audio: np.ndarray  # int16 (num_samples,)
    motion: np.ndarray  # float32 (num_frames, D)
    labels: np.ndarray  # int16 (num_frames,)
    meta: dict


def audio_to_int16(x: np.ndarray) -> np.ndarray:
    return np.clip(np.round(np.asarray(x, dtype=np.float64) * 32767.0), -32768, 32767).astype(np.int16)


class CorpusWriter:
    """Append samples; writes a shard every ``shard_size`` samples, then the index and meta."""

    def __init__(self, root: str | Path, meta: dict, shard_size: int = 100) -> None:
        self.root = Path(root)
        (self.root / "shards").mkdir(parents=True, exist_ok=True)
        for stale in ("index.jsonl", "failures.jsonl", "meta.json"):
            (self.root / stale).unlink(missing_ok=True)
        for old in (self.root / "shards").glob("shard_*.safetensors"):
            old.unlink()
        self.meta = dict(meta)
        self.shard_size = int(shard_size)
        self._buf: list[Sample] = []
        self._shard = 0
        self._index = open(self.root / "index.jsonl", "w")
        self._fail = open(self.root / "failures.jsonl", "w")
        self.count = 0

    def add(self, sample: Sample) -> None:
        self._buf.append(sample)
        if len(self._buf) >= self.shard_size:
            self._flush()

    def add_failure(self, record: dict) -> None:
        self._fail.write(json.dumps(record) + "\n")

    def _flush(self) -> None:
        if not self._buf:
            return
        from safetensors.numpy import save_file

        name = f"shard_{self._shard:05d}.safetensors"
        audio = np.concatenate([s.audio for s in self._buf]).astype(np.int16)
        motion = np.concatenate([s.motion for s in self._buf]).astype(np.float32)
        labels = np.concatenate([s.labels for s in self._buf]).astype(np.int16)
        a_off = f_off = 0
        for s in self._buf:
            entry = dict(s.meta)
            entry.update(
                id=s.id,
                shard=name,
                audio_offset=a_off,
                num_samples=int(len(s.audio)),
                frame_offset=f_off,
                num_frames=int(len(s.motion)),
            )
            self._index.write(json.dumps(entry) + "\n")
            a_off += len(s.audio)
            f_off += len(s.motion)
        tmp = self.root / "shards" / (name + ".tmp")
        arrays = {"audio": audio, "motion": motion, "labels": labels}
        # safetensors writes the raw buffer: a non-C-contiguous array would be stored scrambled
        arrays = {k: np.ascontiguousarray(v) for k, v in arrays.items()}
        save_file(arrays, str(tmp), metadata={"format": str(FORMAT_VERSION)})
        tmp.replace(self.root / "shards" / name)
        self._index.flush()
        self.count += len(self._buf)
        self._buf.clear()
        self._shard += 1

    def close(self, stats: dict | None = None) -> Path:
        self._flush()
        self._index.close()
        self._fail.close()
        meta = dict(self.meta)
        meta["format_version"] = FORMAT_VERSION
        meta["num_utterances"] = self.count
        meta["num_shards"] = self._shard
        if stats is not None:
            meta["stats"] = stats
        (self.root / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
        return self.root


def _map_safetensors(path: Path) -> dict[str, np.ndarray]:
    """Memory-map every tensor of a safetensors file (read-only)."""
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(n))
    base = 8 + n
    out = {}
    for key, info in header.items():
        if key == "__metadata__":
            continue
        dtype = _DTYPES[info["dtype"]]
        start, end = info["data_offsets"]
        count = (end - start) // np.dtype(dtype).itemsize
        arr = np.memmap(path, dtype=dtype, mode="r", offset=base + start, shape=(count,))
        out[key] = arr.reshape(info["shape"]) if info["shape"] else arr
    return out


@dataclass
class LoadedSample:
    entry: dict
    audio: np.ndarray  # float32 in [-1, 1]
    motion: np.ndarray  # float32 (n, D)
    labels: np.ndarray  # int64 (n,)


class Corpus:
    """Read access to a corpus folder (index in memory, shards memory-mapped on demand)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        meta_path = self.root / "meta.json"
        if not meta_path.is_file():
            raise FileNotFoundError(f"{self.root} is not a corpus (no meta.json; was synthesis finished?)")
        self.meta = json.loads(meta_path.read_text())
        if self.meta.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"{self.root}: corpus format {self.meta.get('format_version')} != {FORMAT_VERSION}")
        with open(self.root / "index.jsonl") as f:
            self.entries = [json.loads(line) for line in f if line.strip()]
        self.by_id = {e["id"]: e for e in self.entries}
        self.fps = int(self.meta["fps"])
        self.sample_rate = int(self.meta["sample_rate"])
        self.chunk = int(self.meta["chunk"])
        self._shards: dict[str, dict[str, np.ndarray]] = {}

    def __len__(self) -> int:
        return len(self.entries)

    def split(self, name: str | None) -> list[dict]:
        return [e for e in self.entries if name is None or e["split"] == name]

    def _tensors(self, shard: str) -> dict[str, np.ndarray]:
        if shard not in self._shards:
            self._shards[shard] = _map_safetensors(self.root / "shards" / shard)
        return self._shards[shard]

    def entry(self, key: str | int) -> dict:
        if isinstance(key, int):
            return self.entries[key]
        try:
            return self.by_id[key]
        except KeyError:
            raise KeyError(f"no sample {key!r} in {self.root}") from None

    def audio(self, entry: dict, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Samples [start, stop) of an utterance's audio as float32."""
        stop = entry["num_samples"] if stop is None else stop
        t = self._tensors(entry["shard"])["audio"]
        a = entry["audio_offset"]
        return np.asarray(t[a + start : a + stop], dtype=np.float32) / 32767.0

    def motion(self, entry: dict, start: int = 0, stop: int | None = None) -> np.ndarray:
        stop = entry["num_frames"] if stop is None else stop
        t = self._tensors(entry["shard"])["motion"]
        f = entry["frame_offset"]
        return np.asarray(t[f + start : f + stop], dtype=np.float32)

    def labels(self, entry: dict, start: int = 0, stop: int | None = None) -> np.ndarray:
        stop = entry["num_frames"] if stop is None else stop
        t = self._tensors(entry["shard"])["labels"]
        f = entry["frame_offset"]
        return np.asarray(t[f + start : f + stop], dtype=np.int64)

    def load(self, key: str | int) -> LoadedSample:
        e = self.entry(key)
        return LoadedSample(e, self.audio(e), self.motion(e), self.labels(e))

    def class_name(self, class_id: int) -> str:
        return self.meta["classes"]["names"][int(class_id)]


class WindowDataset:
    """Random-access training windows: ``window_chunks`` chunks of audio and motion (default 3 s).

    Window ``i`` is (utterance, chunk k): the *current* chunk k plus the ``window_chunks - 1``
    chunks before it, aligned to chunk boundaries. Windows whose history reaches before the
    utterance start are padded (audio zeros, motion = the first frame, labels 0) and say so in
    ``valid`` (per frame) and ``history_valid``. Item fields: ``audio`` (window_chunks * sr,)
    float32, ``motion`` (window_chunks * chunk, D) float32, ``labels`` (same frames,) int64,
    ``valid`` bool per frame, ``chunk_label`` (the current chunk's class), ``chunk_labels``
    (window_chunks,), ``history_valid``, ``id``, ``chunk``, ``source`` (corpus kind).
    Works as a PyTorch map-style dataset (``len`` and integer indexing; no torch import).
    """

    def __init__(
        self, corpus: Corpus | str | Path, split: str | None = "train", window_chunks: int = 3, pad_history: bool = True
    ) -> None:
        self.corpus = corpus if isinstance(corpus, Corpus) else Corpus(corpus)
        if window_chunks < 1:
            raise ValueError("window_chunks must be >= 1")
        self.window_chunks = window_chunks
        self.entries = self.corpus.split(split)
        c = self.corpus
        self.frames_per_chunk = c.chunk
        self.samples_per_chunk = int(round(c.chunk / c.fps * c.sample_rate))
        self.index: list[tuple[int, int]] = []
        for i, e in enumerate(self.entries):
            n_chunks = e["num_frames"] // c.chunk
            first = 0 if pad_history else window_chunks - 1
            self.index.extend((i, k) for k in range(first, n_chunks))

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> dict:
        if not -len(self.index) <= i < len(self.index):
            raise IndexError(f"window {i} out of range ({len(self.index)})")
        ui, k = self.index[i]
        e = self.entries[ui]
        c, W = self.corpus, self.window_chunks
        fpc, spc = self.frames_per_chunk, self.samples_per_chunk
        first_chunk = k - (W - 1)
        pad = max(0, -first_chunk)
        f0, f1 = max(0, first_chunk) * fpc, (k + 1) * fpc
        a0, a1 = max(0, first_chunk) * spc, (k + 1) * spc
        audio = c.audio(e, a0, a1)
        motion = c.motion(e, f0, f1)
        labels = c.labels(e, f0, f1)
        if pad:
            audio = np.concatenate([np.zeros(pad * spc, np.float32), audio])
            motion = np.concatenate([np.repeat(motion[:1], pad * fpc, axis=0), motion])
            labels = np.concatenate([np.zeros(pad * fpc, np.int64), labels])
        valid = np.ones(W * fpc, dtype=bool)
        valid[: pad * fpc] = False
        cl = e["chunk_labels"]
        chunk_labels = np.array([cl[j] if 0 <= j < len(cl) else 0 for j in range(first_chunk, k + 1)], dtype=np.int64)
        return {
            "audio": audio,
            "motion": motion,
            "labels": labels,
            "valid": valid,
            "chunk_label": int(chunk_labels[-1]),
            "chunk_labels": chunk_labels,
            "history_valid": pad == 0,
            "id": e["id"],
            "chunk": k,
            "source": c.meta.get("kind", ""),
        }


def load_sample_for_render(spec: str):
    """``DIR/ID`` -> (motion (N, D), fps, (audio, sr), per-frame labels) for ``robogesture render --sample``."""
    path = Path(spec)
    root, sid = path.parent, path.name
    corpus = Corpus(root)
    s = corpus.load(sid)
    e = s.entry
    words = e.get("words", [])
    labels = []
    for f, cid in enumerate(s.labels):
        t = f / corpus.fps
        spoken = [w for w, a, b in words if a <= t < b + 0.05]
        word = spoken[-1] if spoken else ""
        cls = corpus.class_name(cid) if cid else ""
        text = f"{e['id']}  t={t:5.2f}s  {('[' + cls + ']') if cls else ''}  {word}"
        labels.append(text)
    return s.motion.astype(np.float64), corpus.fps, (s.audio, corpus.sample_rate), labels
