"""When is a one-shot graph run over? (scripts/graph.sh demo / converse)

    python -m robogesture_nodes.graph_wait played_out|conversed TIMEOUT_S RUN_DIR

Listens to /diagnostics (and /dialogue/speech) and exits 0 once the run is over and has stayed
over for a moment (a last diagnostics round reaches the bag), 1 at the timeout or when the
supervisor of RUN_DIR stopped:

- ``played_out`` (demo): the tokenizer has streamed its whole source and mpc_filter has played out
  every queued frame;
- ``conversed`` (converse): the listener has heard its whole file and recognized every utterance,
  the responder and the speaker have nothing queued and the speaker is idle, every reply has been
  played (past the last ``speaking_until``) and mpc_filter has no frame queued; held for 3 s, so an
  answer that is on its way between two nodes is not missed.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from std_msgs.msg import String

from robogesture_nodes import dialogue_topics as dt
from robogesture_nodes.common import QOS_DIAGNOSTICS, diagnostic_values


def played_out(last: dict[str, dict], now: float, speaking_until: float) -> tuple[bool, str]:
    tok, mpc = last.get("tokenizer", {}), last.get("mpc_filter", {})
    done = (
        tok.get("state") in ("done", "error")
        and int(mpc.get("frames_published", 0)) > 0
        and int(mpc.get("pending_frames", 1)) == 0
    )
    return (
        done,
        f"tokenizer {tok.get('state')}, mpc_filter {mpc.get('frames_published')} frames published, "
        f"{mpc.get('pending_frames')} pending",
    )


def conversed(last: dict[str, dict], now: float, speaking_until: float) -> tuple[bool, str]:
    lst, rsp, spk, mpc = (last.get(n, {}) for n in ("listener", "responder", "speaker", "mpc_filter"))
    done = (
        lst.get("state") in ("done", "error")
        and lst.get("recognizing") == "false"
        and lst.get("queued") == "0"
        and rsp.get("queued") == "0"
        and spk.get("state") == "idle"
        and spk.get("queued") == "0"
        and int(mpc.get("pending_frames", 1)) == 0
        and now > speaking_until
    )
    return (
        done,
        f"listener {lst.get('state')} ({lst.get('published')} utterances), speaker {spk.get('state')}, "
        f"mpc_filter {mpc.get('frames_published')} frames published",
    )


CONDITIONS = {"played_out": (played_out, 1.5), "conversed": (conversed, 3.0)}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 3 or argv[0] not in CONDITIONS:
        print(__doc__, file=sys.stderr)
        return 2
    condition, hold = CONDITIONS[argv[0]]
    timeout, run = float(argv[1]), Path(argv[2])
    rclpy.init()
    node = rclpy.create_node(f"graph_wait_{argv[0]}")
    last: dict[str, dict] = {}
    until = [0.0]

    def on_speech(msg: String) -> None:
        try:
            until[0] = max(until[0], float(json.loads(msg.data).get("speaking_until") or 0.0))
        except (ValueError, TypeError, AttributeError):
            pass

    node.create_subscription(
        DiagnosticArray,
        "/diagnostics",
        lambda m: last.update({s.name: diagnostic_values(s) for s in m.status}),
        QOS_DIAGNOSTICS,
    )
    node.create_subscription(String, dt.SPEECH, on_speech, dt.QOS_DIALOGUE)
    deadline, done_since, what = time.monotonic() + timeout, None, ""
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            done, what = condition(last, node.get_clock().now().nanoseconds * 1e-9, until[0])
            done_since = (done_since or time.monotonic()) if done else None
            if done_since and time.monotonic() - done_since > hold:
                print(f"{argv[0]}: {what}", file=sys.stderr)
                return 0
            if not (run / "supervisor.pid").is_file():
                print("the supervisor stopped", file=sys.stderr)
                return 1
        print(f"not {argv[0].replace('_', ' ')} after {timeout:.0f} s ({what})", file=sys.stderr)
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
