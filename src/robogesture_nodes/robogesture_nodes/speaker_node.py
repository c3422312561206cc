"""speaker: /dialogue/reply -> TTS sentence by sentence -> robogesture_msgs/AudioChunk on /audio/input.

Thin adapter over :class:`robogesture.dialogue.speech.SentenceStreamer` (Piper's bundled voice or
espeak-ng). The tokenizer node (``source: topic``) turns these chunks into the gesture stream and,
with its ``playback`` on, plays them on the speaker ``playout_delay`` after their stamps: the same
delay mpc_filter commands the motion with, so words and gestures stay in sync.

Timeline: a reply is one audio utterance (``reply#N``). Its first block is stamped with the ROS time
at which the first sentence's audio is ready; each block is stamped contiguously after it and
released ``lead_s`` before its audio time (paced like a live source, never more than a few blocks
ahead of the tokenizer's 50-deep topic queue). The next sentence follows ``sentence_gap`` after the
previous one; while it is still being synthesized after that, the stream goes on with blocks of
silence, as a live microphone would (in one go up to the present when this thread fell behind), so
a slow sentence never splits the reply's utterance (the tokenizer restarts its timeline on a jump
over ``max_gap_fill_s``). The last block carries
``end_of_utterance``. Events on /dialogue/speech (start,
sentence, end) carry ``speaking_until`` (end of the reply's audio + ``playout_delay``), so the
listener does not listen to the robot's own voice; start and sentence events also carry the
sentence's ``words`` (``[word, t_start, t_end]`` on the audio timeline, from the TTS's word times),
which the aligner's text semantics turns into the gestures the words call for.

Replies arriving while one is spoken are queued (``max_queue``, oldest dropped); with ``interrupt``
a new reply cuts the current one short at the next block (its utterance is ended there).
Parameters: :class:`robogesture.node_params.SpeakerParams` (config/speaker.yaml).
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections import deque

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from robogesture.dialogue.speech import SentenceStreamer, prosody_for
from robogesture.node_params import SpeakerParams
from robogesture.timing import summarize_ms
from robogesture_msgs.msg import AudioChunk
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import ERROR, OK, WARN, DiagnosticsPublisher, now_sec, pub_qos, run_node, to_stamp
from robogesture_nodes.params import NodeParams
from robogesture_nodes.pipeline_timing import PlayoutDelayFollower


class SpeakerNode(Node):
    def __init__(self) -> None:
        super().__init__("speaker")
        prm = NodeParams(self, SpeakerParams).values
        self.engine, self.voice, self.tempo_to_rate = prm.tts_engine, prm.tts_voice or None, prm.tempo_to_rate
        self.output_topic, self.block_s, self.lead_s = prm.output_topic, prm.block_s, prm.lead_s
        self.fill_lead_s, self.sentence_gap, self.playout_delay = prm.fill_lead_s, prm.sentence_gap, prm.playout_delay
        self.delays = PlayoutDelayFollower(self, self.playout_delay)  # the mpc_filter's adaptive delay
        self.max_queue, self.interrupt, self.seed = prm.max_queue, prm.interrupt, prm.seed

        self.audio_pub = self.create_publisher(AudioChunk, self.output_topic, pub_qos("/audio/chunk"))
        self.event_pub = self.create_publisher(String, dt.SPEECH, dt.QOS_DIALOGUE)
        self.create_subscription(String, dt.REPLY, self._on_reply, dt.QOS_DIALOGUE)
        self.counts = {
            "replies": 0,
            "spoken": 0,
            "sentences": 0,
            "tts_errors": 0,
            "dropped": 0,
            "interrupted": 0,
            "late_sentences": 0,
            "silence_fill_s": 0.0,
            "bad_input": 0,
            "blocks": 0,
        }
        self.first_audio_ms: deque[float] = deque(maxlen=200)
        self.state = "idle"
        self.last_error = ""
        self._queue: queue.Queue = queue.Queue()
        self._new_reply = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="speaker", daemon=True)
        self._thread.start()
        self._warm_up()
        self.diagnostics = DiagnosticsPublisher(self, self._status, prm.diagnostics_period)
        self.get_logger().info(f"speaker: {self.engine} -> {self.output_topic}, playout delay {self.playout_delay} s")

    def _warm_up(self) -> None:
        """Load the voice now (Piper: ~1 s) so the first reply is not slower than the others."""
        from robogesture.audio import tts

        try:
            tts.synthesize("Hello.", engine=self.engine, voice=self.voice)
        except Exception as exc:  # noqa: BLE001 - reported; each reply retries
            self.last_error = f"TTS warm-up failed: {type(exc).__name__}: {exc}"
            self.get_logger().error(self.last_error)

    def _on_reply(self, msg: String) -> None:
        try:
            r = dt.from_msg(msg)
            if not isinstance(r.get("text"), str):
                raise ValueError("reply has no text")
        except ValueError as exc:
            self.counts["bad_input"] += 1
            self.get_logger().warn(f"reply ignored: {exc}", throttle_duration_sec=2.0)
            return
        self.counts["replies"] += 1
        while self._queue.qsize() >= max(1, self.max_queue):
            try:
                self._queue.get_nowait()
                self.counts["dropped"] += 1
            except queue.Empty:
                break
        self._queue.put((r, time.monotonic(), now_sec(self)))
        if self.interrupt:
            self._new_reply.set()

    # ------------------------------------------------------------------ worker
    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                r, recv_mono, recv_ros = self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
            self._new_reply.clear()
            try:
                self._speak(r, recv_mono, recv_ros)
            except Exception as exc:  # noqa: BLE001 - the next reply must still be spoken
                self.counts["tts_errors"] += 1
                self.last_error = f"{type(exc).__name__}: {exc}"
                self.get_logger().error(f"speaking {r.get('reply_id')} failed: {self.last_error}")
            self.state = "idle"

    def _event(self, r: dict, uid: str, event: str, **extra) -> None:
        self.event_pub.publish(
            dt.to_msg(
                {
                    "reply_id": r.get("reply_id", ""),
                    "audio_utterance_id": uid,
                    "event": event,
                    "t_published": now_sec(self),
                    **extra,
                }
            )
        )

    def _wait_until(self, t: float) -> bool:
        while not self._stop.is_set():
            remaining = t - now_sec(self)
            if remaining <= 0:
                return True
            self._stop.wait(min(remaining, 0.02))
        return False

    def _speak(self, r: dict, recv_mono: float, recv_ros: float) -> None:
        text = r["text"].strip()
        uid = str(r.get("reply_id") or f"reply@{recv_ros:.3f}")
        prosody = prosody_for(self.engine, float(r.get("tempo") or 1.0)) if self.tempo_to_rate else {}
        self.state = "synthesizing"
        streamer = SentenceStreamer(text, self.engine, self.voice, seed=self.seed, **prosody)
        if not streamer.sentences:
            self.get_logger().warn(f"{uid}: reply has no words to speak")
            streamer.close()
            return
        seq, t_next, t0, t_end, sent_last, sr, waited = 0, None, None, None, False, 22050, False
        try:
            while (s := streamer.get(timeout=0.01)) is not None:
                if s is streamer.WAITING:
                    if t_next is None or now_sec(self) < t_next - self.fill_lead_s:
                        continue
                    # the next sentence is late: keep the utterance going with silence meanwhile
                    # (up to fill_lead_s ahead of now, in one go when this thread fell behind)
                    cut = self.interrupt and self._new_reply.is_set()
                    seq, t_next = self._fill_silence(t_next, now_sec(self) + self.fill_lead_s, sr, seq, uid, cut)
                    t_end, waited = t_next, True
                    if cut:
                        sent_last = True
                        self.counts["interrupted"] += 1
                        self.get_logger().info(f"{uid} interrupted by a newer reply")
                        return
                    continue
                if s.samples.size == 0:
                    self.counts["tts_errors"] += 1
                    self.last_error = streamer.errors[-1] if streamer.errors else "empty sentence"
                    self.get_logger().error(f"{uid}: {self.last_error}: sentence skipped")
                    continue
                now = now_sec(self)
                if t_next is None:
                    t0 = t_next = now
                    tts_first = time.monotonic() - recv_mono
                    self.first_audio_ms.append(tts_first * 1e3)
                    self.state = "speaking"
                elif waited or t_next < now:
                    self.counts["late_sentences"] += 1
                    if t_next < now:  # silence up to now: a jump in the stamps would split the utterance
                        seq, t_next = self._fill_silence(t_next, now, sr, seq, uid, False)
                waited = False
                dur, sr = s.samples.size / s.sample_rate, s.sample_rate
                until = t_next + dur + self.delays.for_utterance(t0) + 0.3
                words = [[w, round(t_next + a, 4), round(t_next + b, 4)] for w, a, b in s.words]  # on the timeline
                self._event(
                    r,
                    uid,
                    "start" if s.index == 0 or seq == 0 else "sentence",
                    sentence=s.index,
                    text=s.text,
                    t_audio_start=t_next,
                    tts_s=s.synth_s,
                    t_reply_received=recv_ros,
                    tts_first_audio_s=tts_first,
                    speaking_until=until,
                    words=words,
                )
                n = max(1, int(round(self.block_s * s.sample_rate)))
                k = 0
                while k < s.samples.size:
                    t_block = t_next + k / s.sample_rate
                    if not self._wait_until(t_block - self.lead_s):
                        return
                    # audio already due (this thread fell behind) goes out in few long blocks, not a
                    # burst of short ones that would overrun the subscribers' 50-deep queues
                    m = self._catch_up_samples(t_block, n, s.sample_rate)
                    last_block = k + m >= s.samples.size
                    cut = self.interrupt and self._new_reply.is_set()
                    eou = cut or (s.last and last_block)
                    self._publish(s.samples[k : k + m], s.sample_rate, t_block, seq, uid, eou)
                    t_end = t_block + min(m, s.samples.size - k) / s.sample_rate
                    seq, k = seq + 1, k + m
                    if eou:
                        sent_last = True
                    if cut:
                        self.counts["interrupted"] += 1
                        self.get_logger().info(f"{uid} interrupted by a newer reply")
                        return
                self.counts["sentences"] += 1
                t_end = t_next + dur
                t_next = t_end + self.sentence_gap
        finally:
            streamer.close()
            if seq and not sent_last:  # the last sentence failed or we stopped: close the utterance
                self._publish(np.zeros(0, np.float32), 22050, 0.0, seq, uid, True)
            if seq:
                self.counts["spoken"] += 1
                self._event(
                    r,
                    uid,
                    "end",
                    t_audio_start=t0,
                    t_audio_end=t_end,
                    speaking_until=(t_end or now_sec(self)) + self.delays.for_utterance(t0) + 0.3,
                )
                self.get_logger().info(f"{uid} spoken: {seq} blocks from t={t0:.3f}")

    def _catch_up_samples(self, t: float, block: int, sr: int) -> int:
        """Samples for the block starting at ``t``: one block, or all the whole blocks already due
        ``lead_s`` ahead of now, at most 0.5 s."""
        due = int((now_sec(self) + self.lead_s - t) * sr) // block * block
        return min(max(block, due), max(block, int(0.5 * sr) // block * block))

    def _fill_silence(self, t: float, until: float, sr: int, seq: int, uid: str, eou: bool) -> tuple[int, float]:
        """Blocks of silence from ``t`` to at least ``until`` (at least one block, each <= 0.5 s),
        contiguous on the timeline; the last one ends the utterance when ``eou``. (seq, t) after them."""
        block = max(1, int(round(self.block_s * sr)))
        total = max(block, math.ceil((until - t) * sr / block - 1e-6) * block)
        step = max(block, int(0.5 * sr) // block * block)
        for k in range(0, total, step):
            n = min(step, total - k)
            self._publish(np.zeros(n, np.float32), sr, t, seq, uid, eou and k + n >= total)
            seq, t = seq + 1, t + n / sr
            self.counts["silence_fill_s"] += n / sr
        return seq, t

    def _publish(self, x: np.ndarray, sr: int, t: float, seq: int, uid: str, eou: bool) -> None:
        msg = AudioChunk()
        msg.header.stamp = to_stamp(t)
        msg.seq = seq
        msg.utterance_id = uid
        msg.sample_rate = int(sr)
        msg.samples = np.ascontiguousarray(x, dtype=np.float32)
        msg.end_of_utterance = bool(eou)
        self.audio_pub.publish(msg)
        self.counts["blocks"] += 1

    def _status(self):
        f = summarize_ms(list(self.first_audio_ms))
        values = {
            "engine": self.engine,
            "state": self.state,
            **self.counts,
            "tts_first_audio_ms_median": f["median"],
            "tts_first_audio_ms_p99": f["p99"],
            "queued": self._queue.qsize(),
            "last_error": self.last_error,
        }
        if self.last_error and not self.counts["spoken"]:
            return ERROR, self.last_error, values
        if self.counts["tts_errors"]:
            return WARN, f"{self.counts['tts_errors']} TTS error(s); last: {self.last_error}", values
        return OK, f"{self.state}: {self.counts['spoken']} replies spoken", values

    def destroy_node(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3.0)
        super().destroy_node()


def main(args=None) -> int:
    return run_node(SpeakerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
