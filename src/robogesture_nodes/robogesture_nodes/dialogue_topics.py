"""Topics of the interactive loop (listener -> responder -> speaker) and their JSON payloads.

All four carry ``std_msgs/String`` whose ``data`` is one JSON object (times are ROS-clock seconds):

| topic | from | fields |
|---|---|---|
| /dialogue/utterance | listener | utterance_id, text, status (ok / unintelligible), t_speech_start, t_speech_end, t_endpoint, t_published, audio_s, asr_s, avg_logprob, no_speech_prob, endpoint_reason |
| /dialogue/reply | responder | reply_id, utterance_id, tag, text, tagged, intent, backend, fallback, amplitude, tempo, responder_s, t_speech_end, t_published |
| /dialogue/style | responder | reply_id, tag, amplitude, tempo (for a gesture stage that takes a style) |
| /dialogue/speech | speaker | reply_id, audio_utterance_id, event (start / sentence / end / error), sentence, t_audio_start, tts_s, t_published, speaking_until; start / sentence also text and words ([word, t_start, t_end] on the audio timeline: the aligner's text semantics) |

QoS: reliable, keep_last 10, volatile (events; a late joiner does not need old ones).
"""

from __future__ import annotations

import json
import math

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

UTTERANCE = "/dialogue/utterance"
REPLY = "/dialogue/reply"
STYLE = "/dialogue/style"
SPEECH = "/dialogue/speech"
QOS_DIALOGUE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def _clean(value):
    if isinstance(value, float):
        return round(value, 6) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def to_msg(payload: dict) -> String:
    """A JSON ``String``; NaN/Inf become null (the payload never carries invalid JSON)."""
    return String(data=json.dumps(_clean(payload), allow_nan=False))


def from_msg(msg: String) -> dict:
    """The payload of a dialogue message; ``ValueError`` when it is not a JSON object."""
    try:
        obj = json.loads(msg.data)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not JSON: {exc}") from None
    if not isinstance(obj, dict):
        raise ValueError("payload is not a JSON object")
    return obj
