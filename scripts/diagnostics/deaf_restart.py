"""Reproduce the "restarted but deaf" fault of Fast DDS's shared memory, and check HearingCheck on it.

    python scripts/diagnostics/deaf_restart.py [--cycles 15] [--out reports/reliability/deaf_restart.json]

A talker publishes 60 KB messages in bursts (5 every 0.5 s, reliable, keep_last 50: like the
chunk topics, larger) and its /diagnostics. A listener, both of them with the nodes' own
DiagnosticsPublisher (so with the hearing check of robogesture/hearing.py), is started,
SIGSTOPped for 4 s (a hung node), SIGKILLed and started again at once, as scripts/graph.sh does
with a hung stage. After a few cycles, some restarted listeners receive nothing although matched
(eProsima/Fast-DDS#2811, #5053, #5469). For each restart the script records whether data arrived
within 3 s (``deaf`` when not), whether the listener left by itself (exit 75, its reason), and
how long until a listener (restarted again here, as the supervisor would) received data. The
talker, too, is restarted whenever it leaves (it can be the deaf side).
Localhost only, a ROS_DOMAIN_ID of its own.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src" / "robogesture_nodes"))


def talker() -> int:
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String

    from robogesture_nodes.common import OK, QOS_CHUNKS, DiagnosticsPublisher, run_node

    class Talker(Node):
        def __init__(self) -> None:
            super().__init__("talker")
            self.sent = 0
            self.pub = self.create_publisher(String, "/deaf_test/data", QOS_CHUNKS)
            self.create_timer(0.5, self.burst)
            self.diag = DiagnosticsPublisher(self, lambda: (OK, "talking", {"sent": self.sent}))

        def burst(self) -> None:
            for _ in range(5):
                self.sent += 1
                self.pub.publish(String(data="x" * 60000))

    del rclpy
    return run_node(Talker)


def listener() -> int:
    from rclpy.node import Node
    from std_msgs.msg import String

    from robogesture_nodes.common import OK, QOS_CHUNKS, DiagnosticsPublisher, run_node

    class Listener(Node):
        def __init__(self) -> None:
            super().__init__("listener")
            self.got = 0
            self.t0 = time.monotonic()
            self.create_subscription(String, "/deaf_test/data", self.on_data, QOS_CHUNKS)
            self.diag = DiagnosticsPublisher(self, lambda: (OK, "listening", {"got": self.got}))

        def on_data(self, _msg) -> None:
            if self.got == 0:
                print(f"first data after {time.monotonic() - self.t0:.2f} s", flush=True)
            self.got += 1

    return run_node(Listener)


class Run:
    def __init__(self, ready: Path, logs: Path) -> None:
        self.ready, self.logs, self.n = ready, logs, 0

    def start(self, role: str) -> tuple[subprocess.Popen, Path]:
        self.n += 1
        for suffix in ("ready", "alive", "deaf"):
            (self.ready / f"{role}.{suffix}").unlink(missing_ok=True)
        log = self.logs / f"{role}_{self.n:03d}.log"
        proc = subprocess.Popen(
            [sys.executable, __file__, "--role", role],
            stdout=log.open("w"),
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        return proc, log


def first_data(log: Path) -> float | None:
    for line in log.read_text(errors="replace").splitlines():
        if line.startswith("first data after"):
            return float(line.split()[3])
    return None


def wait_data(proc: subprocess.Popen, log: Path, within: float) -> str:
    """'data', 'left' (exit 75) or 'nothing' within ``within`` s."""
    end = time.monotonic() + within
    while time.monotonic() < end:
        if first_data(log) is not None:
            return "data"
        if proc.poll() is not None:
            return "left" if proc.returncode == 75 else f"exit {proc.returncode}"
        time.sleep(0.1)
    return "nothing"


def kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--role", choices=["talker", "listener"], help=argparse.SUPPRESS)
    ap.add_argument("--cycles", type=int, default=15)
    ap.add_argument("--hearing-timeout", type=float, default=6.0)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    if args.role:
        return talker() if args.role == "talker" else listener()

    work = Path(tempfile.mkdtemp(prefix="deaf_restart_"))
    ready, logs = work / "ready", work / "logs"
    ready.mkdir()
    logs.mkdir()
    os.environ.update(
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", str(random.randint(150, 230))),
        ROBOGESTURE_READY_DIR=str(ready),
        ROBOGESTURE_HEARING_TIMEOUT=str(args.hearing_timeout),
    )
    run = Run(ready, logs)
    speaker = {"proc": run.start("talker")[0], "left": 0, "stop": False}

    def keep_talking() -> None:  # the supervisor's part for the talker: restart it when it leaves
        while not speaker["stop"]:
            if speaker["proc"].poll() is not None and not speaker["stop"]:
                speaker["left"] += speaker["proc"].returncode == 75
                time.sleep(0.5)
                speaker["proc"] = run.start("talker")[0]
            time.sleep(0.1)

    threading.Thread(target=keep_talking, daemon=True).start()
    time.sleep(2.0)
    cycles = []
    try:
        for k in range(1, args.cycles + 1):
            proc, log = run.start("listener")
            time.sleep(3.0)
            os.killpg(proc.pid, signal.SIGSTOP)  # hung ...
            time.sleep(4.0)
            kill(proc)  # ... and killed, then restarted at once, as the supervisor does
            t_restart = time.monotonic()
            proc, log = run.start("listener")
            outcome = wait_data(proc, log, 3.0)
            entry = {"cycle": k, "deaf": outcome != "data", "left": False, "reason": None, "restarts": 0}
            if outcome != "data":  # deaf: wait for the hearing check, restart like the supervisor until data flows
                while time.monotonic() - t_restart < 60.0:
                    outcome = wait_data(proc, log, 3.0 * args.hearing_timeout)
                    if outcome == "data":
                        break
                    if outcome == "left":
                        entry["left"] = True
                        deaf_file = ready / "listener.deaf"
                        entry["reason"] = entry["reason"] or (
                            deaf_file.read_text().strip() if deaf_file.exists() else None
                        )
                    kill(proc)
                    time.sleep(0.5)  # the supervisor's first backoff
                    entry["restarts"] += 1
                    proc, log = run.start("listener")
            entry["data_after_s"] = round(time.monotonic() - t_restart, 2) if outcome == "data" else None
            print(json.dumps(entry), flush=True)
            cycles.append(entry)
            kill(proc)
    finally:
        speaker["stop"] = True
        kill(speaker["proc"])
    deaf = [c for c in cycles if c["deaf"]]
    summary = {
        "cycles": len(cycles),
        "deaf_restarts": len(deaf),
        "left_by_itself": sum(c["left"] for c in deaf),
        "recovered": sum(c["data_after_s"] is not None for c in deaf),
        "recovery_s": sorted(c["data_after_s"] for c in deaf if c["data_after_s"] is not None),
        "talker_left_by_itself": speaker["left"],
        "hearing_timeout_s": args.hearing_timeout,
        "details": cycles,
        "logs": str(logs),
    }
    print(json.dumps({k: v for k, v in summary.items() if k != "details"}, indent=1))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(summary, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
