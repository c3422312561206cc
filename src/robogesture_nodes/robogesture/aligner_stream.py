"""The aligner node's stream logic (ROS-free): token messages -> one features chunk per motion chunk.

:class:`AlignerStream` runs :class:`robogesture.models.inference.AlignerStage` on the stream of
AudioTokens messages, each given as its utterance id, seq, stamp, codes and end flag:

1. **Utterances** (:class:`robogesture.utterance.UtteranceTracker`): a new ``utterance_id`` (a
   node that joins one in flight names its rest ``<id>~join<seq>``) or any message after an
   ``end_of_utterance`` resets the stage, after flushing a previous utterance that never ended;
   within an utterance a seq that does not increase is rejected (``out_of_order``).
2. **Gaps** (:class:`robogesture.utterance.FrameTimeline`): a message that starts before the
   frames already received is rejected (``overlap``); a gap of whole token frames (a lost or
   rejected message) is bridged by holding the last code frame, so the codes stay on the audio
   timeline; a gap longer than ``max_gap_s`` ends the utterance and starts a new one from that
   message (``restarts``).
3. **Output** (:class:`ChunkOut`, handed to ``emit`` as soon as it exists): chunk k is stamped with
   the audio time of its motion frame 0 (the utterance's first frame + k T / fps). At the end of
   the utterance the partial last chunk is flushed (padded as the stage pads it) and carries
   ``end_of_utterance``; when the utterance ended on a chunk boundary in an earlier message, an
   empty end marker (``features`` None) at the next chunk index says the utterance is over.
4. **Text semantics** (:class:`TextSteering`): where the words of the speech are known, a chunk's
   class distribution comes from the gesture library's trigger phrases at their word times
   (``text``), or that mixed with the semantic head (``fused``); unknown speech keeps the head.

Set-up helpers for the node: :func:`setup_aligner` (the checkpoint, its stage, labels and text
steering from the node's parameters: :class:`AlignerSetup`), :func:`token_codes` (a message's codes
checked against the checkpoint's tokenizer geometry), :func:`expected_tokenizer` and
:func:`class_labels`. :class:`AlignerDiagnostics` is the node's /diagnostics report: ERROR for
messages whose tokenizer does not fit the aligner and for processing errors, WARN for other
dropped messages and held (missing) token frames, each since the last report.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robogesture.config_files import read_document
from robogesture.diagnostics import ERROR, OK, WARN, Rejections, SinceLastReport, Status
from robogesture.dialogue.text_semantics import MODES, TextSemantics, fuse
from robogesture.models.checkpoint import WEIGHTS, file_sha256, load_aligner, read_config, resolve_checkpoint
from robogesture.models.config import AlignerConfig
from robogesture.models.inference import AlignerFeatures, AlignerStage, thread_choice
from robogesture.node_params import AlignerParams
from robogesture.timing import RollingStats
from robogesture.utterance import FrameTimeline, InputRejected, UtteranceTracker, base_id

# reasons for ignoring an AudioTokens message that mean the tokenizer does not fit the model
SPEC_REASONS = ("tokenizer", "num_codebooks", "frame_rate", "code_range")
Warn = Callable[[str], None]


def _ignore(_: str) -> None:
    pass


# ---------------------------------------------------------------------------------------------- set-up
def open_aligner(ckpt: Path, threads: int, topk: int, lookahead_s: float, runtime: str) -> tuple[AlignerStage, dict]:
    """The stage of the checkpoint at ``ckpt`` (``lookahead_s`` < 0: as trained) and its meta;
    ValueError when it cannot be loaded."""
    try:
        meta = read_config(ckpt, "aligner").get("meta") or {}
        aligner = load_aligner(ckpt)
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as exc:
        raise ValueError(f"parameter checkpoint: cannot load the aligner from {ckpt}: {exc}") from None
    return AlignerStage(aligner, max(threads, 1), topk, lookahead_s if lookahead_s >= 0 else None, runtime), meta


def token_codes(
    cfg: AlignerConfig,
    expected_tokenizer: str,
    tokenizer: str,
    num_codebooks: int,
    frame_rate: float,
    frames: int,
    codes,
) -> np.ndarray:
    """A message's codes as (frames, K) int64, or :class:`InputRejected` when they do not fit the
    aligner: tokenizer name (when one is expected), codebooks, frame rate, size, code range."""
    if expected_tokenizer and tokenizer != expected_tokenizer:
        raise InputRejected("tokenizer", f"tokenizer {tokenizer!r}, the aligner expects {expected_tokenizer!r}")
    if int(num_codebooks) != cfg.num_codebooks:
        raise InputRejected("num_codebooks", f"{num_codebooks} codebooks, the aligner expects {cfg.num_codebooks}")
    if not (math.isfinite(frame_rate) and abs(float(frame_rate) - cfg.frame_rate) < 1e-3):
        raise InputRejected("frame_rate", f"frame rate {frame_rate:g} Hz, the aligner expects {cfg.frame_rate:g} Hz")
    codes = np.asarray(codes, dtype=np.int64)
    if codes.size != int(frames) * cfg.num_codebooks:
        raise InputRejected("shape", f"{codes.size} codes for {frames} frames x {cfg.num_codebooks} codebooks")
    if codes.size and (codes.min() < 0 or codes.max() >= cfg.codebook_size):
        raise InputRejected("code_range", f"codes outside [0, {cfg.codebook_size})")
    return codes.reshape(int(frames), cfg.num_codebooks)


def expected_tokenizer(meta: dict, cfg: AlignerConfig, warn: Warn = _ignore) -> str:
    """The tokenizer the checkpoint was trained on: its meta, else the configured one
    (config/tokenizer.yaml) if its geometry fits the aligner; "" = names are not checked."""
    tok = meta.get("tokenizer")
    if isinstance(tok, dict):
        tok = tok.get("name") or tok.get("backend")
    if isinstance(tok, str) and tok:
        return tok
    try:
        from robogesture.audio.tokenizer import tokenizer_spec

        spec = tokenizer_spec()
    except (OSError, ValueError, KeyError, ImportError) as exc:
        warn(f"cannot read the configured tokenizer ({exc}); tokenizer names are not checked")
        return ""
    if (spec.num_codebooks, spec.codebook_size) == (cfg.num_codebooks, cfg.codebook_size) and abs(
        spec.frame_rate - cfg.frame_rate
    ) < 1e-6:
        return spec.name
    warn(
        f"config/tokenizer.yaml ({spec.name}: {spec.num_codebooks} x {spec.codebook_size} at "
        f"{spec.frame_rate:g} Hz) does not fit this aligner ({cfg.num_codebooks} x {cfg.codebook_size} at "
        f"{cfg.frame_rate:g} Hz): its tokens will be rejected"
    )
    return ""


def class_names_from(data: object) -> list[str] | None:
    """Class names by id (0 = none) from a corpus meta / checkpoint meta mapping or a plain list."""
    if isinstance(data, dict):
        data = data.get("classes", data)
        if isinstance(data, dict):
            data = data.get("names")
    if isinstance(data, list) and data and all(isinstance(n, str) for n in data):
        return list(data)
    return None


def class_labels(meta: dict, labels_path: str, cfg: AlignerConfig, warn: Warn = _ignore) -> tuple[list[str], str]:
    """``num_outputs`` class names by id and where they came from: the checkpoint's
    ``meta.classes.names``, else the ``labels_path`` file (a corpus meta.json or a JSON/YAML list;
    ValueError if unreadable), else the gesture library (ids 1..N in sorted name order, as the
    corpus numbers them; when it has at most ``num_classes`` classes), else ``class_<id>``."""
    n = cfg.num_outputs
    names = class_names_from(meta)
    source = "checkpoint"
    if names is None and labels_path:
        path = Path(labels_path).expanduser()
        try:
            names = class_names_from(read_document(path)[0])
        except ValueError as exc:
            raise ValueError(f"parameter labels: cannot read class names from {path}: {exc}") from None
        if names is None:
            raise ValueError(f"parameter labels: {path} holds no class names (classes.names or a list)")
        source = str(path)
    if names is None:
        try:
            from robogesture.gestures.library import load_library

            lib = load_library()
            if len(lib) <= cfg.num_classes:
                names, source = ["none", *lib.names], "gesture library"
        except Exception as exc:  # noqa: BLE001 - labels are informative; ids still flow
            warn(f"gesture library unavailable for labels: {exc}")
    if names is None:
        return ["none"] + [f"class_{i}" for i in range(1, n)], "ids"
    if len(names) > n:
        warn(f"{len(names)} class names for {n} outputs ({source}): the extra names are unused")
    return names[:n] + [f"class_{i}" for i in range(len(names), n)], source


@dataclass
class AlignerSetup:
    """What the aligner node runs with (:func:`setup_aligner`)."""

    checkpoint: Path
    checkpoint_sha: str  # of its weights, the first 16 hex digits
    stage: AlignerStage
    tokenizer: str  # the tokenizer its messages must name ("": not checked)
    labels: list[str]  # class names by id
    labels_source: str
    steering: TextSteering | None  # semantics text / fused
    semantics: str
    threads_measured_ms: dict[int, float]  # threads 0: the calibration's medians

    @property
    def lookahead_trained(self) -> bool:
        return abs(self.stage.cfg.lookahead_s - self.stage.lookahead_s) < 1e-6

    def summary(self) -> str:
        """The start-up log line."""
        c, stage = self.stage.cfg, self.stage
        return (
            f"aligner: {self.checkpoint} (sha256 {self.checkpoint_sha}), tokenizer {self.tokenizer or '?'} "
            f"{c.num_codebooks} x {c.codebook_size} at {c.frame_rate:g} Hz, window {c.window_frames} frames, "
            f"chunk {c.chunk_frames} frames, lookahead {stage.lookahead_s:g} s, labels from {self.labels_source}, "
            f"{stage.num_threads} thread(s) on {stage.runtime} ({thread_choice(self.threads_measured_ms)}), "
            f"semantics {self.semantics}"
        )

    def lookahead_warning(self) -> str | None:
        """What to warn about a lookahead the aligner was not trained with (None: trained with it)."""
        if self.lookahead_trained:
            return None
        return (
            f"lookahead_s {self.stage.lookahead_s:g} but the aligner was trained with {self.stage.cfg.lookahead_s:g}: "
            "its features are off its training distribution"
        )

    def info(self) -> dict[str, object]:
        """The set-up's /diagnostics values."""
        stage = self.stage
        return {
            "checkpoint": str(self.checkpoint),
            "checkpoint_sha256": self.checkpoint_sha,
            "tokenizer_expected": self.tokenizer or "?",
            "num_codebooks": stage.cfg.num_codebooks,
            "frame_rate": stage.cfg.frame_rate,
            "lookahead_s": stage.lookahead_s,
            "runtime": stage.runtime,
            "threads": stage.num_threads,
            "threads_choice": thread_choice(self.threads_measured_ms),
            "lookahead_trained": self.lookahead_trained,
            "labels_source": self.labels_source,
            "semantics": self.semantics,
        }


