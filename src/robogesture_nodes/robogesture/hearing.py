"""Does a node still hear the graph? The check behind a restarted node that is matched but deaf.

Fast DDS's shared-memory transport can leave a process that replaced a SIGKILLed one matched to
its publishers but receiving nothing (eProsima/Fast-DDS#2811, #5053, #5469; reproduced with
``scripts/diagnostics/deaf_restart.py``). Discovery runs over UDP, so the graph looks healthy; only
the data never arrives. Every RoboGesture node publishes /diagnostics at 1 Hz, so each node can
tell whether it hears the others: :class:`HearingCheck` keeps when each peer was last heard and,
from the supervisor's heartbeat files (which say which peers are running and which peers each of
them hears), decides when this node should leave the graph so that the supervisor restarts it (a
restart usually gets a working transport again).

The rules (``timeout`` seconds, default 6: six diagnostics periods):

- A peer counts once it has been *running* for ``timeout``: its heartbeat file newer than
  ``fresh_s`` the whole time (a hung or stopped peer is not running, so its silence is not ours).
- **deaf**: this node heard none of the running peers' /diagnostics for ``timeout`` while one of
  them hears it, or it did not hear a peer that another running node hears; or, on one of its input topics, nothing
  arrived for ``timeout`` although a running publisher published messages (its heartbeat's count rose)
  that had ``GRACE_S`` to arrive (a large message can be lost where a small /diagnostics one
  still gets through).
- **mute**: no running peer hears this node's /diagnostics while they hear each other (a node cut
  off both ways leaves this way; two nodes that do not hear each other can't tell whose fault it
  is, and both stay); or, on one of its output topics, none of the running subscribers (settled
  or not) received anything for ``3 * timeout`` although this node published messages to them
  that had ``GRACE_S`` to arrive (longer than the subscribers' own verdict: a deaf subscriber
  restarts first; if it comes back deaf again and again, the publisher is the one to restart).
  What is published while no subscriber runs counts against nobody.
- A verdict needs two checks in a row, and a check that comes more than ``2 * period`` after the
  previous one (the node was stopped or blocked) starts the count again: after a stall the
  queued messages are read before anyone is judged.

All times are the wall clock (``time.time()``): heartbeat files are compared across processes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple


@dataclass(frozen=True)
class Peer:
    """What the heartbeat folder says about another node."""

    running: bool  # its heartbeat is newer than HearingCheck.fresh_s
    hears: frozenset[str] = frozenset()  # the peers whose /diagnostics it heard within its timeout
    published: Mapping[str, int] = field(default_factory=dict)  # topic -> messages it published so far
    received: Mapping[str, float] = field(default_factory=dict)  # topic -> when it last received a message
    written: float = 0.0  # when it wrote this (its heartbeat): the counts are those of that instant


GRACE_S = 2.0  # s a published message may take to arrive before its absence counts
MATCH_S = 2.0  # s a subscriber that just started may take to match before what it misses counts


@dataclass(frozen=True)
class Topic:
    """One of this node's input or output topics: the other end's node names, and our own traffic."""

    peers: tuple[str, ...]  # the publishers (an input) or subscribers (an output), from the ROS graph
    last: float = 0.0  # an input: when this node last received a message on it (0: never)
    count: int = 0  # an output: messages this node published on it so far


class _Out(NamedTuple):
    """An output topic's state: our count after the subscribers' last message (or a new subscriber),
    since when nothing arrived, when the count first rose since, the subscriber instances
    ((name, running since) pairs) and when a subscriber last ran."""

    count: int
    since: float
    rise: float | None
    instances: tuple[tuple[str, float], ...]
    seen: float


class HearingCheck:
    """ROS-free; call :meth:`heard` for every peer message and :meth:`check` once per period."""

    def __init__(self, name: str, timeout: float = 6.0, period: float = 1.0, fresh_s: float = 3.0) -> None:
        if not (timeout > 0 and period > 0 and fresh_s > 0):
            raise ValueError("timeout, period and fresh_s must be > 0")
        self.name = name
        self.timeout = timeout
        self.period = period
        self.fresh_s = fresh_s
        self._last_heard: dict[str, float] = {}
        self._running_since: dict[str, float] = {}
        self._since: float | None = None  # start of the current judging window (start, or after a stall)
        self._last_check: float | None = None
        self._pending: str | None = None  # the previous check's verdict
        # (topic, publisher) -> its count and heartbeat time after our last message, and the heartbeat
        # time by which it had published more
        self._in_ref: dict[tuple[str, str], tuple[int, float, float | None]] = {}
        self._out_ref: dict[str, _Out] = {}  # output topic -> what its subscribers missed

    def heard(self, peer: str, now: float) -> None:
        if peer != self.name:
            self._last_heard[peer] = now

    def hears(self, now: float) -> list[str]:
        """The peers heard within ``timeout`` (what this node writes into its heartbeat)."""
        return sorted(p for p, t in self._last_heard.items() if now - t <= self.timeout)

    def check(
        self,
        now: float,
        peers: Mapping[str, Peer],
        inputs: Mapping[str, Topic] | None = None,
        outputs: Mapping[str, Topic] | None = None,
    ) -> str | None:
        """A reason to leave the graph (two checks in a row agree), or None. Checks closer together
        than half a period (an extra publish between timer ticks) judge nothing."""
        if self._last_check is not None and now - self._last_check < 0.5 * self.period:
            return None
        if self._last_check is None or now - self._last_check > 2 * self.period:
            self._since, self._pending = now, None  # started, or resumed after a stall
            self._in_ref.clear()
            self._out_ref.clear()
        self._last_check = now
        for name, peer in peers.items():
            if peer.running:
                self._running_since.setdefault(name, now)
            else:
                self._running_since.pop(name, None)
        for name in set(self._running_since) - set(peers):
            del self._running_since[name]
        verdict = self._verdict(now, peers) or self._traffic(now, peers, inputs or {}, outputs or {})
        confirmed = verdict if verdict is not None and self._pending is not None else None
        self._pending = verdict
        return confirmed

    def _verdict(self, now: float, peers: Mapping[str, Peer]) -> str | None:
        assert self._since is not None
        if now - self._since < self.timeout:
            return None
        settled = self._settled(now, tuple(self._running_since))
        if not settled:
            return None
        unheard = [n for n in settled if now - self._last_heard.get(n, -math.inf) > self.timeout]
        heard_by = [n for n in settled if self.name in peers[n].hears]
        if unheard and len(unheard) == len(settled) and heard_by:  # they hear us: our reading is broken
            return (
                f"deaf: no /diagnostics from any of the {len(settled)} running nodes for {self.timeout:g} s "
                f"(while {heard_by[0]} hears this one)"
            )
        for n in unheard:
            witnesses = [w for w in settled if w != n and n in peers[w].hears]
            if witnesses:
                return f"deaf: no /diagnostics from {n} for {self.timeout:g} s while {witnesses[0]} hears it"
        listeners = [n for n in settled if peers[n].hears]  # peers that hear anyone at all
        if listeners and not any(self.name in peers[n].hears for n in listeners):
            return f"mute: none of the {len(listeners)} running nodes that hear the graph hears this one"
        return None

    def _settled(self, now: float, names: tuple[str, ...]) -> tuple[str, ...]:
        """The running peers among ``names`` that both this node and they have been for ``timeout``."""
        return tuple(
            sorted(
                n
                for n in set(names)
                if n != self.name and n in self._running_since and now - self._both_since(n) >= self.timeout
            )
        )

    def _traffic(
        self, now: float, peers: Mapping[str, Peer], inputs: Mapping[str, Topic], outputs: Mapping[str, Topic]
    ) -> str | None:
        for key in [k for k in self._in_ref if k[1] not in self._settled(now, inputs.get(k[0], Topic(())).peers)]:
            del self._in_ref[key]  # a publisher that stopped running (or left the topic) starts afresh
        for topic, t in sorted(inputs.items()):
            for pub in self._settled(now, t.peers):
                count, written = peers[pub].published.get(topic, 0), peers[pub].written
                key = (topic, pub)
                ref = self._in_ref.get(key)
                if ref is None or count < ref[0] or t.last >= ref[1]:
                    self._in_ref[key] = ref = (count, max(written, t.last), None)  # a message came: start again
                elif count > ref[0] and ref[2] is None and written > ref[1]:
                    self._in_ref[key] = ref = (ref[0], ref[1], written)  # published after ref[1], by `written`
                # those messages had GRACE_S to arrive, and none did
                if ref[2] is not None and now - ref[2] > GRACE_S and now - ref[1] > self.timeout:
                    return f"deaf: nothing on {topic} for {now - ref[1]:.0f} s while {pub} published {count - ref[0]}"
        mute_after = 3 * self.timeout
        for topic, t in sorted(outputs.items()):
            # running subscribers, settled or not: a subscriber that restarts every few seconds for
            # not hearing us never settles, and that is the case to catch
            subs = {n: self._running_since[n] for n in set(t.peers) if n != self.name and n in self._running_since}
            ref = self._out_ref.get(topic)
            if not subs:  # nobody to hear: what we publish meanwhile counts against nobody
                if ref is not None and now - ref.seen > self.timeout:
                    del self._out_ref[topic]  # gone for long: start afresh when one comes
                elif ref is not None:
                    self._out_ref[topic] = ref._replace(count=t.count)  # a restart's gap
                continue
            instances = tuple(sorted(subs.items()))
            got = max(peers[n].received.get(topic, 0.0) for n in subs)
            if ref is None or t.count < ref.count or got >= ref.since:
                ref = _Out(t.count, now, None, instances, now)  # a subscriber received: start again
            else:
                if instances != ref.instances:  # a new subscriber: only what it misses counts
                    ref = ref._replace(count=t.count, rise=None, instances=instances)
                if now - max(subs.values()) < MATCH_S:  # the newest one may not have matched yet
                    ref = ref._replace(count=t.count)
                elif t.count > ref.count and ref.rise is None:
                    ref = ref._replace(rise=now)  # the first message since, to a matched subscriber
                ref = ref._replace(seen=now)
            self._out_ref[topic] = ref
            if ref.rise is not None and now - ref.rise > GRACE_S and now - ref.since > mute_after:
                return (
                    f"mute: none of {', '.join(sorted(subs))} received {topic} for {now - ref.since:.0f} s "
                    f"while this node published {t.count - ref.count}"
                )
        return None

    def _both_since(self, name: str) -> float:
        """Since when ``name`` and this node have both been running (and judging)."""
        assert self._since is not None
        return max(self._running_since[name], self._since)
