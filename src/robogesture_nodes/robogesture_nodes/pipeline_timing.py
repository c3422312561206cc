"""/pipeline/timing: when each tokenizer frame's audio reached the pipeline (for the processing latency).

The tokenizer node publishes one ``sensor_msgs/TimeReference`` per tokenizer frame:

- ``header.stamp``: audio time of the END of the frame (first sample + frame duration), i.e. the
  audio timeline instant up to which audio had arrived;
- ``time_ref``: wall-clock (system) time at which the tokenizer node received the audio block that
  completed the frame;
- ``source``: the utterance id.

The mpc_filter node keeps these in an :class:`AudioArrivalLog` and, for each motion chunk covering
audio ``[a, a + T / fps)``, looks up when the audio at ``a + T / fps`` (its last sample) had arrived:
processing latency = wall time the chunk's safe frames are ready - that arrival time. Wall-clock
times on both sides: the latency stays real with ``use_sim_time``; nodes on different machines need
synchronised clocks (chrony / PTP).

QoS (not in ``common.TOPIC_QOS``): reliable, keep_last 100 (2 s at 50 Hz), volatile: a consumer that
stalls for a chunk's filtering still gets every entry.
"""

from __future__ import annotations

import bisect
import math
from collections import deque

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from robogesture.utterance import MAX_AHEAD_DELAY_S
from robogesture_nodes.common import QOS_ESTOP

TOPIC = "/pipeline/timing"
QOS_TIMING = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


class AudioArrivalLog:
    """(audio end time, wall arrival time) pairs, in audio-time order, with a bounded history.

    :meth:`arrival` returns the wall time at which the audio up to ``audio_time`` had arrived: that
    of the first logged frame ending at or after it (within ``max_frame`` seconds), else None.
    """

    def __init__(self, max_entries: int = 3000, max_frame: float = 0.25) -> None:
        self._ends: deque[float] = deque(maxlen=max_entries)
        self._walls: deque[float] = deque(maxlen=max_entries)
        self.max_frame = max_frame
        self.out_of_order = 0

    def __len__(self) -> int:
        return len(self._ends)

    def add(self, audio_end: float, wall: float) -> None:
        if self._ends and audio_end <= self._ends[-1]:
            # a new utterance never starts before the previous one ended on the shared timeline;
            # anything else is a replay or a clock reset: start afresh
            self.out_of_order += 1
            self._ends.clear()
            self._walls.clear()
        self._ends.append(float(audio_end))
        self._walls.append(float(wall))

    def arrival(self, audio_time: float, tolerance: float = 1e-4) -> float | None:
        i = bisect.bisect_left(self._ends, audio_time - tolerance)
        if i >= len(self._ends) or self._ends[i] - audio_time > self.max_frame:
            return None
        return self._walls[i]


# ------------------------------------------------------------------ adaptive playout delay
# /pipeline/playout_delay (std_msgs/Float64MultiArray, data = [delay_s, effective_from]): the
# mpc_filter's playout delay and the audio time (ROS clock) from which it applies; it applies from
# the first utterance that starts at or after that time (robogesture.playout.PlayoutDelays).
# Latched (reliable, keep_last 1, transient_local): a node that starts later still gets the newest.
DELAY_TOPIC = "/pipeline/playout_delay"
QOS_DELAY = QOS_ESTOP  # the same profile: reliable, keep_last 1, transient_local


# /pipeline/ahead_delay (std_msgs/Float64MultiArray, data = [delay_s]): the playout delay mpc_filter
# proposes for the speaker's replies ahead of real time (what their first chunk needs + the margin);
# latched like the one above. The speaker gives each next reply this delay (in its id).
AHEAD_TOPIC = "/pipeline/ahead_delay"


def delay_msg(delay_s: float, effective_from: float):
    from std_msgs.msg import Float64MultiArray

    return Float64MultiArray(data=[float(delay_s), float(effective_from)])


class PlayoutDelayFollower:
    """Follows /pipeline/playout_delay for a node that plays or times against the playout delay
    (tokenizer playback, speaker, generator deadlines); ``follow=False``: the fixed ``initial``."""

    def __init__(self, node, initial: float, follow: bool = True) -> None:
        from std_msgs.msg import Float64MultiArray

        from robogesture.playout import PlayoutDelays

        self.delays = PlayoutDelays(initial)
        self.received = self.rejected = 0
        self.ahead: float | None = None  # the newest /pipeline/ahead_delay (follow_ahead)
        if follow:
            node.create_subscription(Float64MultiArray, DELAY_TOPIC, self._on_delay, QOS_DELAY)

    def follow_ahead(self, node) -> None:
        """Also follow /pipeline/ahead_delay (the speaker)."""
        from std_msgs.msg import Float64MultiArray

        node.create_subscription(Float64MultiArray, AHEAD_TOPIC, self._on_ahead, QOS_DELAY)

    def _on_ahead(self, msg) -> None:
        data = list(msg.data)
        if len(data) == 1 and math.isfinite(data[0]) and 0 < data[0] <= MAX_AHEAD_DELAY_S:
            self.ahead = float(data[0])
            self.received += 1
        else:
            self.rejected += 1

    def _on_delay(self, msg) -> None:
        data = list(msg.data)
        if len(data) == 2 and self.delays.set(data[0], data[1]):
            self.received += 1
        else:
            self.rejected += 1

    def for_utterance(self, start_stamp: float, utterance_id: str = "") -> float:
        return self.delays.for_utterance(start_stamp, utterance_id)

    @property
    def latest(self) -> float:
        return self.delays.latest