def setup_aligner(p: AlignerParams, warn: Warn = _ignore) -> AlignerSetup:
    """The checkpoint ``p.checkpoint`` names, its stage (threads 0: calibrated here), the tokenizer its
    messages must name, its labels and, for semantics text / fused, the text steering over the gesture
    library; ValueError for a checkpoint or labels file that cannot be read. ``warn`` says what is
    only doubtful (a configured tokenizer that does not fit, extra class names)."""
    ckpt = resolve_checkpoint(p.checkpoint, "aligner")
    stage, meta = open_aligner(ckpt, p.threads, p.topk, p.lookahead_s, p.runtime)
    c = stage.cfg
    measured = stage.calibrate_threads() if p.threads == 0 else {}
    sha = file_sha256(ckpt / WEIGHTS)[:16]
    tokenizer = p.tokenizer or expected_tokenizer(meta, c, warn)
    labels, labels_source = class_labels(meta, p.labels, c, warn)
    steering = None
    if p.semantics != "audio":
        from robogesture.gestures.library import load_library

        class_ids = {n: i for i, n in enumerate(labels) if i > 0}
        text = TextSemantics(load_library(), class_ids, c.fps, c.chunk_frames, p.text_lead_s)
        steering = TextSteering(text, p.semantics, class_ids, p.text_weight, stage.topk)
    return AlignerSetup(ckpt, sha, stage, tokenizer, labels, labels_source, steering, p.semantics, measured)


