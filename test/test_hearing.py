"""HearingCheck (robogesture/hearing.py) on a simulated clock: when a node must leave the graph."""

from __future__ import annotations

import pytest

from robogesture.hearing import HearingCheck, Peer, Topic


def peers(running: dict[str, bool], hears: dict[str, set[str]] | None = None) -> dict[str, Peer]:
    hears = hears or {}
    return {n: Peer(running=r, hears=frozenset(hears.get(n, set()))) for n, r in running.items()}


def run(check: HearingCheck, t0: float, t1: float, view, hear: set[str]) -> list[tuple[float, str]]:
    """One check per second from t0 to t1; ``hear`` the peers whose /diagnostics arrive; ``view(t)`` the folder."""
    verdicts = []
    t = t0
    while t <= t1 + 1e-9:
        for p in hear:
            check.heard(p, t - 0.5)
        reason = check.check(t, view(t))
        if reason is not None:
            verdicts.append((t, reason))
        t += 1.0
    return verdicts


ALL = {"sim": True, "generator": True, "mpc_filter": True}
HEARS_ALL = {"sim": {"generator", "mpc_filter"}, "generator": {"sim", "mpc_filter"}, "mpc_filter": {"sim", "generator"}}


def test_a_node_that_hears_everyone_stays():
    check = HearingCheck("mpc_filter")
    assert run(check, 0, 60, lambda t: peers(ALL, HEARS_ALL), {"sim", "generator"}) == []
    assert check.hears(60.0) == ["generator", "sim"]


def test_a_node_that_hears_nobody_leaves_after_the_timeout_and_a_second_check():
    check = HearingCheck("mpc_filter", timeout=6.0)
    verdicts = run(check, 0, 30, lambda t: peers(ALL, HEARS_ALL), set())
    assert verdicts, "a deaf node was not noticed"
    t, reason = verdicts[0]
    assert 7.0 <= t <= 8.0, t  # 6 s of running peers, then two checks in a row
    assert (
        reason.startswith("deaf: no /diagnostics from any of the 2 running nodes")
        and "while generator hears this one" in reason
    )


def test_a_node_cut_off_both_ways_is_mute_and_two_strangers_both_stay():
    """The generator neither hears nor is heard: the others hear each other, so it is the odd one
    (it misses a peer that another hears; not heard while writing, it is also mute). With only
    two nodes that do not hear each other there is no telling whose fault it is."""
    hears = {"sim": {"mpc_filter"}, "generator": set(), "mpc_filter": {"sim"}}
    verdicts = run(HearingCheck("generator"), 0, 30, lambda t: peers(ALL, hears), set())
    assert verdicts and verdicts[0][1] == "deaf: no /diagnostics from mpc_filter for 6 s while sim hears it"
    hears_it = {**hears, "generator": {"sim", "mpc_filter"}}  # it hears them, they do not hear it
    verdicts = run(HearingCheck("generator"), 0, 30, lambda t: peers(ALL, hears_it), {"sim", "mpc_filter"})
    assert verdicts and verdicts[0][1].startswith("mute: none of the 2 running nodes that hear the graph")
    assert run(HearingCheck("sim"), 0, 30, lambda t: peers(ALL, hears), {"mpc_filter"}) == []
    two = {"sim": True, "g1_bridge": True}
    assert run(HearingCheck("sim"), 0, 30, lambda t: peers(two, {"g1_bridge": set()}), set()) == []
    assert run(HearingCheck("g1_bridge"), 0, 30, lambda t: peers(two, {"sim": set()}), set()) == []


def test_not_hearing_one_peer_that_others_hear_is_deaf():
    check = HearingCheck("mpc_filter")
    verdicts = run(check, 0, 20, lambda t: peers(ALL, HEARS_ALL), {"sim"})
    assert verdicts and "from generator" in verdicts[0][1] and "while sim hears it" in verdicts[0][1]


def test_a_peer_nobody_hears_is_not_our_fault():
    """The generator's writes are lost for everyone: the mpc_filter stays; the generator is mute."""
    hears = {"sim": {"mpc_filter"}, "generator": {"sim", "mpc_filter"}, "mpc_filter": {"sim"}}
    assert run(HearingCheck("mpc_filter"), 0, 30, lambda t: peers(ALL, hears), {"sim"}) == []
    verdicts = run(HearingCheck("generator"), 0, 30, lambda t: peers(ALL, hears), {"sim", "mpc_filter"})
    assert verdicts and verdicts[0][1].startswith("mute:")


