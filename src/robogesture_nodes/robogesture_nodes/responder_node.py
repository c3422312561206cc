"""responder: /dialogue/utterance -> a tagged reply on /dialogue/reply (+ its style on /dialogue/style).

Thin adapter over :mod:`robogesture.dialogue.responder`. ``backend: embedded`` (default) needs no
service; ``backend: chat_endpoint`` posts to an OpenAI-compatible ``{endpoint_url}/chat/completions``
with ``endpoint_timeout`` and falls back to the embedded replies when it is down, slow or answers
nonsense (``fallback`` in the reply says why; counted on /diagnostics). Replies are made in a worker
thread: a slow endpoint never blocks the executor, and utterances that pile up meanwhile are
answered newest-first (older ones are dropped and counted: the user has moved on).

An ``unintelligible`` utterance gets a spoken "say it again" reply, at most
``max_repeat_prompts`` times in a row; after that the robot stays quiet (logged) until it
understands something. The reply's tag selects ``(amplitude, tempo)`` from the ``style_*`` lists;
no gesture stage consumes it yet (docs/DIALOGUE.md), the speaker uses the tempo for its speaking
rate. Parameters: :class:`robogesture.node_params.ResponderParams` (config/responder.yaml); all are
read at start but ``max_repeat_prompts``, which ``ros2 param set`` changes from the next utterance.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import deque

from rclpy.node import Node
from std_msgs.msg import String

from robogesture.dialogue.responder import detect_intent, make_responder, style_table
from robogesture.node_params import ResponderParams
from robogesture.timing import summarize_ms
from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import OK, WARN, DiagnosticsPublisher, now_sec, run_node
from robogesture_nodes.params import NodeParams


class ResponderNode(Node):
    def __init__(self) -> None:
        super().__init__("responder")
        self.params = NodeParams(self, ResponderParams, self._apply)
        prm = self.params.values
        self.backend, endpoint = prm.backend, prm.endpoint_config()
        self.responder = make_responder(self.backend, prm.seed, endpoint)
        self.max_repeat_prompts = prm.max_repeat_prompts
        self.styles = style_table(prm.style_tags, prm.style_amplitude, prm.style_tempo)

        self.reply_pub = self.create_publisher(String, dt.REPLY, dt.QOS_DIALOGUE)
        self.style_pub = self.create_publisher(String, dt.STYLE, dt.QOS_DIALOGUE)
        self.create_subscription(String, dt.UTTERANCE, self._on_utterance, dt.QOS_DIALOGUE)
        self.counts = {"utterances": 0, "replies": 0, "fallbacks": 0, "silent": 0, "dropped": 0, "bad_input": 0}
        self.compute_ms: deque[float] = deque(maxlen=200)
        self.last_fallback = ""
        self.last_reply = ""
        self._repeat_prompts = 0
        self._n = 0
        self._queue: queue.Queue = queue.Queue(maxsize=4)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="responder", daemon=True)
        self._thread.start()
        self.diagnostics = DiagnosticsPublisher(self, self._status, prm.diagnostics_period)
        self.get_logger().info(
            f"responder: backend {self.backend}"
            + (
                f" ({endpoint.url}, model {endpoint.model}, timeout {endpoint.timeout_s} s)"
                if self.backend == "chat_endpoint"
                else ""
            )
        )

    def _apply(self, new: ResponderParams, changed: frozenset[str]) -> str | None:
        """A run-time change (``max_repeat_prompts``): from the next utterance on."""
        self.max_repeat_prompts = new.max_repeat_prompts
        return None

    def _on_utterance(self, msg: String) -> None:
        try:
            u = dt.from_msg(msg)
            if not isinstance(u.get("text", ""), str):
                raise ValueError("text is not a string")
        except ValueError as exc:
            self.counts["bad_input"] += 1
            self.get_logger().warn(f"utterance ignored: {exc}", throttle_duration_sec=2.0)
            return
        self.counts["utterances"] += 1
        while True:
            try:
                self._queue.put_nowait((u, now_sec(self)))
                return
            except queue.Full:
                try:
                    self._queue.get_nowait()
                    self.counts["dropped"] += 1
                except queue.Empty:
                    pass

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                u, received = self._queue.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                self._respond(u, received)
            except Exception as exc:  # noqa: BLE001 - keep answering the next one
                self.get_logger().error(f"reply failed: {type(exc).__name__}: {exc}")

    def _respond(self, u: dict, received: float) -> None:
        text = str(u.get("text", "")).strip()
        status = str(u.get("status", "ok"))
        intent = "unintelligible" if status != "ok" or not text else detect_intent(text)
        if intent == "unintelligible":
            self._repeat_prompts += 1
            if self._repeat_prompts > self.max_repeat_prompts:
                self.counts["silent"] += 1
                self.get_logger().info(f"{u.get('utterance_id')}: not understood again ({text!r}): no reply")
                return
        else:
            self._repeat_prompts = 0
        t = time.perf_counter()
        r = self.responder.reply(text, intent)
        compute = time.perf_counter() - t
        self.compute_ms.append(compute * 1e3)
        if r.fallback and intent != "unintelligible":
            self.counts["fallbacks"] += 1
            self.last_fallback = r.fallback
            self.get_logger().warn(f"chat endpoint failed ({r.fallback}): embedded reply instead")
        elif not r.fallback:
            self.last_fallback = ""
        amp, tempo = self.styles.get(r.tag, self.styles.get("chat", (1.0, 1.0)))
        self._n += 1
        rid = f"reply#{self._n}"
        now = now_sec(self)
        payload = {
            "reply_id": rid,
            "utterance_id": u.get("utterance_id", ""),
            "user_text": text,
            "tag": r.tag,
            "text": r.text,
            "tagged": r.tagged,
            "intent": r.intent,
            "backend": r.backend,
            "fallback": r.fallback,
            "amplitude": amp,
            "tempo": tempo,
            "responder_s": compute,
            "t_received": received,
            "t_speech_end": u.get("t_speech_end"),
            "t_published": now,
        }
        self.reply_pub.publish(dt.to_msg(payload))
        self.style_pub.publish(dt.to_msg({"reply_id": rid, "tag": r.tag, "amplitude": amp, "tempo": tempo}))
        self.counts["replies"] += 1
        self.last_reply = r.tagged
        self.get_logger().info(
            f"{rid} to {u.get('utterance_id')} ({r.intent}, {r.backend}, {compute * 1e3:.1f} ms): {r.tagged}"
        )

    def _status(self):
        c = summarize_ms(list(self.compute_ms))
        values = {
            "backend": self.backend,
            **self.counts,
            "max_repeat_prompts": self.max_repeat_prompts,
            "parameter_changes": self.params.changes,
            "reply_ms_median": c["median"],
            "reply_ms_p99": c["p99"],
            "queued": self._queue.qsize(),
            "last_fallback": self.last_fallback,
            "last_reply": self.last_reply[:120],
        }
        if self.backend == "chat_endpoint" and self.last_fallback:
            return WARN, f"chat endpoint failing, embedded replies: {self.last_fallback}", values
        return OK, f"{self.backend}: {self.counts['replies']} replies", values

    def destroy_node(self) -> None:
        self._stop.set()
        self._thread.join(timeout=3.0)
        super().destroy_node()


def main(args=None) -> int:
    return run_node(ResponderNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
