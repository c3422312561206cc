"""The speaker node's stream logic (ROS-free): replies -> TTS sentence by sentence -> audio blocks on a clock.

:class:`ReplySpeaker` speaks the replies given to :meth:`ReplySpeaker.enqueue`, one at a time in a
thread of its own (:meth:`ReplySpeaker.start`), each through a
:class:`robogesture.dialogue.speech.SentenceStreamer` (Piper's bundled voice or espeak-ng; the
reply's ``tempo`` sets the speaking rate with ``tempo_to_rate``). The node passes its clocks
(:class:`robogesture.audio.source_runner.SourceClock`: its ROS clock is the audio timeline),
``publish`` (an :class:`~robogesture.audio.sources.AudioBlock`: one AudioChunk), ``event`` (a
/dialogue/speech payload) and ``delay_for`` (the playout delay of an utterance that starts at a
time: the mpc_filter's adaptive one). The rules:

- **Timeline.** A reply is one audio utterance (its ``reply_id``, else ``reply@<received time>``).
  Its first block is stamped with the clock's time at which the first sentence's audio is ready
  (or, while the previous reply is still heard, where that one ends plus ``sentence_gap``);
  each block is stamped contiguously after it and released ``lead_s`` before its audio time
  (paced like a live source, never more than a few blocks ahead of the tokenizer's 50-deep topic
  queue). Audio already due (this thread fell behind) goes out in few long blocks (at most 0.5 s
  each), not a burst of short ones that would overrun the subscribers' queues. The next sentence
  follows ``sentence_gap`` after the previous one.
- **Late sentences.** While the next sentence is still being synthesized ``fill_lead_s`` before
  its time, the stream goes on with blocks of silence, as a live microphone would (in one go up to
  the present when this thread fell behind), so a slow sentence never splits the reply's utterance
  (the tokenizer restarts its timeline on a jump over ``max_gap_fill_s``). A sentence that starts
  after such silence, or after its time, is counted (``late_sentences``).
- **Ahead of real time** (``ahead_delay`` > 0; the converse profile's default). The whole reply's
  audio is known before it is heard, so it need not wait for its audio's real-time pace: the
  sentences are synthesized as fast as the TTS can (all ahead, not one), the reply starts once the
  audio made covers ``ahead_min_audio_s`` (what the first chunk needs: its 1 s plus the aligner's
  0.5 s lookahead, which whisper_rvq's 1-s encoder blocks round up to 2 s) or the reply is complete,
  and each block is released as soon as it exists (at most ``ahead_max_s`` ahead of its audio time,
  below the mpc_filter's ``max_lead``). A short first sentence ("Hmm, let me think.") need not wait
  for the next one's synthesis: when a pause of at most ``ahead_first_pause_max_s`` after it covers
  the rest of ``ahead_min_audio_s``, the reply starts with it alone and that pause (silence blocks,
  released at once) before the next sentence. The tokenizer, aligner and generator then work through
  the reply as fast as they can, and the reply needs a playout delay of only what its first chunk's
  compute takes plus a margin: ``ahead_delay`` at first, then what mpc_filter proposes from the
  first chunks it measured (``ahead_proposed``; the TTS starts no next sentence within half that
  delay, so the first chunk has the CPU), which the reply carries in its utterance id
  (``<id>~ahead<ms>``, robogesture.utterance.ahead_id) so that every party plays and times it with
  that delay (the live path's adaptive delay is untouched).
- **End.** The last block carries ``end_of_utterance``; when the last sentence failed or the
  speaker stopped, an empty block ends the utterance.
- **Events.** start (the first sentence spoken), sentence (each next one) and end carry
  ``speaking_until`` (end of the reply's audio + the playout delay + 0.3 s), so the listener does
  not listen to the robot's own voice; start and sentence events also carry the sentence's
  ``words`` (``[word, t_start, t_end]`` on the audio timeline, from the TTS's word times), which the
  aligner's text semantics turns into the gestures the words call for.
- **Queue.** Replies arriving while one is spoken are queued (``max_queue``, oldest dropped); with
  ``interrupt`` a new reply cuts the current one short at the next block (its utterance is ended
  there).
- **Errors.** A sentence that fails to synthesize is skipped (``tts_errors``); a reply that fails
  is counted and logged, and the next one is still spoken. The report (:meth:`ReplySpeaker.status`)
  is ERROR while TTS failed and nothing was spoken yet, WARN once a TTS error happened.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from robogesture.audio.source_runner import SourceClock
from robogesture.audio.sources import AudioBlock
from robogesture.diagnostics import ERROR, OK, WARN, Status
from robogesture.dialogue.speech import SentenceStreamer, SpokenSentence, prosody_for
from robogesture.timing import summarize_ms
from robogesture.utterance import MAX_AHEAD_DELAY_S, ahead_id
from robogesture.worker import StepWorker

logger = logging.getLogger(__name__)
SILENCE_RATE = 22050  # the sample rate of silence before any sentence set one
UNTIL_MARGIN_S = 0.3  # speaking_until: after the audio and the playout delay


@dataclass
class _Utterance:
    """The audio utterance of the reply being spoken: the per-sentence bookkeeping."""

    reply: dict
    uid: str
    recv_mono: float  # when the reply was received (monotonic clock)
    recv_ros: float  # ... and on the audio clock
    seq: int = 0  # blocks published
    t_next: float | None = None  # audio time of the next sentence (None: nothing spoken yet)
    t0: float | None = None  # audio time of the first block
    t_end: float | None = None  # end of the audio published
    ended: bool = False  # the end_of_utterance block went out
    sr: int = SILENCE_RATE  # the last sentence's sample rate (silence is made at it)
    waited: bool = False  # silence filled while the next sentence was synthesized
    tts_first: float = 0.0  # s from receiving the reply to its first audio
    ahead: bool = False  # released ahead of real time (its id carries its own delay)
    out_at: float | None = None  # ahead: when the audio the first chunk needs was all published


class ReplySpeaker(StepWorker):
    """Replies spoken as audio blocks on ``clock`` (module doc). ``sentences(text, engine, voice,
    seed=, **prosody)`` makes the sentence stream of a reply (a SentenceStreamer: a test passes one
    of its own); ``log``: info / warning / error (rclpy's or Python's logger)."""

    THREAD_NAME = "speaker"

    def __init__(
        self,
        publish: Callable[[AudioBlock], None],
        event: Callable[[dict], None],
        clock: SourceClock,
        delay_for: Callable[[float, str], float],
        *,
        engine: str = "piper",
        voice: str | None = None,
        block_s: float = 0.02,
        lead_s: float = 0.1,
        fill_lead_s: float = 0.1,
        sentence_gap: float = 0.15,
        max_queue: int = 2,
        interrupt: bool = False,
        tempo_to_rate: bool = True,
        seed: int = 0,
        ahead_delay: float = 0.0,
        ahead_min_audio_s: float = 2.1,
        ahead_max_s: float = 20.0,
        ahead_first_pause_max_s: float = 1.0,
        ahead_proposed: Callable[[], float | None] = lambda: None,
        sentences: Callable[..., SentenceStreamer] = SentenceStreamer,
        log=None,
    ) -> None:
        self.publish, self.event, self.clock, self.delay_for = publish, event, clock, delay_for
        self.engine, self.voice, self.tempo_to_rate, self.seed = engine, voice, tempo_to_rate, seed
        self.block_s, self.lead_s, self.fill_lead_s, self.sentence_gap = block_s, lead_s, fill_lead_s, sentence_gap
        self.max_queue, self.interrupt, self.sentences, self.log = max_queue, interrupt, sentences, log or logger
        if not (math.isfinite(ahead_delay) and 0 <= ahead_delay <= MAX_AHEAD_DELAY_S):
            raise ValueError(f"ahead_delay must be in [0, {MAX_AHEAD_DELAY_S:g}] s (0 = off), got {ahead_delay!r}")
        self.ahead_delay, self.ahead_min_audio_s, self.ahead_max_s = ahead_delay, ahead_min_audio_s, ahead_max_s
        if not (math.isfinite(ahead_first_pause_max_s) and ahead_first_pause_max_s >= 0):
            raise ValueError(f"ahead_first_pause_max_s must be >= 0 s, got {ahead_first_pause_max_s!r}")
        self.ahead_first_pause_max_s = ahead_first_pause_max_s
        self.ahead_proposed = ahead_proposed
        self.counts = {
            "replies": 0,
            "spoken": 0,
            "sentences": 0,
            "tts_errors": 0,
            "dropped": 0,
            "interrupted": 0,
            "late_sentences": 0,
            "silence_fill_s": 0.0,
            "first_pause_s": 0.0,  # ahead: silence after short first sentences (ahead_first_pause_max_s)
            "bad_input": 0,  # counted by the node: replies it could not read
            "blocks": 0,
        }
        self.first_audio_ms: deque[float] = deque(maxlen=200)
        self.ahead_out_ms: deque[float] = deque(maxlen=200)  # ahead: first audio -> its first chunk's audio all out
        self.state = "idle"
        self.last_error = ""
        self._heard_until: float | None = None  # the last reply's audio end + its playout delay
        self._queue: queue.Queue = queue.Queue()
        self._new_reply = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ control
    def warm_up(self) -> None:
        """Load the voice now (Piper: ~1 s) so the first reply is not slower than the others."""
        from robogesture.audio import tts

        try:
            tts.synthesize("Hello.", engine=self.engine, voice=self.voice)
        except Exception as exc:  # noqa: BLE001 - reported; each reply retries
            self.last_error = f"TTS warm-up failed: {type(exc).__name__}: {exc}"
            self.log.error(self.last_error)

    def enqueue(self, reply: dict) -> None:
        """A reply (a /dialogue/reply payload with its ``text``) to speak after those queued."""
        self.counts["replies"] += 1
        while self._queue.qsize() >= max(1, self.max_queue):
            try:
                self._queue.get_nowait()
                self.counts["dropped"] += 1
            except queue.Empty:
                break
        self._queue.put((reply, self.clock.monotonic(), self.clock.now()))
        if self.interrupt:
            self._new_reply.set()

    def step(self, timeout: float = 0.1) -> bool:
        """Speak the next queued reply, waiting up to ``timeout`` s for one; False if none came."""
        try:
            r, recv_mono, recv_ros = self._queue.get(timeout=timeout)
        except queue.Empty:
            return False
        self._new_reply.clear()
        try:
            self.speak(r, recv_mono, recv_ros)
        except Exception as exc:  # noqa: BLE001 - the next reply must still be spoken
            self.counts["tts_errors"] += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            self.log.error(f"speaking {r.get('reply_id')} failed: {self.last_error}")
        self.state = "idle"
        return True

    # ------------------------------------------------------------------ one reply
    def speak(self, reply: dict, recv_mono: float, recv_ros: float) -> None:
        """Speak ``reply`` (received at ``recv_mono`` on the monotonic clock, ``recv_ros`` on the audio one)."""
        u = _Utterance(reply, str(reply.get("reply_id") or f"reply@{recv_ros:.3f}"), recv_mono, recv_ros)
        prosody = prosody_for(self.engine, float(reply.get("tempo") or 1.0)) if self.tempo_to_rate else {}
        self.state = "synthesizing"
        delay = self.delay_ahead()
        if delay > 0:  # every sentence synthesized as soon as it can be, but none while the first
            # chunk's audio goes through the chain (half the delay: chunk 1's audio is then still early)
            # (a short first sentence counts with the pause it may have after it)
            prosody.update(
                lookahead=1000,
                pause_after_s=self.ahead_min_audio_s,
                pause_s=delay / 2,
                first_credit_s=self.ahead_first_pause_max_s,
            )
        streamer = self.sentences(reply["text"].strip(), self.engine, self.voice, seed=self.seed, **prosody)
        if not streamer.sentences:
            self.log.warning(f"{u.uid}: reply has no words to speak")
            streamer.close()
            return
        try:
            first = self._gather(streamer, u.uid) if delay > 0 else []
            if first:
                u.uid, u.ahead = ahead_id(u.uid, delay), True
            for s in first:
                if not self._sentence(u, s):
                    return
            if first:
                self._first_pause(u)  # a short first sentence alone: a pause covers the rest
            while (s := streamer.get(timeout=0.01)) is not None:
                if s is streamer.WAITING:
                    if self._fill_while_waiting(u):
                        return
                elif s.samples.size == 0:
                    self._skipped(streamer, u.uid)
                elif not self._sentence(u, s):
                    return
        finally:
            streamer.close()
            self._end(u)

    def delay_ahead(self) -> float:
        """The playout delay of the next reply ahead of real time: mpc_filter's proposal (what the
        first chunks measured need, + its margin) once there is one, else ``ahead_delay``; 0: off."""
        if self.ahead_delay <= 0:
            return 0.0
        proposed = self.ahead_proposed()
        return float(proposed) if proposed is not None and 0 < proposed <= MAX_AHEAD_DELAY_S else self.ahead_delay

    def _skipped(self, streamer: SentenceStreamer, uid: str) -> None:
        """A sentence that failed to synthesize (an empty one): counted, logged, skipped."""
        self.counts["tts_errors"] += 1
        self.last_error = streamer.errors[-1] if streamer.errors else "empty sentence"
        self.log.error(f"{uid}: {self.last_error}: sentence skipped")

    def _gather(self, streamer: SentenceStreamer, uid: str) -> list[SpokenSentence]:
        """Ahead of real time: the first sentences, until their audio covers ``ahead_min_audio_s`` or
        the reply is complete (sentences that failed are counted and left out)."""
        out: list[SpokenSentence] = []
        while sum(s.samples.size / s.sample_rate for s in out) < self.ahead_min_audio_s and not self._stop.is_set():
            if len(out) == 1 and self._covered_by_pause(out[0]):
                break
            s = streamer.get(timeout=0.01)
            if s is None:
                break
            if s is streamer.WAITING:
                continue
            if s.samples.size == 0:
                self._skipped(streamer, uid)
                continue
            out.append(s)
        return out

    def _covered_by_pause(self, first: SpokenSentence) -> bool:
        """The first sentence and a pause of at most ``ahead_first_pause_max_s`` after it cover
        ``ahead_min_audio_s``: the reply can start with it alone."""
        seconds = first.samples.size / first.sample_rate
        return not first.last and seconds + self.ahead_first_pause_max_s >= self.ahead_min_audio_s

    def _first_pause(self, u: _Utterance) -> None:
        """Silence after the first sentence up to ``ahead_min_audio_s`` from the reply's start (it
        replaces the sentence gap): the first chunk's audio is all out without the next sentence."""
        if u.ended or u.t0 is None or u.t_end is None or u.t_next is None or u.t_next >= u.t0 + self.ahead_min_audio_s:
            return  # the reply is over, or its sentences cover the first chunk already
        u.t_next = u.t_end
        self._fill_silence(u, u.t0 + self.ahead_min_audio_s, False, counter="first_pause_s")
        u.t_end = u.t_next
        if u.out_at is None:
            u.out_at = self.clock.now()
            self.ahead_out_ms.append((u.out_at - u.t0) * 1e3)

    def _fill_while_waiting(self, u: _Utterance) -> bool:
        """The next sentence is not made yet: once it is due (``fill_lead_s`` ahead), silence up to
        ``fill_lead_s`` ahead of now. True when a newer reply cut the utterance short meanwhile."""
        if u.t_next is None or self.clock.now() < u.t_next - self.fill_lead_s:
            return False
        cut = self._cut()
        self._fill_silence(u, self.clock.now() + self.fill_lead_s, cut)
        u.t_end, u.waited = u.t_next, True
        if cut:
            u.ended = True
            self._interrupted(u)
        return cut

    def _sentence(self, u: _Utterance, s: SpokenSentence) -> bool:
        """Publish sentence ``s`` block by block; False when the reply stops here (stopped, interrupted)."""
        now = self.clock.now()
        if u.t_next is None:
            u.t0 = u.t_next = self._start_time(u, now)
            u.tts_first = self.clock.monotonic() - u.recv_mono
            self.first_audio_ms.append(u.tts_first * 1e3)
            self.state = "speaking"
        elif u.waited or u.t_next < now:
            self.counts["late_sentences"] += 1
            if u.t_next < now:  # silence up to now: a jump in the stamps would split the utterance
                self._fill_silence(u, now, False)
        u.waited = False
        dur, u.sr = s.samples.size / s.sample_rate, s.sample_rate
        self._event(
            u,
            "start" if s.index == 0 or u.seq == 0 else "sentence",
            sentence=s.index,
            text=s.text,
            t_audio_start=u.t_next,
            tts_s=s.synth_s,
            t_reply_received=u.recv_ros,
            tts_first_audio_s=u.tts_first,
            speaking_until=u.t_next + dur + self.delay_for(u.t0, u.uid) + UNTIL_MARGIN_S,
            words=[[w, round(u.t_next + a, 4), round(u.t_next + b, 4)] for w, a, b in s.words],  # on the timeline
        )
        n = max(1, int(round(self.block_s * s.sample_rate)))
        lead = self.ahead_max_s if u.ahead else self.lead_s  # before its audio time a block goes out
        k = 0
        while k < s.samples.size:
            t_block = u.t_next + k / s.sample_rate
            if not self._wait_until(t_block - lead):
                return False
            m = self._catch_up_samples(t_block, n, s.sample_rate, lead)
            cut = self._cut()
            eou = cut or (s.last and k + m >= s.samples.size)
            self._publish(u, s.samples[k : k + m], s.sample_rate, t_block, eou)
            u.t_end = t_block + min(m, s.samples.size - k) / s.sample_rate
            u.ended = u.ended or eou
            if u.ahead and u.out_at is None and u.t_end >= u.t0 + self.ahead_min_audio_s:
                u.out_at = self.clock.now()
                self.ahead_out_ms.append((u.out_at - u.t0) * 1e3)
            k += m
            if cut:
                self._interrupted(u)
                return False
        self.counts["sentences"] += 1
        u.t_end = u.t_next + dur
        u.t_next = u.t_end + self.sentence_gap
        return True

    def _end(self, u: _Utterance) -> None:
        """The utterance is over: ended if no block said so (the last sentence failed or we stopped), the end event."""
        blocks = u.seq
        if blocks and not u.ended:
            self._publish(u, np.zeros(0, np.float32), SILENCE_RATE, 0.0, True)
        if blocks:
            self.counts["spoken"] += 1
            if u.t_end is not None and u.t0 is not None:
                self._heard_until = u.t_end + self.delay_for(u.t0, u.uid)
            until = (u.t_end or self.clock.now()) + self.delay_for(u.t0, u.uid) + UNTIL_MARGIN_S
            self._event(u, "end", t_audio_start=u.t0, t_audio_end=u.t_end, speaking_until=until)
            self.log.info(f"{u.uid} spoken: {blocks} blocks from t={u.t0:.3f}")

    def _start_time(self, u: _Utterance, now: float) -> float:
        """Audio time of a reply's first block: now, or later when the previous reply is still
        heard then (its audio end + its playout delay, + ``sentence_gap``, minus this one's delay):
        a reply released ahead of real time has its audio on the timeline before it is heard, and
        the next reply must not start on top of it."""
        if self._heard_until is None:
            return now
        return max(now, self._heard_until + self.sentence_gap - self.delay_for(now, u.uid))

    # ------------------------------------------------------------------ blocks
    def _cut(self) -> bool:
        return self.interrupt and self._new_reply.is_set()

    def _interrupted(self, u: _Utterance) -> None:
        self.counts["interrupted"] += 1
        self.log.info(f"{u.uid} interrupted by a newer reply")

    def _wait_until(self, t: float) -> bool:
        while not self._stop.is_set():
            remaining = t - self.clock.now()
            if remaining <= 0:
                return True
            self.clock.wait(self._stop, min(remaining, 0.02))
        return False

    def _catch_up_samples(self, t: float, block: int, sr: int, lead: float) -> int:
        """Samples for the block starting at ``t``: one block, or all the whole blocks already due
        ``lead`` ahead of now, at most 0.5 s."""
        due = int((self.clock.now() + lead - t) * sr) // block * block
        return min(max(block, due), max(block, int(0.5 * sr) // block * block))

    def _fill_silence(self, u: _Utterance, until: float, eou: bool, counter: str = "silence_fill_s") -> None:
        """Blocks of silence from ``u.t_next`` to at least ``until`` (at least one block, each <= 0.5 s),
        contiguous on the timeline; the last one ends the utterance when ``eou``; their seconds are
        added to ``counts[counter]``."""
        sr, t = u.sr, u.t_next
        block = max(1, int(round(self.block_s * sr)))
        total = max(block, math.ceil((until - t) * sr / block - 1e-6) * block)
        step = max(block, int(0.5 * sr) // block * block)
        for k in range(0, total, step):
            n = min(step, total - k)
            self._publish(u, np.zeros(n, np.float32), sr, t, eou and k + n >= total)
            t += n / sr
            self.counts[counter] += n / sr
        u.t_next = t

    def _publish(self, u: _Utterance, x: np.ndarray, sr: int, t: float, eou: bool) -> None:
        self.publish(AudioBlock(x, int(sr), t, u.seq, u.uid, bool(eou)))
        u.seq += 1
        self.counts["blocks"] += 1

    def _event(self, u: _Utterance, event: str, **extra) -> None:
        payload = {"reply_id": u.reply.get("reply_id", ""), "audio_utterance_id": u.uid, "event": event}
        self.event({**payload, "t_published": self.clock.now(), **extra})

    # ------------------------------------------------------------------ diagnostics
    def status(self) -> Status:
        f, out = summarize_ms(list(self.first_audio_ms)), summarize_ms(list(self.ahead_out_ms))
        values = {
            "engine": self.engine,
            "state": self.state,
            **self.counts,
            "tts_first_audio_ms_median": f["median"],
            "tts_first_audio_ms_p99": f["p99"],
            "ahead_delay_s": self.ahead_delay,
            "ahead_delay_next_s": self.delay_ahead(),
            "ahead_first_chunk_out_ms_median": out["median"],  # ahead: its audio all published after t0
            "ahead_first_chunk_out_ms_max": round(max(self.ahead_out_ms), 1) if self.ahead_out_ms else "",
            "queued": self._queue.qsize(),
            "last_error": self.last_error,
        }
        if self.last_error and not self.counts["spoken"]:
            return ERROR, self.last_error, values
        if self.counts["tts_errors"]:
            return WARN, f"{self.counts['tts_errors']} TTS error(s); last: {self.last_error}", values
        return OK, f"{self.state}: {self.counts['spoken']} replies spoken", values