def test_a_hung_peer_is_not_deafness():
    """The generator is SIGSTOPped at t=20: its heartbeat goes stale (not running) before the silence counts."""
    check = HearingCheck("mpc_filter", timeout=6.0, fresh_s=3.0)

    def view(t):
        return peers({**ALL, "generator": t < 20 + 3.0}, HEARS_ALL)

    hear = {"sim", "generator"}
    verdicts = run(check, 0, 19, view, hear)
    verdicts += run(check, 20, 60, view, {"sim"})
    assert verdicts == []


def test_a_stall_of_this_node_restarts_the_count():
    """Stopped for 30 s (SIGSTOP, a blocked executor): the first checks after it judge nothing."""
    check = HearingCheck("mpc_filter")
    assert run(check, 0, 10, lambda t: peers(ALL, HEARS_ALL), {"sim", "generator"}) == []
    # resumed at t=40: the queued messages are read after this first check
    assert check.check(40.0, peers(ALL, HEARS_ALL)) is None
    assert run(check, 41, 60, lambda t: peers(ALL, HEARS_ALL), {"sim", "generator"}) == []


def test_a_restarted_peer_gets_its_grace_again():
    check = HearingCheck("mpc_filter", timeout=6.0)
    assert run(check, 0, 10, lambda t: peers(ALL, HEARS_ALL), {"sim", "generator"}) == []
    # the generator restarts at t=11 (its heartbeat file is gone, then new) and is heard from t=15 on
    assert run(check, 11, 12, lambda t: peers({**ALL, "generator": False}, HEARS_ALL), {"sim"}) == []
    assert run(check, 13, 14, lambda t: peers(ALL, HEARS_ALL), {"sim"}) == []
    assert run(check, 15, 40, lambda t: peers(ALL, HEARS_ALL), {"sim", "generator"}) == []


def test_alone_or_only_with_itself_there_is_nothing_to_judge():
    check = HearingCheck("sim")
    assert run(check, 0, 30, lambda t: peers({"sim": True}), set()) == []


def test_bad_settings_are_refused():
    with pytest.raises(ValueError):
        HearingCheck("x", timeout=0)


def traffic_run(check, t0, t1, view, inputs=None, outputs=None):
    verdicts = []
    t = t0
    while t <= t1 + 1e-9:
        for p in ("sim", "generator", "mpc_filter"):
            check.heard(p, t - 0.5)
        reason = check.check(t, view(t), inputs(t) if inputs else None, outputs(t) if outputs else None)
        if reason is not None:
            verdicts.append((t, reason))
        t += 1.0
    return verdicts


def generator(t: float, published: int) -> Peer:
    """The generator's heartbeat at t (written 0.1 s before each check)."""
    return Peer(True, frozenset({"sim", "mpc_filter"}), {"/gesture/motion_raw": published}, written=t - 0.1)


def test_a_lost_input_topic_is_deaf_although_diagnostics_arrive():
    """The generator publishes a chunk every second (t=0.2, 1.2 ...); the mpc_filter hears its
    /diagnostics, but no chunk arrives after the one of t=20.2."""
    check = HearingCheck("mpc_filter", timeout=6.0)

    def view(t):
        return {**peers(ALL, HEARS_ALL), "generator": generator(t, int(t - 0.1 - 0.2) + 1)}

    def inputs(t):
        return {"/gesture/motion_raw": Topic(("generator",), last=min(int(t - 0.2) + 0.2, 20.2))}

    verdicts = traffic_run(check, 0, 40, view, inputs=inputs)
    assert verdicts, "a lost input topic was not noticed"
    t, reason = verdicts[0]
    assert 20.2 + 6 <= t <= 20.2 + 6 + 3, t  # nothing for 6 s while chunks were published, then 2 checks
    assert reason.startswith("deaf: nothing on /gesture/motion_raw") and "while generator published" in reason


def test_an_idle_input_topic_or_one_that_arrives_is_fine():
    # chunks every second that all arrive, 0.05 s after they are published
    check = HearingCheck("mpc_filter", timeout=6.0)

    def view(t):
        return {**peers(ALL, HEARS_ALL), "generator": generator(t, int(t - 0.1 - 0.2) + 1)}

    def inputs(t):
        return {"/gesture/motion_raw": Topic(("generator",), last=int(t - 0.25) + 0.25)}

    assert traffic_run(check, 0, 40, view, inputs=inputs) == []
    # one utterance (5 chunks at t=3) and then nothing; then one chunk after a long silence
    check = HearingCheck("mpc_filter", timeout=6.0)

    def view(t):
        return {**peers(ALL, HEARS_ALL), "generator": generator(t, (5 if t > 3.2 else 0) + (t > 30.2))}

    def inputs(t):
        return {"/gesture/motion_raw": Topic(("generator",), last=30.05 if t > 30.05 else 3.05 if t > 3.05 else 0.0)}

    assert traffic_run(check, 0, 45, view, inputs=inputs) == []