# ---------------------------------------------------------------------------------------------- text
class TextSteering:
    """Semantics text / fused: a chunk's class distribution from the known words (module doc, 4)."""

    def __init__(self, text: TextSemantics, mode: str, class_ids: dict[str, int], weight: float, topk: int) -> None:
        if mode not in MODES or mode == "audio":
            raise ValueError(f"text steering needs semantics text or fused, got {mode!r}")
        if not 0.0 <= weight <= 1.0:
            raise ValueError(f"text_weight must be in [0, 1], got {weight!r}")
        self.text, self.mode, self.class_ids, self.weight, self.topk = text, mode, class_ids, float(weight), int(topk)
        self.stats = {"text_chunks": 0, "text_gesture_chunks": 0}

    def add_event(self, event: dict) -> tuple[str, list] | None:
        """A speaker event (/dialogue/speech): the words of a start or sentence event are added;
        returns (utterance id, the gestures they call for), None for other events, ValueError
        (TypeError) for a malformed one."""
        if event.get("event") not in ("start", "sentence") or "words" not in event:
            return None
        utt = event.get("audio_utterance_id")
        if not isinstance(utt, str) or not utt or not isinstance(event["words"], list):
            raise ValueError("a sentence event needs audio_utterance_id and a words list")
        utt = base_id(utt)  # as the stream looks them up (a reply ahead of real time: <id>~ahead<ms>)
        return utt, self.text.add_sentence(utt, event["words"])

    def steer(self, f: AlignerFeatures, utterance_id: str, t0: float) -> None:
        """Replace the class distribution of chunk ``f`` (motion frame 0 at audio time ``t0``) of this
        utterance where its words are known; otherwise leave it."""
        utt = base_id(utterance_id)
        if not self.text.known(utt):
            return
        cands = self.text.chunk_classes(utt, t0)
        p = fuse(self.mode, cands, self.class_ids, f.probs, self.weight)
        order = np.argsort(-p, kind="stable")[: len(f.topk_ids) or self.topk]
        f.probs = p
        f.class_id, f.confidence = int(order[0]), float(p[order[0]])
        f.topk_ids, f.topk_probs = order.astype(np.int32), p[order].astype(np.float32)
        self.stats["text_chunks"] += 1
        self.stats["text_gesture_chunks"] += int(bool(cands))


