"""How long the other nodes' heartbeats stall when one node of a running graph is killed or stopped.

    ROBOGESTURE_HEARTBEAT_TIMEOUT=60 ./scripts/graph.sh up --profile sim --run-dir RUN   # nobody judged hung
    python scripts/diagnostics/heartbeat_stall.py RUN g1_bridge 6 kill      # SIGKILL (the supervisor restarts it)
    python scripts/diagnostics/heartbeat_stall.py RUN g1_bridge 8 stop 3.0  # SIGSTOP for 3 s, then SIGCONT
    ./scripts/graph.sh down --run-dir RUN

Per cycle, one JSON line: every other node's longest gap between heartbeats (the mtime of
RUN/ready/<node>.alive; 1 Hz when healthy) in the 12 s after the kill, or during the stop
(reports/reliability.md, "Heartbeat stalls after a SIGKILL").
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path


def main() -> int:
    if len(sys.argv) < 5 or sys.argv[4] not in ("kill", "stop"):
        print(__doc__, file=sys.stderr)
        return 2
    run, node, cycles, mode = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4]
    stop_s = float(sys.argv[5]) if len(sys.argv) > 5 else 3.0
    ready = run / "ready"
    for c in range(cycles):
        while not (ready / f"{node}.ready").is_file():
            time.sleep(0.1)
        time.sleep(3.0)
        pid = int((run / f"{node}.pid").read_text())
        names = [p.stem for p in ready.glob("*.alive") if p.stem != node]
        gap = dict.fromkeys(names, 0.0)
        t0 = time.time()
        os.kill(pid, signal.SIGKILL if mode == "kill" else signal.SIGSTOP)
        while time.time() - t0 < (12.0 if mode == "kill" else stop_s):
            now = time.time()
            for n in names:
                try:
                    m = (ready / f"{n}.alive").stat().st_mtime
                except FileNotFoundError:
                    continue
                gap[n] = max(gap[n], now - max(m, t0 - 1.0))
            time.sleep(0.05)
        if mode == "stop":
            os.kill(pid, signal.SIGCONT)
        print(json.dumps({"cycle": c, "mode": mode, "max_gap_s": {n: round(g, 2) for n, g in gap.items()}}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
