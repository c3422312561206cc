"""The listener node's stream logic (ROS-free): audio -> endpointed utterances -> recognized text.

:class:`ListenerStream` endpoints the audio it is fed (:meth:`ListenerStream.feed`, from a source
thread or the node's executor: :class:`robogesture.dialogue.endpoint.StreamEndpointer` resamples it
to 16 kHz and endpoints it on its own timeline) and recognizes each utterance in a worker thread
(:meth:`ListenerStream.start`), so the audio intake never waits for the recognizer:

- **Queue.** At most ``max_queued`` utterances wait for the recognizer; one more is dropped and
  counted (``dropped_segments``).
- **Results.** Utterance ``n`` (counted from 1 over the recognized ones) is ``user#<n>``. Recognized
  with status ``ok`` or ``unintelligible`` (the responder asks again) it goes to ``publish`` as the
  /dialogue/utterance payload; silence, noise and too-short sounds (``no_speech``) are logged and
  counted, not published. A recognizer error is counted (``asr_errors``) and logged; listening
  goes on.
- **Speculation** (the endpointer's ``speculate_s``): a ``speculative`` segment (the utterance so
  far, after a short pause) is recognized at once and its transcript kept; when the utterance's
  final segment has the same speech span (:attr:`Segment.key`: no voice since), that transcript is
  used instead of a second recognition (``speculative_used``), so recognition overlaps ``T_idle``;
  otherwise it is dropped (``speculative_wasted``). A speculative segment that is still queued when
  a newer one (or the final) comes is skipped unrecognized.
- **Own speech.** With ``mute_own_speech``, audio that starts before the robot's own reply stops
  playing (:meth:`ListenerStream.heard_speaker`: the speaker's ``speaking_until`` on
  /dialogue/speech) is not listened to.
- **Report** (:meth:`ListenerStream.status`): ERROR once the audio source failed, WARN after
  recognizer errors or dropped utterances.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections import deque
from collections.abc import Callable

import numpy as np

from robogesture.audio.source_runner import SourceRunner, TopicIntake
from robogesture.diagnostics import ERROR, OK, WARN, Status
from robogesture.dialogue.asr import Transcript
from robogesture.dialogue.endpoint import Endpointer, Segment, StreamEndpointer
from robogesture.timing import summarize_ms
from robogesture.worker import StepWorker

logger = logging.getLogger(__name__)


def utterance_payload(uid: str, seg: Segment, tr: Transcript, t_asr_start: float, now: float) -> dict:
    """The /dialogue/utterance payload of a recognized utterance (times on the audio clock)."""
    return {
        "utterance_id": uid,
        "text": tr.text,
        "status": tr.status,
        "t_speech_start": seg.t_speech_start,
        "t_speech_end": seg.t_speech_end,
        "t_endpoint": seg.t_endpoint,
        "t_asr_start": t_asr_start,
        "t_published": now,
        "audio_s": seg.seconds,
        "voiced_s": seg.voiced_s,
        "asr_s": tr.compute_s,
        "avg_logprob": tr.avg_logprob,
        "no_speech_prob": tr.no_speech_prob,
        "endpoint_reason": seg.reason,
    }


class ListenerStream(StepWorker):
    """Endpointing and recognition (module doc). ``recognizer.transcribe(samples, sample_rate)``
    returns a :class:`~robogesture.dialogue.asr.Transcript` (a SpeechRecognizer); ``publish(payload)``
    sends an utterance; ``now()`` is the audio clock (the node's ROS clock); ``log``: info / error
    (rclpy's or Python's logger)."""

    THREAD_NAME = "asr"

    def __init__(
        self,
        endpointer: Endpointer,
        recognizer,
        publish: Callable[[dict], None],
        now: Callable[[], float],
        mute_own_speech: bool = False,
        log=None,
        max_queued: int = 8,
    ) -> None:
        self.endpointer, self.asr, self.publish, self.now, self.log = (
            endpointer,
            recognizer,
            publish,
            now,
            log or logger,
        )
        self.speaking_until = 0.0  # the robot's own reply plays until then
        muted = (lambda t0: t0 < self.speaking_until) if mute_own_speech else None
        self.stream = StreamEndpointer(endpointer, now, muted=muted)
        self.lock = threading.Lock()  # the endpointer is fed from the source thread or the executor
        self.counts = {
            "published": 0,
            "unintelligible": 0,
            "no_speech": 0,
            "asr_errors": 0,
            "dropped_segments": 0,
            "failed_chunks": 0,  # counted by the node: audio messages it failed on
            "speculative": 0,  # speculative segments recognized
            "speculative_used": 0,  # ... whose transcript became the utterance's
            "speculative_wasted": 0,  # ... that speech went on after (or superseded before recognition)
        }
        self._spec: tuple[tuple[float, float], Transcript, float] | None = None  # (key, transcript, t_asr_start)
        self.asr_ms: deque[float] = deque(maxlen=200)
        self.last_text = ""
        self.recognizing = False  # the worker is transcribing an utterance
        self._segments: queue.Queue = queue.Queue(maxsize=max(1, int(max_queued)))
        self._n_utt = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ audio in (any thread)
    def feed(self, samples: np.ndarray, sample_rate: int, t0: float | None, final: bool = False) -> tuple[bool, int]:
        """Audio whose first sample has audio time ``t0`` (None: right after the previous block);
        ``final`` ends the utterance in progress. Returns (the block was ignored for NaN/Inf, how
        many utterances were dropped because the recognizer is busy)."""
        with self.lock:
            rejected = self.stream.rejected
            segments = self.stream.push(samples, sample_rate, t0, final)
            nonfinite = self.stream.rejected > rejected
        dropped = 0
        for seg in segments:
            try:
                self._segments.put_nowait(seg)
            except queue.Full:
                self.counts["dropped_segments"] += 1
                dropped += 1
        return nonfinite, dropped

    def heard_speaker(self, speaking_until: float) -> None:
        """The robot's own voice plays until ``speaking_until`` (a /dialogue/speech event)."""
        self.speaking_until = max(self.speaking_until, speaking_until)

    # ------------------------------------------------------------------ recognition (worker thread)
    def step(self, timeout: float = 0.1) -> bool:
        """Recognize the next queued utterance, waiting up to ``timeout`` s for one; False if none came."""
        try:
            seg = self._segments.get(timeout=timeout)
        except queue.Empty:
            return False
        if seg.reason == "speculative" and not self._segments.empty():  # already superseded
            self.counts["speculative_wasted"] += 1
            return True
        self.recognizing = True
        try:
            self._recognize(seg)
        except Exception as exc:  # noqa: BLE001 - one bad utterance must not stop listening
            self.counts["asr_errors"] += 1
            self.log.error(f"speech recognition failed: {type(exc).__name__}: {exc}")
        finally:
            self.recognizing = False
        return True

    def _recognize(self, seg: Segment) -> None:
        if seg.reason == "speculative":
            if self._spec is not None:
                self.counts["speculative_wasted"] += 1
            t_start = self.now()
            self._spec = (seg.key, self.asr.transcribe(seg.samples, seg.sample_rate), t_start)
            self.counts["speculative"] += 1
            return
        spec, self._spec = self._spec, None
        if spec is not None and spec[0] == seg.key:
            _, tr, t_start = spec
            self.counts["speculative_used"] += 1
        else:
            self.counts["speculative_wasted"] += int(spec is not None)
            t_start = self.now()
            tr = self.asr.transcribe(seg.samples, seg.sample_rate)
        self.asr_ms.append(tr.compute_s * 1e3)
        self._n_utt += 1
        uid = f"user#{self._n_utt}"
        if tr.status == "no_speech":
            self.counts["no_speech"] += 1
            self.log.info(
                f"{uid}: {seg.voiced_s:.2f} s of sound, no speech recognized "
                f"(no_speech_prob {tr.no_speech_prob:.2f}): no reply"
            )
            return
        self.counts["unintelligible" if tr.status == "unintelligible" else "published"] += 1
        self.last_text = tr.text
        now = self.now()
        self.publish(utterance_payload(uid, seg, tr, t_start, now))
        self.log.info(
            f"{uid} ({tr.status}, {now - seg.t_speech_end:.2f} s after the speech ended, "
            f"ASR {tr.compute_s:.2f} s): {tr.text!r}"
        )

    # ------------------------------------------------------------------ diagnostics
    def status(self, source: str, runner: SourceRunner | None, intake: TopicIntake) -> Status:
        """The report for the node's ``source``, its source ``runner`` (None: the topic source) and
        topic ``intake``."""
        asr = summarize_ms(list(self.asr_ms))
        r, ep = runner, self.endpointer
        state = "listening" if r is None or (source == "mic" and r.state == "streaming") else r.state
        rejected = intake.rejected
        values = {
            "source": source,
            "state": state,
            **self.counts,
            "muted_blocks": self.stream.muted_blocks,
            "rejected_chunks": self.stream.rejected + sum(rejected.values()) + self.counts["failed_chunks"],
            **{f"rejected_{k}": v for k, v in rejected.items()},
            **ep.stats,
            "noise_floor_dbfs": round(ep.noise_dbfs, 1),
            "in_speech": ep.in_speech,
            "asr_ms_median": asr["median"],
            "asr_ms_p99": asr["p99"],
            "queued": self._segments.qsize(),
            "recognizing": self.recognizing,
            "file_t0": r.t0 if r else 0.0,
            "last_text": self.last_text[:120],
        }
        if r is not None and r.error:
            return ERROR, f"audio source failed: {r.error}", values
        if self.counts["asr_errors"] or self.counts["dropped_segments"]:
            return WARN, "recognizer errors or dropped utterances", values
        return OK, f"{source}: {state}", values
