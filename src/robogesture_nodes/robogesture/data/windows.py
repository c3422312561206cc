"""Training windows of one split of one corpus, memory resident, gathered into batches.

A window is (utterance, chunk k) for every chunk of every utterance of the split. What it holds,
and where each field comes from:

- ``codes`` / ``code_pad``: the window of chunk k cut from the utterance's whole-utterance codes
  (:mod:`robogesture.data.target_cache`) with :func:`robogesture.models.aligner.chunk_code_window`,
  the rule the streaming :class:`~robogesture.models.inference.AlignerStage` uses, so a training
  window is exactly the window the aligner sees on the robot. Code frames before the utterance
  start (and any past its end) are padding: code 0 and ``code_pad`` True.
- ``motion``: the H history frames and the T current frames in config/robot.yaml joint order;
  history before the utterance start is the first frame repeated (like ``WindowDataset``: the
  robot stands still before it speaks), and ``history_valid`` is None (no extra masking).
- ``beat`` (T, 2): the beat target of the chunk's frames (:mod:`robogesture.data.beat_target`).
- ``frame_class`` (the corpus' per-frame labels), ``semantic_mask`` (frames inside the
  utterance's semantic intervals ``[start_frame, end_frame)``), ``label`` (the corpus'
  ``chunk_labels[k]``: the majority non-zero class of the chunk if it covers >= chunk/3 frames,
  else 0; recomputed with the pipeline's own rule when an index lacks it).
- ``keyword``: per code frame, the class of the trigger word spoken there (:func:`keyword_frames`).
- ``template``: the gesture-template track of the chunk's frames (stage 2 with template input).
- ``source``: the index of the window's corpus in the names of ``train.sources``.

Everything lives in flat arrays per (corpus, split), and a batch is a handful of vectorised gathers.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np
import torch

from robogesture.data.corpus import Corpus
from robogesture.data.target_cache import UtteranceTargets
from robogesture.models.aligner import chunk_code_window
from robogesture.models.batch import GestureBatch
from robogesture.models.config import AlignerConfig
from robogesture.models.templates import TemplateBank, utterance_track


class WindowSource:
    """All chunk windows of one split of one corpus, memory resident; ``source(epoch)`` yields batches.

    Window ``w`` = (utterance, chunk k) for every chunk of every utterance of the split. Training
    sources (``fixed_order=False``) visit the windows in a permutation drawn from (seed, source
    index, epoch) and drop the last partial batch; validation sources use one permutation for every
    epoch and keep the last partial batch (every window once).
    """

    def __init__(
        self,
        name: str,
        corpus: Corpus,
        targets: UtteranceTargets,
        split: str,
        cfg: AlignerConfig,
        joint_order: np.ndarray,
        batch_size: int,
        seed: int = 0,
        source_index: int = 0,
        source_names: Sequence[str] = (),
        fixed_order: bool = False,
        templates: TemplateBank | None = None,
    ) -> None:
        self.name = name
        self.cfg = cfg
        self.batch_size = int(batch_size)
        self.seed = int(seed)
        self.source_index = int(source_index)
        self.source_names = tuple(source_names) or (name,)
        self.fixed_order = fixed_order
        self.split = split
        position = {uid: i for i, uid in enumerate(targets.ids)}
        self.entries = corpus.split(split)
        T, H = cfg.chunk_frames, cfg.history_frames
        L = cfg.window_frames
        motion, labels, sem, beat, codes, keyword, tracks = [], [], [], [], [], [], []
        f_off, n_frames, c_off, n_codes, w_utt, w_chunk, w_label = [0], [], [0], [], [], [], []
        for u, e in enumerate(self.entries):
            i = position[e["id"]]
            m = corpus.motion(e)[:, joint_order]
            lab = corpus.labels(e)
            n = len(m)
            mask = np.zeros(n, dtype=bool)
            for g in e.get("semantic", []):
                mask[int(g["start_frame"]) : int(g["end_frame"])] = True
            chunk_labels = e.get("chunk_labels")
            if chunk_labels is None or len(chunk_labels) != n // T:
                from robogesture.data.blending import chunk_labels as majority

                chunk_labels = majority(lab, T)
            motion.append(m)
            labels.append(lab)
            sem.append(mask)
            beat.append(targets.utterance_beat(i))
            c = targets.utterance_codes(i)
            codes.append(c)
            keyword.append(keyword_frames(e, len(c), cfg.frame_rate))
            if templates is not None:
                tracks.append(utterance_track(e.get("semantic", []), n, templates))
            f_off.append(f_off[-1] + n)
            n_frames.append(n)
            c_off.append(c_off[-1] + len(c))
            n_codes.append(len(c))
            chunks = n // T
            w_utt.extend([u] * chunks)
            w_chunk.extend(range(chunks))
            w_label.extend(int(x) for x in chunk_labels[:chunks])
        D = len(joint_order)
        self.motion = np.ascontiguousarray(np.concatenate(motion) if motion else np.zeros((0, D), np.float32))
        self.labels = np.concatenate(labels).astype(np.int64) if labels else np.zeros(0, np.int64)
        self.semantic = np.concatenate(sem) if sem else np.zeros(0, bool)
        self.beat = np.concatenate(beat).astype(np.float32) if beat else np.zeros((0, 2), np.float32)
        self.codes = np.concatenate(codes) if codes else np.zeros((0, cfg.num_codebooks), np.int16)
        self.keyword = np.concatenate(keyword) if keyword else np.zeros(0, np.int16)
        self.template = (np.concatenate(tracks) if tracks else np.zeros((0, 3), np.int32)) if templates else None
        self.f_off = np.asarray(f_off[:-1], np.int64)
        self.n_frames = np.asarray(n_frames, np.int64)
        self.c_off = np.asarray(c_off[:-1], np.int64)
        self.n_codes = np.asarray(n_codes, np.int64)
        self.w_utt = np.asarray(w_utt, np.int64)
        self.w_chunk = np.asarray(w_chunk, np.int64)
        self.w_label = np.asarray(w_label, np.int64)
        starts = []
        for k in range(int(self.w_chunk.max()) + 1 if len(self.w_chunk) else 0):
            i0, i1, _ = chunk_code_window(cfg, k)
            if i1 - i0 != L:
                raise ValueError(f"chunk {k}: code window of {i1 - i0} frames, the aligner expects {L}")
            starts.append(i0)
        self.w_code_start = np.asarray(starts, np.int64)[self.w_chunk] if starts else np.zeros(0, np.int64)
        if not np.isfinite(self.motion).all():
            raise ValueError(f"{corpus.root} ({split}): the motion contains NaN/Inf (corrupt corpus)")
        self._t_cur = np.arange(T)
        self._t_win = np.arange(H + T) - H
        self._l_win = np.arange(L)
        self._by_key = {(self.entries[u]["id"], int(k)): w for w, (u, k) in enumerate(zip(self.w_utt, self.w_chunk))}

    @property
    def num_windows(self) -> int:
        return len(self.w_utt)

    @property
    def seconds(self) -> float:
        return float(self.n_frames.sum()) / self.cfg.fps

    def __len__(self) -> int:
        n, b = self.num_windows, self.batch_size
        if n == 0:
            return 0
        return math.ceil(n / b) if self.fixed_order else max(n // b, 1)

    def order(self, epoch: int) -> np.ndarray:
        rng = np.random.default_rng((self.seed, self.source_index, 0 if self.fixed_order else int(epoch) + 1))
        return rng.permutation(self.num_windows)

    def __call__(self, epoch: int) -> Iterator[GestureBatch]:
        order = self.order(epoch)
        b = self.batch_size
        for i in range(len(self)):
            yield self.batch(order[i * b : (i + 1) * b])

    def window_index(self, utterance_id: str, chunk: int) -> int:
        """The window number of (utterance, chunk); KeyError if the split has no such window."""
        return self._by_key[(utterance_id, int(chunk))]

    def arrays(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """The numpy fields (batch first) of windows ``rows``; vectorised gathers only."""
        rows = np.asarray(rows, dtype=np.int64)
        T = self.cfg.chunk_frames
        u, k = self.w_utt[rows], self.w_chunk[rows]
        base = self.f_off[u][:, None]
        frames = k[:, None] * T + self._t_win[None]  # utterance frames of history + chunk (< 0: padding)
        motion = self.motion[base + np.maximum(frames, 0)]
        cur = base + k[:, None] * T + self._t_cur[None]
        idx = self.w_code_start[rows][:, None] + self._l_win[None]  # utterance code frames of the window
        n = self.n_codes[u][:, None]
        pad = (idx < 0) | (idx >= n)
        codes = self.codes[self.c_off[u][:, None] + np.clip(idx, 0, np.maximum(n - 1, 0))].astype(np.int64)
        codes[pad] = 0
        keyword = self.keyword[self.c_off[u][:, None] + np.clip(idx, 0, np.maximum(n - 1, 0))].astype(np.int64)
        keyword[pad] = -1
        return {
            "codes": codes,
            "code_pad": pad,
            "motion": motion,
            "beat": self.beat[cur],
            "frame_class": self.labels[cur],
            "semantic_mask": self.semantic[cur],
            "label": self.w_label[rows],
            "source": np.full(len(rows), self.source_index, np.int64),
            "keyword": keyword,
            "template": None if self.template is None else self.template[cur].astype(np.int64),
        }

    def batch(self, rows: np.ndarray) -> GestureBatch:
        a = self.arrays(rows)
        return GestureBatch(
            codes=torch.from_numpy(a["codes"]),
            motion=torch.from_numpy(a["motion"]),
            beat=torch.from_numpy(a["beat"]),
            frame_class=torch.from_numpy(a["frame_class"]),
            semantic_mask=torch.from_numpy(a["semantic_mask"]),
            label=torch.from_numpy(a["label"]),
            code_pad=torch.from_numpy(a["code_pad"]),
            history_valid=None,
            source=torch.from_numpy(a["source"]),
            keyword=torch.from_numpy(a["keyword"]),
            template=None if a["template"] is None else torch.from_numpy(a["template"]),
            source_names=self.source_names,
        )


def keyword_frames(entry: Mapping[str, Any], num_codes: int, frame_rate: float) -> np.ndarray:
    """Per code frame of an utterance: the class id of the trigger word spoken there (0 elsewhere).

    Code frame ``i`` covers ``[i / frame_rate, (i + 1) / frame_rate)``; a frame gets a gesture's
    class when it overlaps the gesture's ``[keyword_start, keyword_end)`` (the tagged trigger word's
    TTS times). The aligner's auxiliary keyword-spotting loss learns from these.
    """
    out = np.zeros(num_codes, np.int16)
    for g in entry.get("semantic", []):
        if "keyword_start" not in g or "keyword_end" not in g:
            continue
        i0 = max(int(math.floor(float(g["keyword_start"]) * frame_rate)), 0)
        i1 = min(int(math.ceil(float(g["keyword_end"]) * frame_rate)), num_codes)
        out[i0:i1] = int(g["class_id"])
    return out