# ---------------------------------------------------------------------------------------------- stream
@dataclass
class ChunkOut:
    """One /gesture/features message: chunk ``chunk_seq`` of ``utterance_id`` (features None: an
    empty end-of-utterance marker)."""

    utterance_id: str
    chunk_seq: int
    stamp: float  # audio time of the chunk's motion frame 0
    features: AlignerFeatures | None
    end_of_utterance: bool
    waited_for: float  # audio time the chunk waited for (its end + the lookahead)


class AlignerStream:
    """The stage on a stream of token messages (module doc). ``emit(out)`` publishes each chunk;
    ``clock()`` (s) stamps an utterance whose messages carry no stamp; ``warn`` logs a restart."""

    def __init__(
        self,
        stage: AlignerStage,
        emit: Callable[[ChunkOut], None],
        clock: Callable[[], float],
        max_gap_s: float = 1.0,
        steering: TextSteering | None = None,
        warn: Warn = _ignore,
    ) -> None:
        self.stage, self.emit, self.clock, self.steering, self.warn = stage, emit, clock, steering, warn
        cfg = stage.cfg
        self.chunk_s = cfg.chunk_frames / cfg.fps
        self.tracker = UtteranceTracker()
        self.timeline = FrameTimeline(cfg.frame_rate, max_gap_s)
        self.published_k = -1  # last chunk index emitted in this utterance
        self.stats = {"frames": 0, "chunks_published": 0, "markers_published": 0, "gap_frames": 0, "restarts": 0}
        self.aligner_ms = RollingStats(100)  # stage time per emitted chunk
        self.audio_lag_ms = RollingStats(100)  # clock() once emitted - the audio time the chunk waited for

    @property
    def utterances(self) -> int:
        return self.tracker.stats["utterances"]

    def push(self, utterance_id: str, seq: int, stamp: float, codes: np.ndarray, end_of_utterance: bool) -> None:
        """One message: ``codes`` (frames, K) whose first frame has audio time ``stamp`` (0: unknown).
        Raises InputRejected (out_of_order, overlap) without changing anything."""
        arrival = self.tracker.arrive(utterance_id, seq)
        self.tracker.check_order(arrival)
        new, missing = arrival.new, 0
        if not new:
            missing = self.timeline.missing(stamp)
            if self.timeline.too_long(missing):  # end what was heard, go on as a new utterance from here
                self.stats["restarts"] += 1
                self.warn(
                    f"{arrival.utterance_id!r}: {missing / self.timeline.frame_rate:.2f} s of token frames "
                    f"missing before seq {seq} (max_gap_s {self.timeline.max_gap_s:g}): utterance ended "
                    "and restarted"
                )
                self.finish()
                new, missing = True, 0
        if new:
            if not self.tracker.ended:  # the previous utterance never ended: flush what it has
                self.finish()
            self.stage.reset()
            self.tracker.start(arrival)
            self.timeline.start(stamp if stamp > 0 else self.clock())
            self.published_k = -1
        codes, held = self.timeline.append(codes, missing)
        self.stats["gap_frames"] += held
        self.tracker.accept(arrival, False)
        feats: list[AlignerFeatures] = []
        if len(codes):
            self.stats["frames"] += len(codes)
            t = time.perf_counter()
            feats = self.stage.push(codes)
            self._timed(feats, t)
        if end_of_utterance:
            self.finish(feats)
        else:
            for f in feats:
                self._emit(f)

    def finish(self, pending: list[AlignerFeatures] | None = None) -> None:
        """End of utterance: emit ``pending`` and the flushed partial chunk, the last one flagged;
        an empty marker when the utterance ended on a chunk boundary in an earlier message."""
        pending = list(pending or [])
        t = time.perf_counter()
        tail = self.stage.flush()
        self._timed(tail, t)
        if pending and not tail:
            pending[-1].end_of_utterance = True
        for f in pending + tail:
            self._emit(f)
        self.tracker.end()
        if not (pending or tail) and self.published_k >= 0:
            k = self.published_k + 1
            self.emit(ChunkOut(self._utt, k, self._stamp(k), None, True, self._stamp(k)))
            self.stats["markers_published"] += 1

    def abort(self) -> None:
        """The stage's state is unknown (a processing error): the next message starts afresh."""
        self.tracker.end()

    @property
    def _utt(self) -> str:
        return self.tracker.utterance_id or ""

    def _stamp(self, k: int) -> float:
        return self.timeline.t0 + k * self.chunk_s

    def _timed(self, feats: list[AlignerFeatures], t_start: float) -> None:
        if feats:
            ms = (time.perf_counter() - t_start) * 1e3 / len(feats)
            for _ in feats:
                self.aligner_ms.add(ms)

    def _emit(self, f: AlignerFeatures) -> None:
        k = f.chunk_index
        if self.steering is not None:
            self.steering.steer(f, self._utt, self._stamp(k))
        waited_for = self._stamp(k + 1) + self.stage.lookahead_s
        self.published_k = k
        self.stats["chunks_published"] += 1
        self.emit(ChunkOut(self._utt, k, self._stamp(k), f, bool(f.end_of_utterance), waited_for))
        self.audio_lag_ms.add((self.clock() - waited_for) * 1e3)


