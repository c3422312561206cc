"""speaker: /dialogue/reply -> TTS sentence by sentence -> robogesture_msgs/AudioChunk on /audio/input.

Thin adapter over :class:`robogesture.dialogue.speaker_stream.ReplySpeaker` (which runs
:class:`robogesture.dialogue.speech.SentenceStreamer`, Piper's bundled voice or espeak-ng; the
timeline, silence fill, events and queue rules are in its module doc). The tokenizer node
(``source: topic``) turns these chunks into the gesture stream and, with its ``playback`` on, plays
them on the speaker ``playout_delay`` after their stamps: the same delay mpc_filter commands the
motion with, so words and gestures stay in sync.

A reply is one audio utterance (``reply#N``), its blocks stamped contiguously on the ROS clock from
the time its first sentence's audio is ready, paced ``lead_s`` ahead of their audio time, the last
one with ``end_of_utterance``; a late sentence is bridged with silence so the utterance never
splits. Events on /dialogue/speech (start, sentence, end) carry ``speaking_until`` (end of the
reply's audio + ``playout_delay``), so the listener does not listen to the robot's own voice; start
and sentence events also carry the sentence's ``words`` on the audio timeline (the aligner's text
semantics). Replies arriving while one is spoken are queued (``max_queue``, oldest dropped); with
``interrupt`` a new reply cuts the current one short. Parameters:
:class:`robogesture.node_params.SpeakerParams` (config/speaker.yaml).
"""

from __future__ import annotations

import numpy as np
from rclpy.node import Node
from std_msgs.msg import String

from robogesture.audio.source_runner import SourceClock
from robogesture.audio.sources import AudioBlock
from robogesture.dialogue.speaker_stream import ReplySpeaker
from robogesture.node_params import SpeakerParams
from robogesture_msgs.msg import AudioChunk
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import DiagnosticsPublisher, now_sec, pub_qos, run_node, to_stamp
from robogesture_nodes.params import NodeParams
from robogesture_nodes.pipeline_timing import PlayoutDelayFollower


class SpeakerNode(Node):
    def __init__(self) -> None:
        super().__init__("speaker")
        prm = NodeParams(self, SpeakerParams).values
        self.delays = PlayoutDelayFollower(self, prm.playout_delay)  # the mpc_filter's adaptive delay
        self.delays.follow_ahead(self)  # ... and the one it proposes for replies ahead of real time
        self.audio_pub = self.create_publisher(AudioChunk, prm.output_topic, pub_qos("/audio/chunk"))
        self.event_pub = self.create_publisher(String, dt.SPEECH, dt.QOS_DIALOGUE)
        self.create_subscription(String, dt.REPLY, self._on_reply, dt.QOS_DIALOGUE)
        self.speaker = ReplySpeaker(
            self._publish,
            self._event,
            SourceClock(lambda: now_sec(self)),
            self.delays.for_utterance,
            engine=prm.tts_engine,
            voice=prm.tts_voice or None,
            block_s=prm.block_s,
            lead_s=prm.lead_s,
            fill_lead_s=prm.fill_lead_s,
            sentence_gap=prm.sentence_gap,
            max_queue=prm.max_queue,
            interrupt=prm.interrupt,
            tempo_to_rate=prm.tempo_to_rate,
            seed=prm.seed,
            ahead_delay=prm.ahead_delay,
            ahead_proposed=lambda: self.delays.ahead,
            ahead_min_audio_s=prm.ahead_min_audio_s,
            ahead_max_s=prm.ahead_max_s,
            ahead_first_pause_max_s=prm.ahead_first_pause_max_s,
            log=self.get_logger(),
        ).start()
        self.speaker.warm_up()
        self.diagnostics = DiagnosticsPublisher(self, self.speaker.status, prm.diagnostics_period)
        ahead = f"replies ahead of real time, {prm.ahead_delay} s delay" if prm.ahead_delay > 0 else "real-time pace"
        self.get_logger().info(
            f"speaker: {prm.tts_engine} -> {prm.output_topic}, {ahead}, playout delay {prm.playout_delay} s"
        )

    def _on_reply(self, msg: String) -> None:
        try:
            r = dt.from_msg(msg)
            if not isinstance(r.get("text"), str):
                raise ValueError("reply has no text")
        except ValueError as exc:
            self.speaker.counts["bad_input"] += 1
            self.get_logger().warn(f"reply ignored: {exc}", throttle_duration_sec=2.0)
            return
        self.speaker.enqueue(r)

    # ------------------------------------------------------------------ out (the speaker's thread)
    def _publish(self, b: AudioBlock) -> None:
        msg = AudioChunk()
        msg.header.stamp = to_stamp(b.t0)
        msg.seq = b.seq
        msg.utterance_id = b.utterance_id
        msg.sample_rate = b.sample_rate
        msg.samples = np.ascontiguousarray(b.samples, dtype=np.float32)
        msg.end_of_utterance = b.end_of_utterance
        self.audio_pub.publish(msg)

    def _event(self, payload: dict) -> None:
        self.event_pub.publish(dt.to_msg(payload))

    def destroy_node(self) -> None:
        self.speaker.stop(timeout=3.0)
        super().destroy_node()


def main(args=None) -> int:
    return run_node(SpeakerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
