"""robogesture.realtime: SCHED_FIFO for every thread of a process, or the reason it was not applied."""

import ast
import os
import subprocess
import sys

import pytest

SCRIPT = """
import os, threading, time
from robogesture.realtime import set_realtime, thread_policies
stop = threading.Event()
t = threading.Thread(target=stop.wait); t.start()
err = set_realtime(int(os.environ["PRIO"]))
late = threading.Thread(target=stop.wait); late.start()  # started after: inherits
time.sleep(0.05)
pol = thread_policies()
stop.set(); t.join(); late.join()
print(repr(err)); print(sorted(set(pol.values())))
"""


def run(prio: int) -> tuple[str, list]:
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, "PRIO": str(prio)},
        check=True,
    ).stdout.splitlines()
    return ast.literal_eval(out[0]), ast.literal_eval(out[1])  # our own child's repr output


def test_zero_leaves_scheduling_alone_and_bad_values_are_refused():
    from robogesture.realtime import set_realtime

    assert run(0) == ("", [(os.SCHED_OTHER, 0)])
    assert "outside 1-99" in set_realtime(120) and "outside 1-99" in set_realtime(-3)


def test_every_thread_runs_fifo_or_the_reason_comes_back():
    err, policies = run(10)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))  # may this test process do it at all?
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        allowed = True
    except PermissionError:
        allowed = False
    if allowed:
        assert err == "" and policies == [(os.SCHED_FIFO, 10)]  # all three threads, the late one too
    else:
        assert "not applied" in err and policies == [(os.SCHED_OTHER, 0)]
        pytest.skip("no CAP_SYS_NICE here: the refusal path was checked")