# ---------------------------------------------------------------------------------------------- diagnostics
class AlignerDiagnostics:
    """The aligner node's /diagnostics report (module doc): the messages it got (``stats``: the node
    counts ``messages`` and ``word_sentences``), what it ignored, the stream's and the set-up's figures."""

    def __init__(self, stream: AlignerStream, setup: AlignerSetup) -> None:
        self.stream, self.setup = stream, setup
        self.stats = {"messages": 0, "rejected": 0, "processing_errors": 0, "word_sentences": 0, "words_rejected": 0}
        self.rejections = Rejections()
        self._since = SinceLastReport("rejected", "spec", "gap_frames", "processing_errors")

    def reject(self, reason: str, detail: str, seq: int, utterance_id: str) -> str:
        """An AudioTokens message ignored: what to log."""
        self.stats["rejected"] += 1
        return self.rejections.add(reason, f"seq {seq} ({utterance_id!r}): {reason}: {detail}")

    def processing_error(self, seq: int, utterance_id: str, exc: Exception) -> str:
        """A message the stage failed on (the stream is aborted): what to log."""
        self.stats["processing_errors"] += 1
        self.rejections.last = f"seq {seq} ({utterance_id!r}): processing error: {exc!r}"
        return self.rejections.last

    def words_rejected(self, exc: Exception) -> str:
        """A /dialogue/speech event whose words could not be used: what to log."""
        self.stats["words_rejected"] += 1
        self.rejections.last = f"/dialogue/speech words ignored: {exc}"
        return self.rejections.last

    def status(self) -> Status:
        st = self.stream
        s = {
            **self.stats,
            **st.stats,
            "utterances": st.utterances,
            **(st.steering.stats if st.steering else {"text_chunks": 0, "text_gesture_chunks": 0}),
        }
        spec = self.rejections.of(SPEC_REASONS)
        ms, lag = st.aligner_ms.summary(), st.audio_lag_ms.summary()
        values: dict[str, object] = {
            **s,
            "joined_utterances": st.tracker.joins,
            "last_reject": self.rejections.last,
            "rejected_by_reason": self.rejections.summary(),
            "aligner_ms_median": ms["median"],
            "aligner_ms_p99": ms["p99"],
            "audio_lag_ms_median": lag["median"],
            "audio_lag_ms_p99": lag["p99"],
            "utterance_id": st.tracker.utterance_id or "",
            **self.setup.info(),
        }
        new = self._since.update({**s, "spec": spec})
        if new["spec"] > 0:
            return ERROR, f"{new['spec']} AudioTokens ignored: tokenizer does not fit the aligner", values
        if new["processing_errors"] > 0:
            return ERROR, "processing failed on AudioTokens (utterance restarted)", values
        if new["rejected"] or new["gap_frames"]:
            parts = [f"{new['rejected']} AudioTokens dropped"] if new["rejected"] else []
            parts += [f"{new['gap_frames']} missing token frame(s) held"] if new["gap_frames"] else []
            return WARN, ", ".join(parts) + " since the last report", values
        busy = st.tracker.in_progress
        return OK, ("streaming " + busy) if busy is not None else "idle: waiting for /audio/tokens", values