def test_an_output_nobody_receives_is_mute_after_three_timeouts():
    """The generator publishes every second; the mpc_filter's heartbeat says it received the last
    chunk at t=10 (its own transport is fine: it hears the graph's /diagnostics)."""
    check = HearingCheck("generator", timeout=6.0)

    def mpc(t):
        return Peer(True, frozenset({"sim", "generator"}), {}, {"/gesture/motion_raw": min(t - 0.5, 10.0)}, t - 0.1)

    def view(t):
        return {**peers(ALL, HEARS_ALL), "mpc_filter": mpc(t)}

    def outputs(t):
        return {"/gesture/motion_raw": Topic(("mpc_filter",), count=int(t))}

    verdicts = traffic_run(check, 0, 60, view, outputs=outputs)
    assert verdicts and verdicts[0][1].startswith("mute: none of mpc_filter received /gesture/motion_raw")
    assert 10 + 18 <= verdicts[0][0] <= 10 + 18 + 3, verdicts[0][0]
    # the same while the chunks arrive: nothing to say
    check = HearingCheck("generator", timeout=6.0)

    def mpc_receiving(t):
        return Peer(True, frozenset({"sim", "generator"}), {}, {"/gesture/motion_raw": t - 0.5}, t - 0.1)

    assert (
        traffic_run(check, 0, 60, lambda t: {**peers(ALL, HEARS_ALL), "mpc_filter": mpc_receiving(t)}, outputs=outputs)
        == []
    )


def test_what_was_published_while_no_subscriber_ran_is_not_mute():
    """The mpc_filter is down from t=5 to t=15 while the generator publishes; back, it is healthy,
    and the generator then publishes nothing (a pause in the speech): not mute."""
    check = HearingCheck("generator", timeout=6.0)

    def view(t):
        running = {**ALL, "mpc_filter": not 5 <= t < 15}
        mpc = Peer(
            running["mpc_filter"],
            frozenset({"sim", "generator"}),
            {},
            {"/gesture/motion_raw": 4.5 if t < 15 else 0.0},
            t - 0.1,
        )
        return {**peers(running, HEARS_ALL), "mpc_filter": mpc}

    def outputs(t):
        return {"/gesture/motion_raw": Topic(("mpc_filter",), count=int(min(t, 14)))}

    assert traffic_run(check, 0, 60, view, outputs=outputs) == []


def test_a_publisher_whose_subscribers_keep_coming_back_deaf_is_mute():
    """The mpc_filter restarts every 8 s (it never gets a chunk and leaves, as the deaf rule says);
    the generator's writes are what is broken: it must leave, although no subscriber settles."""
    check = HearingCheck("generator", timeout=6.0)

    def view(t):
        up = (t % 8.0) >= 1.0  # 1 s of restart gap every 8 s
        mpc = Peer(up, frozenset({"sim", "generator"}), {}, {"/gesture/motion_raw": 4.0}, t - 0.1)
        return {**peers({**ALL, "mpc_filter": up}, HEARS_ALL), "mpc_filter": mpc}

    def outputs(t):
        return {"/gesture/motion_raw": Topic(("mpc_filter",), count=int(t))}

    verdicts = traffic_run(check, 0, 60, view, outputs=outputs)
    assert verdicts and verdicts[0][1].startswith("mute: none of mpc_filter received /gesture/motion_raw")
    assert verdicts[0][0] <= 4 + 18 + 8 + 3, verdicts[0][0]


def test_a_hung_subscriber_replaced_while_the_publisher_is_silent_is_not_mute():
    """The generator published to a mpc_filter that hung at t=10 (its heartbeat stale from 13);
    the restarted one runs from 15 and hears fine, but the generator says nothing after t=12."""
    check = HearingCheck("generator", timeout=6.0)

    def view(t):
        up = not 13 <= t < 15
        mpc = Peer(up, frozenset({"sim", "generator"}), {}, {"/gesture/motion_raw": 9.5 if t < 15 else 0.0}, t - 0.1)
        return {**peers({**ALL, "mpc_filter": up}, HEARS_ALL), "mpc_filter": mpc}

    def outputs(t):
        return {"/gesture/motion_raw": Topic(("mpc_filter",), count=int(min(t, 12)))}

    assert traffic_run(check, 0, 60, view, outputs=outputs) == []
