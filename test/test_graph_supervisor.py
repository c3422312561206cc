"""scripts/graph.sh: starts nodes in order, waits for readiness, restarts a dead node, stops cleanly."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[1]
GRAPH = REPO / "scripts" / "graph.sh"


def graph(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["bash", str(GRAPH), *args], capture_output=True, text=True, timeout=timeout, env=os.environ.copy()
    )


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie still answers kill 0; treat it as gone
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


def wait_for(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.1)


def node_pids(run: Path) -> dict[str, int]:
    return {p.stem: int(p.read_text()) for p in run.glob("*.pid") if p.stem != "supervisor"}


def test_up_status_restart_down_leaves_nothing_behind(tmp_path):
    run = tmp_path / "graph"
    up = graph("up", "--profile", "bridge", "--run-dir", str(run))
    assert up.returncode == 0, up.stderr
    try:
        status = graph("status", "--run-dir", str(run))
        assert status.returncode == 0
        assert "sim" in status.stdout and "g1_bridge" in status.stdout and "running" in status.stdout
        pids = node_pids(run)
        assert set(pids) == {"sim", "g1_bridge"} and all(alive(p) for p in pids.values())
        # nodes started in order and each reported ready
        assert (run / "ready" / "sim.ready").is_file() and (run / "ready" / "g1_bridge.ready").is_file()
        log = (run / "supervisor.log").read_text()
        assert log.index("sim ready") < log.index("g1_bridge ready")

        # a node that dies is restarted (with backoff) and counted
        os.kill(pids["g1_bridge"], signal.SIGKILL)
        wait_for(
            lambda: (
                (run / "g1_bridge.restarts").read_text().strip() == "1"
                and alive(int((run / "g1_bridge.pid").read_text()))
            ),
            20,
            "g1_bridge restart",
        )
        new_pid = int((run / "g1_bridge.pid").read_text())
        assert new_pid != pids["g1_bridge"]
        wait_for(lambda: (run / "ready" / "g1_bridge.ready").is_file(), 30, "restarted g1_bridge ready")
        all_pids = [*pids.values(), new_pid]
    finally:
        down = graph("down", "--run-dir", str(run))
    assert down.returncode == 0
    wait_for(lambda: not any(alive(p) for p in all_pids), 15, "all nodes to exit")
    assert graph("status", "--run-dir", str(run)).returncode != 0  # nothing running


def test_a_hung_node_is_killed_and_restarted_and_a_no_restart_node_waits_for_restart(tmp_path):
    """A SIGSTOPped node stops its heartbeat: the supervisor kills and restarts it. A node listed
    with --no-restart (as the robot profile lists g1_bridge) stays down until `graph.sh restart`."""
    run = tmp_path / "graph"
    env = {**os.environ, "ROBOGESTURE_HEARTBEAT_TIMEOUT": "4"}
    up = subprocess.run(
        ["bash", str(GRAPH), "up", "--profile", "bridge", "--run-dir", str(run), "--no-restart", "g1_bridge"],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert up.returncode == 0, up.stderr
    all_pids: list[int] = []
    try:
        pids = node_pids(run)
        all_pids += pids.values()
        wait_for(lambda: (run / "ready" / "sim.alive").is_file(), 10, "the sim's first heartbeat")
        # ---- hang the sim: no heartbeat for > 4 s -> killed, restarted with backoff
        t0 = time.monotonic()
        os.kill(pids["sim"], signal.SIGSTOP)
        wait_for(lambda: (run / "sim.hung").is_file(), 20, "the supervisor to notice the hung sim")
        detected = time.monotonic() - t0
        wait_for(lambda: not alive(pids["sim"]), 10, "the hung sim to be killed")
        wait_for(
            lambda: (run / "sim.restarts").read_text().strip() == "1" and (run / "ready" / "sim.ready").is_file(),
            60,
            "the sim restarted and ready",
        )
        all_pids.append(int((run / "sim.pid").read_text()))
        log = (run / "supervisor.log").read_text()
        assert "sim silent for" in log and "hung, killing it" in log
        print(f"hung sim detected {detected:.1f} s after SIGSTOP (heartbeat timeout 4 s)")
        # never well before the timeout: the silence began at the last heartbeat (up to 1 s before the
        # SIGSTOP, the diagnostics period)
        assert detected >= 4.0 - 1.2
        # ---- a no-restart node that dies stays down ...
        os.kill(pids["g1_bridge"], signal.SIGKILL)
        wait_for(lambda: (run / "g1_bridge.state").read_text().strip() == "down", 20, "g1_bridge down")
        time.sleep(3.0)  # longer than the first backoff (0.5 s): nothing restarts it
        assert (run / "g1_bridge.state").read_text().strip() == "down" and not (
            run / "ready" / "g1_bridge.ready"
        ).exists()
        assert "does not restart it" in (run / "supervisor.log").read_text()
        assert graph("restart", "sim", "--run-dir", str(run)).returncode != 0  # a running node: refused
        # ---- ... until asked
        res = graph("restart", "g1_bridge", "--run-dir", str(run))
        assert res.returncode == 0, res.stderr
        new_pid = int((run / "g1_bridge.pid").read_text())
        all_pids.append(new_pid)
        assert new_pid != pids["g1_bridge"] and alive(new_pid)
        assert (run / "g1_bridge.restarts").read_text().strip() == "1"
    finally:
        down = graph("down", "--run-dir", str(run))
    assert down.returncode == 0
    wait_for(lambda: not any(alive(p) for p in all_pids), 15, "all nodes to exit")


def test_of_two_nodes_silent_at_once_only_one_is_killed_and_the_other_gets_time(tmp_path):
    """Both nodes SIGSTOPped together: one is killed (silent longest), the other's silence counts
    again from that kill, and it lives when it resumes within the heartbeat timeout (a node blocked
    on a hung peer's shared-memory lock is not hung itself)."""
    run = tmp_path / "graph"
    env = {**os.environ, "ROBOGESTURE_HEARTBEAT_TIMEOUT": "3"}
    up = subprocess.run(
        ["bash", str(GRAPH), "up", "--profile", "bridge", "--run-dir", str(run)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert up.returncode == 0, up.stderr
    pids = node_pids(run)
    all_pids = list(pids.values())
    try:
        for name in ("sim", "g1_bridge"):
            wait_for(lambda name=name: (run / "ready" / f"{name}.alive").is_file(), 10, f"{name}'s first heartbeat")
        for pid in pids.values():
            os.kill(pid, signal.SIGSTOP)
        wait_for(lambda: any((run / f"{n}.hung").is_file() for n in pids), 20, "the supervisor to kill one")
        (first,) = [n for n in pids if (run / f"{n}.hung").is_file()]
        (other,) = [n for n in pids if n != first]
        # its heartbeat is at most 1 s (the diagnostics period) younger than the killed one's: 1.5 s on,
        # it has been silent for more than 3 s, but counted from the kill for 1.5 s only
        time.sleep(1.5)
        os.kill(pids[other], signal.SIGCONT)
        wait_for(lambda: (run / "ready" / f"{first}.ready").is_file(), 60, f"the killed {first} restarted")
        all_pids.append(int((run / f"{first}.pid").read_text()))
        time.sleep(4.0)  # past another heartbeat timeout: the resumed node is alive and was never judged hung
        log = (run / "supervisor.log").read_text()
        assert f"{first} silent for" in log and f"{other} silent for" not in log, log
        assert not (run / f"{other}.hung").exists() and alive(pids[other])
        assert (run / f"{other}.restarts").read_text().strip() == "0"
    finally:
        for pid in all_pids:
            try:
                os.kill(pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
        down = graph("down", "--run-dir", str(run))
    assert down.returncode == 0
    wait_for(lambda: not any(alive(p) for p in all_pids), 15, "all nodes to exit")


def test_a_node_that_cannot_hear_the_graph_leaves_and_is_restarted(tmp_path):
    """robogesture/hearing.py, on the `safety` profile (sim, g1_bridge, mpc_filter): g1_bridge's
    /diagnostics remapped away, it neither hears the others nor is heard by them, who hear each
    other (as a node cut off by its transport): it exits 75 and the supervisor restarts it. The sim and the filter stay:
    not hearing the bridge is not their fault (nobody hears it)."""
    run = tmp_path / "graph"
    env = {**os.environ, "ROBOGESTURE_HEARING_TIMEOUT": "3"}
    up = subprocess.run(
        [
            "bash",
            str(GRAPH),
            "up",
            "--profile",
            "safety",
            "--run-dir",
            str(run),
            "--remap",
            "g1_bridge:/diagnostics:=/diagnostics_nowhere",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert up.returncode == 0, up.stderr
    all_pids = list(node_pids(run).values())
    try:
        t0 = time.monotonic()
        wait_for(lambda: (run / "g1_bridge.deaf").is_file(), 60, "the deaf g1_bridge to leave")
        print(f"deaf g1_bridge left {time.monotonic() - t0:.1f} s after the graph was up (hearing timeout 3 s)")
        reason = (run / "g1_bridge.deaf").read_text()
        # either verdict fits: it misses peers the others hear, and it is heard by nobody
        assert reason.startswith(("deaf: no /diagnostics from", "mute: none of the")), reason
        wait_for(lambda: int((run / "g1_bridge.restarts").read_text()) >= 1, 30, "g1_bridge restarted")
        all_pids.append(int((run / "g1_bridge.pid").read_text()))
        log = (run / "supervisor.log").read_text()
        assert f"g1_bridge left the graph ({reason.strip()})" in log and "g1_bridge died (rc=75)" in log
        bridge_log = (run / "logs" / "g1_bridge.log").read_text()
        assert "leaving the graph so that the supervisor restarts this node" in bridge_log
        time.sleep(4.0)  # more than the hearing timeout again: the others still stay
        for name in ("sim", "mpc_filter"):
            assert (run / f"{name}.restarts").read_text().strip() == "0" and not (run / f"{name}.deaf").exists()
            assert f"{name} left the graph" not in (run / "supervisor.log").read_text()
    finally:
        down = graph("down", "--run-dir", str(run))
    assert down.returncode == 0
    wait_for(lambda: not any(alive(p) for p in all_pids), 15, "all nodes to exit")


def test_sigint_to_foreground_supervisor_stops_every_node(tmp_path):
    run = tmp_path / "graph"
    sup = subprocess.Popen(
        ["bash", str(GRAPH), "up", "--profile", "bridge", "--run-dir", str(run), "--foreground"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=os.environ.copy(),
    )
    try:
        wait_for(lambda: (run / "graph.ready").is_file() or sup.poll() is not None, 120, "graph ready")
        assert sup.poll() is None, sup.stdout.read()
        pids = node_pids(run)
        assert len(pids) == 2
        sup.send_signal(signal.SIGINT)
        assert sup.wait(timeout=30) == 0
    finally:
        if sup.poll() is None:
            sup.kill()
    assert not any(alive(p) for p in pids.values())
    assert all((run / f"{n}.state").read_text().strip() == "stopped" for n in pids)


def test_unknown_profile_is_a_clear_error(tmp_path):
    res = graph("up", "--profile", "nope", "--run-dir", str(tmp_path / "g"), "--foreground")
    assert res.returncode == 2
    assert "unknown profile" in res.stderr


def test_profile_overrides_are_validated_and_listed(tmp_path):
    from robogesture.graph_profiles import load_profile

    specs, overrides = load_profile("sim")
    assert [s.name for s in specs][-1] == "tokenizer"
    # start waves: every stage loads at once; the audio source starts once they all listen
    assert {s.name: s.wave for s in specs} == {
        "recorder": 0,
        "sim": 0,
        "g1_bridge": 0,
        "mpc_filter": 0,
        "generator": 0,
        "aligner": 0,
        "tokenizer": 1,
    }
    assert [s.wave for s in load_profile("bridge")[0]] == [0, 1]  # a flat list: one node per wave
    assert "tokenizer:wait_for_subscribers:=2" in overrides  # the aligner and the recorder both listen
    specs, overrides = load_profile("robot")
    assert "g1_bridge:backend:=unitree" in overrides and "sim" not in [s.name for s in specs]
    assert load_profile("bridge")[1] == ["g1_bridge:return_to_rest:=true"]
    assert "g1_bridge:return_to_rest:=true" in load_profile("sim")[1]  # the simulated robot rests after speaking
    assert not any("return_to_rest" in o for o in overrides)  # the real one holds where it stopped

    from robogesture.graph_profiles import load_policy

    assert load_policy("robot").no_restart == ("g1_bridge",)  # a person restarts the real robot's bridge
    assert load_policy("sim").no_restart == () and load_policy("sim").heartbeat_timeout > 0
    assert load_policy("converse").nice == (("sim", 10), ("recorder", 10)) and load_policy("robot").nice == ()

    bad = tmp_path / "graph.yaml"
    bad.write_text(
        "nodes:\n  sim: {package: robogesture_sim, executable: sim, params: sim.yaml}\n"
        "profiles:\n  p: {nodes: [sim], set: ['g1_bridge:backend:=unitree']}\n"
    )
    with pytest.raises(KeyError, match="NODE:PARAM:=VALUE for one of its nodes"):
        load_profile("p", bad)
    bad.write_text(
        "nodes:\n  sim: {package: robogesture_sim, executable: sim, params: sim.yaml}\n"
        "profiles:\n  p: {nodes: [[sim], sim]}\n"
    )
    with pytest.raises(KeyError, match="twice"):
        load_profile("p", bad)
    bad.write_text(
        "nodes:\n  sim: {package: robogesture_sim, executable: sim, params: sim.yaml}\n"
        "profiles:\n  p: {nodes: [sim], no_restart: [g1_bridge]}\n"
    )
    with pytest.raises(KeyError, match="does not start"):
        load_policy("p", bad)
    for nice, match in (
        ("{g1_bridge: 5}", "does not start"),
        ("{sim: 25}", "0-19"),
        ("{sim: -5}", "0-19"),
        ("{sim: high}", "0-19"),
        ("[sim]", "map node names"),
    ):
        bad.write_text(
            "nodes:\n  sim: {package: robogesture_sim, executable: sim, params: sim.yaml}\n"
            f"profiles:\n  p: {{nodes: [sim], nice: {nice}}}\n"
        )
        with pytest.raises(KeyError, match=match):
            load_policy("p", bad)
