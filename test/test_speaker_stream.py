"""robogesture.dialogue.speaker_stream: the speaker node's stream logic, ROS-free, on a simulated clock.

Each reply's sentences come from a script that hands them out as SentenceStreamer does (each ready
at a clock time of its own, a failed one empty) with audio the test makes; the blocks, their
stamps and the clock time each went out are checked: one utterance per reply, contiguous stamps,
sentence gaps, silence while a sentence is late, catching up after a stall, the end flag, the
events and their words, the queue, interrupts, errors and stop.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np
import pytest

from robogesture.audio.source_runner import SourceClock
from robogesture.audio.sources import AudioBlock
from robogesture.diagnostics import ERROR, OK, WARN
from robogesture.dialogue.speaker_stream import UNTIL_MARGIN_S, ReplySpeaker
from robogesture.dialogue.speech import SentenceStreamer, SpokenSentence
from robogesture.utterance import ahead_delay_of

SR = 22050
T = 1_700_000_000.0  # the ROS (epoch) time base, like the node's
DELAY = 1.5  # the playout delay delay_for gives
GAP = 0.15
EPS = 1e-6  # s: stamps near 1.7e9 s are float64 to 0.24 us


class SimClock(SourceClock):
    """The audio clock and a monotonic clock; waiting advances both. ``stall(at, s)``: once the
    clock passes ``at`` the thread is not scheduled for ``s`` more seconds; ``at(t, fn)`` runs
    ``fn`` once the clock passes ``t`` (a reply arriving, a stop)."""

    def __init__(self, t: float = T) -> None:
        super().__init__()
        self.t, self.mono = t, 0.0
        self._later: list[tuple[float, object]] = []

    def now(self) -> float:
        return self.t

    def monotonic(self) -> float:
        return self.mono

    def advance(self, seconds: float) -> None:
        self.t += seconds
        self.mono += seconds
        due = [(t, fn) for t, fn in self._later if self.t >= t]
        self._later = [(t, fn) for t, fn in self._later if self.t < t]
        for _, fn in due:
            fn()

    def wait(self, stop: threading.Event, seconds: float) -> bool:
        assert seconds > 0
        self.advance(seconds)
        return stop.is_set()

    def at(self, t: float, fn) -> None:
        self._later.append((t, fn))

    def stall(self, at: float, seconds: float) -> None:
        self.at(at, lambda: self.advance(seconds))


@dataclass
class Planned:
    text: str
    seconds: float  # of audio
    ready: float  # clock time it is synthesized by
    fails: bool = False


class Script:
    """A reply's sentences handed out on the clock the way SentenceStreamer.get does."""

    WAITING = SentenceStreamer.WAITING

    def __init__(self, clock: SimClock, plan: list[Planned]) -> None:
        self.clock, self.plan = clock, plan
        self.sentences = [p.text for p in plan]
        self.errors: list[str] = []
        self.closed = False
        self._next = 0

    def get(self, timeout: float = 0.1):
        if self._next >= len(self.plan):
            return None
        p = self.plan[self._next]
        if self.clock.t < p.ready:
            self.clock.advance(timeout)
            return self.WAITING
        i, self._next = self._next, self._next + 1
        last = i == len(self.plan) - 1
        if p.fails:
            self.errors.append(f"sentence {i}: RuntimeError: no voice")
            return SpokenSentence(i, p.text, np.zeros(0, np.float32), SR, 0.1, 0.0, last)
        return SpokenSentence(i, p.text, audio(p.seconds, i), SR, 0.1, 0.0, last, word_times(p.text, p.seconds))

    def close(self) -> None:
        self.closed = True


def audio(seconds: float, k: int) -> np.ndarray:
    n = int(round(seconds * SR))
    return (0.3 * np.sin(2 * np.pi * (200 + 50 * k) * np.arange(n) / SR) + 0.01).astype(np.float32)


def word_times(text: str, seconds: float) -> list[tuple[str, float, float]]:
    words = text.split()
    step = seconds / len(words)
    return [(w, i * step, (i + 1) * step) for i, w in enumerate(words)]


class Voice:
    """The sentence factory: the script planned for each text; records what it was asked."""

    def __init__(self, clock: SimClock) -> None:
        self.clock, self.plans, self.calls = clock, {}, []

    def __call__(self, text: str, engine: str, voice, seed: int = 0, **prosody) -> Script:
        self.calls.append({"text": text, "engine": engine, "seed": seed, **prosody})
        plan = self.plans[text]
        if isinstance(plan, Exception):
            raise plan
        return Script(self.clock, plan)


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, m: str) -> None:
        self.lines.append(("info", m))

    def warning(self, m: str) -> None:
        self.lines.append(("warning", m))

    def error(self, m: str) -> None:
        self.lines.append(("error", m))


class Rig:
    """A speaker on a simulated clock with what it published: (clock time, block) and the events."""

    def __init__(self, **kw) -> None:
        self.clock = SimClock()
        self.voice = Voice(self.clock)
        self.blocks: list[tuple[float, AudioBlock]] = []
        self.events: list[dict] = []
        self.log = Log()
        kw = {"engine": "espeak", "block_s": 0.02, "lead_s": 0.1, "fill_lead_s": 0.1, "sentence_gap": GAP, **kw}
        self.speaker = ReplySpeaker(
            self._publish, self.events.append, self.clock, self._delay, sentences=self.voice, log=self.log, **kw
        )

    def _publish(self, b: AudioBlock) -> None:
        self.blocks.append((self.clock.t, b))

    @staticmethod
    def _delay(t0: float, utterance_id: str = "") -> float:
        assert t0 > T - 1
        return ahead_delay_of(utterance_id) or DELAY

    def say(self, rid: str, plan: list[Planned] | Exception, text: str | None = None, **reply) -> None:
        text = text or rid
        self.voice.plans[text] = plan
        self.speaker.enqueue({"reply_id": rid, "text": f"  {text} ", **reply})

    def of(self, rid: str) -> tuple[list[float], list[AudioBlock]]:
        got = [(t, b) for t, b in self.blocks if b.utterance_id == rid]
        return [t for t, _ in got], [b for _, b in got]


def timeline(blocks: list[AudioBlock]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stamps, durations and the step from each block's end to the next one's stamp."""
    stamps = np.array([b.t0 for b in blocks])
    durs = np.array([len(b.samples) / b.sample_rate for b in blocks])
    return stamps, durs, stamps[1:] - (stamps[:-1] + durs[:-1])


def test_a_reply_streams_as_one_utterance_sentence_by_sentence_paced_lead_s_ahead():
    rig = Rig()
    plan = [Planned("let me check", 0.5, T + 0.3), Planned("ah yes", 0.3, T + 0.3), Planned("the third one", 0.4, T)]
    rig.say("reply#7", plan, tempo=1.5)
    assert rig.speaker.step() and rig.speaker.state == "idle"
    sent_at, blocks = rig.of("reply#7")
    assert len(blocks) == len(rig.blocks) and [b.seq for b in blocks] == list(range(len(blocks)))
    assert [b.end_of_utterance for b in blocks] == [False] * (len(blocks) - 1) + [True]
    stamps, durs, steps = timeline(blocks)
    assert stamps[0] == pytest.approx(T + 0.3, abs=0.011)  # when the first sentence's audio was ready
    # contiguous within a sentence, sentence_gap between sentences; 0.02 s blocks (stamps on the
    # epoch time base: float64 resolves 0.24 us there)
    assert np.sum(np.abs(steps) > EPS) == 2 and steps[np.abs(steps) > EPS] == pytest.approx([GAP, GAP])
    # the first block goes out at once with the lead_s already due (whole blocks), then 0.02 s blocks,
    # each released lead_s before its audio time (never later than one clock step after that)
    assert durs[0] == pytest.approx(0.1, abs=0.02 + EPS) and np.allclose(durs[1:], 0.02)
    lead = stamps - np.array(sent_at)
    assert lead[0] == 0 and np.all(lead[1:] <= 0.1 + EPS) and np.all(lead[1:] >= 0.1 - 0.02 - EPS)
    # the blocks carry the sentences' audio, nothing else
    x = np.concatenate([b.samples for b in blocks])
    np.testing.assert_array_equal(x, np.concatenate([audio(p.seconds, i) for i, p in enumerate(plan)]))
    ev = rig.events
    assert [e["event"] for e in ev] == ["start", "sentence", "sentence", "end"]
    assert [e.get("sentence") for e in ev] == [0, 1, 2, None]
    assert all(e["reply_id"] == "reply#7" and e["audio_utterance_id"] == "reply#7" for e in ev)
    starts = [stamps[0], stamps[0] + 0.5 + GAP, stamps[0] + 0.8 + 2 * GAP]
    for e, t0, p in zip(ev[:3], starts, plan, strict=True):
        assert e["t_audio_start"] == pytest.approx(t0, abs=EPS) and e["text"] == p.text
        assert e["words"][0][1] == pytest.approx(t0, abs=1e-4) and e["words"][-1][2] == pytest.approx(t0 + p.seconds)
        assert e["speaking_until"] == pytest.approx(t0 + p.seconds + DELAY + UNTIL_MARGIN_S)
        assert e["t_reply_received"] == T and e["tts_first_audio_s"] == pytest.approx(stamps[0] - T)
    assert ev[-1]["t_audio_start"] == stamps[0] and ev[-1]["t_audio_end"] == pytest.approx(stamps[-1] + durs[-1])
    assert ev[-1]["speaking_until"] == pytest.approx(stamps[-1] + durs[-1] + DELAY + UNTIL_MARGIN_S)
    # the reply's text, stripped, at the tempo's speaking rate (espeak: 175 words a minute x tempo)
    assert rig.voice.calls == [{"text": "reply#7", "engine": "espeak", "seed": 0, "rate": 262}]
    level, message, values = rig.speaker.status()
    assert (level, message) == (OK, "idle: 1 replies spoken")
    assert values["sentences"] == 3 and values["blocks"] == len(blocks) and values["late_sentences"] == 0
    assert values["tts_first_audio_ms_median"] == pytest.approx((stamps[0] - T) * 1e3)
    assert ("info", f"reply#7 spoken: {len(blocks)} blocks from t={stamps[0]:.3f}") in rig.log.lines


def test_a_late_sentence_is_bridged_with_silence_so_the_utterance_never_splits():
    rig = Rig()
    rig.say("reply#8", [Planned("first part", 0.4, T), Planned("then more", 0.3, T + 1.2)], tempo=None)
    rig.speaker.step()
    _, blocks = rig.of("reply#8")
    stamps, durs, steps = timeline(blocks)
    assert np.all(steps > -EPS) and np.sum(steps > EPS) == 1 and steps.max() == pytest.approx(GAP)
    silent = [b for b in blocks if not np.any(b.samples)]
    assert silent and all(s.t0 >= T + 0.4 + GAP - EPS for s in silent)
    second = next(e for e in rig.events if e.get("sentence") == 1)
    first_of_second = next(b for b in blocks if b.t0 == pytest.approx(second["t_audio_start"], abs=EPS))
    assert np.any(first_of_second.samples) and second["t_audio_start"] >= T + 1.2  # it came late
    fill = sum(len(s.samples) for s in silent) / SR
    assert fill == pytest.approx(second["t_audio_start"] - (T + 0.4 + GAP), abs=1e-6)
    s = rig.speaker.counts
    assert s["late_sentences"] == 1 and s["silence_fill_s"] == pytest.approx(fill) and s["sentences"] == 2
    assert blocks[-1].end_of_utterance and sum(b.end_of_utterance for b in blocks) == 1
    assert rig.voice.calls[0].get("rate") == 175  # no tempo: the normal rate


def test_after_a_stall_the_due_audio_goes_out_in_long_blocks_and_the_gap_is_filled():
    rig = Rig()
    rig.clock.stall(T + 0.5, 2.0)  # the thread is not scheduled from T + 0.5 to T + 2.5
    rig.say("reply#9", [Planned("a long first sentence", 1.0, T), Planned("short", 0.3, T)])
    rig.speaker.step()
    sent_at, blocks = rig.of("reply#9")
    stamps, durs, steps = timeline(blocks)
    assert np.all(steps > -EPS) and np.all(steps <= GAP + EPS)  # one utterance, no jump
    assert durs.max() == pytest.approx(0.5) and np.sum(durs > 0.1) >= 2  # caught up in <= 0.5 s blocks
    late = [(t, b) for t, b in zip(sent_at, blocks) if t > T + 2.0]
    assert late and max(len(b.samples) for _, b in late) == int(0.5 * SR) // 441 * 441
    # the second sentence was due at T + 1.15: silence from then up to the present, then the sentence
    s = rig.speaker.counts
    assert s["late_sentences"] == 1 and s["silence_fill_s"] == pytest.approx(2.5 - 1.15, abs=0.011)
    second = next(e for e in rig.events if e.get("sentence") == 1)
    assert second["t_audio_start"] == pytest.approx(T + 2.5, abs=0.011)


def test_the_queue_keeps_the_newest_replies_and_an_interrupt_cuts_the_current_one():
    rig = Rig(max_queue=1)
    for k in (1, 2, 3):
        rig.say(f"reply#{k}", [Planned(f"reply number {k}", 0.2, T)])
    assert rig.speaker.counts["dropped"] == 2 and rig.speaker.status()[2]["queued"] == 1
    rig.speaker.step()
    assert {b.utterance_id for _, b in rig.blocks} == {"reply#3"} and not rig.speaker.step(timeout=0.01)

    rig = Rig(interrupt=True)
    rig.say("reply#A", [Planned("one two", 0.5, T), Planned("three four", 0.5, T)])
    rig.clock.at(T + 0.3, lambda: rig.say("reply#B", [Planned("newer", 0.2, T)]))
    rig.speaker.step()
    _, a = rig.of("reply#A")
    assert a[-1].end_of_utterance and sum(b.end_of_utterance for b in a) == 1 and np.any(a[-1].samples)
    assert a[-1].t0 == pytest.approx(T + 0.4 - 0.02, abs=0.021)  # the next block after the new reply came
    assert [e["event"] for e in rig.events] == ["start", "end"] and rig.speaker.counts["interrupted"] == 1
    assert ("info", "reply#A interrupted by a newer reply") in rig.log.lines
    rig.speaker.step()  # the newer reply, whole
    _, b = rig.of("reply#B")
    assert b and b[-1].end_of_utterance and b[0].seq == 0 and rig.speaker.counts["spoken"] == 2


def test_failed_sentences_are_skipped_and_the_utterance_still_ends():
    rig = Rig(max_queue=3)
    assert rig.speaker.status()[:2] == (OK, "idle: 0 replies spoken")
    rig.say("reply#1", [Planned("nothing works", 0.2, T, fails=True)])
    rig.speaker.step()
    assert not rig.blocks and rig.speaker.counts["spoken"] == 0 and rig.speaker.counts["tts_errors"] == 1
    assert rig.speaker.status()[:2] == (ERROR, "sentence 0: RuntimeError: no voice")  # nothing spoken yet
    plan = [Planned("this works", 0.2, T), Planned("this not", 0.2, T, True), Planned("nor this", 0.2, T, True)]
    rig.say("reply#2", plan)
    rig.speaker.step()
    _, blocks = rig.of("reply#2")
    assert not any(b.end_of_utterance for b in blocks[:-1]) and blocks[-1].end_of_utterance
    assert len(blocks[-1].samples) == 0 and blocks[-1].seq == len(blocks) - 1  # the empty end block
    assert rig.events[-1]["t_audio_end"] == pytest.approx(blocks[-2].t0 + 0.02)
    level, message, values = rig.speaker.status()
    assert (level, message) == (WARN, "3 TTS error(s); last: sentence 2: RuntimeError: no voice")
    assert values["spoken"] == 1 and values["last_error"] == "sentence 2: RuntimeError: no voice"
    assert ("error", "reply#2: sentence 1: RuntimeError: no voice: sentence skipped") in rig.log.lines
    # a reply without words, and one whose synthesis cannot even start: nothing spoken, the next one is
    n = len(rig.blocks)
    rig.say("reply#3", [], text="...")
    rig.say("reply#4", RuntimeError("engine gone"))
    rig.say("reply#5", [Planned("fine again", 0.1, T)])
    for _ in range(3):
        assert rig.speaker.step() and rig.speaker.state == "idle"
    assert {b.utterance_id for _, b in rig.blocks[n:]} == {"reply#5"}
    assert ("warning", "reply#3: reply has no words to speak") in rig.log.lines
    assert ("error", "speaking reply#4 failed: RuntimeError: engine gone") in rig.log.lines
    assert rig.speaker.counts["tts_errors"] == 4 and rig.speaker.counts["spoken"] == 2


def test_stop_ends_the_utterance_in_progress():
    rig = Rig()
    rig.clock.at(T + 0.3, lambda: rig.speaker.stop(timeout=0.0))
    rig.say("reply#1", [Planned("a sentence that is long", 1.0, T)])
    rig.speaker.step()
    _, blocks = rig.of("reply#1")
    assert blocks[-1].end_of_utterance and len(blocks[-1].samples) == 0
    assert sum(b.end_of_utterance for b in blocks) == 1 and blocks[-2].t0 < T + 0.5
    end = rig.events[-1]
    assert end["event"] == "end" and end["t_audio_end"] == pytest.approx(blocks[-2].t0 + 0.02)
    assert rig.speaker.counts["spoken"] == 1


def test_ahead_of_real_time_a_known_reply_goes_out_at_once_with_its_own_playout_delay():
    rig = Rig(ahead_delay=0.45)
    plan = [Planned("hi there", 0.8, T + 0.3), Planned("how are you today", 1.5, T + 0.5), Planned("bye", 0.6, T + 0.6)]
    rig.say("reply#9", plan, tempo=None)
    rig.speaker.step()
    uid = "reply#9~ahead450"
    sent_at, blocks = rig.of(uid)
    assert len(blocks) == len(rig.blocks) and [b.end_of_utterance for b in blocks][-1]
    stamps, durs, steps = timeline(blocks)
    # it starts once the audio made covers ahead_min_audio_s (2.1 s: the first sentence alone is 0.8 s)
    assert stamps[0] == pytest.approx(T + 0.5, abs=0.011)
    assert np.sum(np.abs(steps) > EPS) == 2 and steps[np.abs(steps) > EPS] == pytest.approx([GAP, GAP])
    assert np.all(durs <= 0.5 + EPS)  # long blocks, never longer than 0.5 s (the subscribers' queues)
    # every block goes out as soon as its sentence exists: seconds before its audio time
    first_two = [t for t, b in zip(sent_at, blocks, strict=True) if b.t0 < stamps[0] + 0.8 + GAP + 1.5 - EPS]
    assert max(first_two) <= T + 0.5 + 0.011 and max(sent_at) <= T + 0.6 + 0.011
    assert stamps[-1] - sent_at[-1] > 2.0
    x = np.concatenate([b.samples for b in blocks])
    np.testing.assert_array_equal(x, np.concatenate([audio(p.seconds, i) for i, p in enumerate(plan)]))
    ev = rig.events
    assert all(e["reply_id"] == "reply#9" and e["audio_utterance_id"] == uid for e in ev)
    end = stamps[-1] + durs[-1]
    assert ev[-1]["speaking_until"] == pytest.approx(end + 0.45 + UNTIL_MARGIN_S)  # its own delay
    assert rig.voice.calls[0]["lookahead"] >= len(plan)  # every sentence synthesized ahead, not one
    assert rig.speaker.counts["late_sentences"] == 0 and rig.speaker.counts["silence_fill_s"] == 0


def test_ahead_a_short_reply_starts_when_complete_and_bad_settings_are_refused():
    rig = Rig(ahead_delay=0.3)
    rig.say("reply#10", [Planned("ok", 0.4, T + 0.2), Planned("sure", 0.3, T + 0.4)], tempo=None)
    rig.speaker.step()
    sent_at, blocks = rig.of("reply#10~ahead300")
    assert blocks and blocks[0].t0 == pytest.approx(T + 0.4, abs=0.011) and max(sent_at) <= T + 0.4 + 0.011
    for bad in (-1.0, 11.0, float("nan")):
        with pytest.raises(ValueError, match="ahead_delay"):
            Rig(ahead_delay=bad)


def test_ahead_the_next_reply_takes_the_delay_mpc_filter_proposes():
    proposed: list[float | None] = [None]
    rig = Rig(ahead_delay=0.45, ahead_proposed=lambda: proposed[0])
    rig.say("reply#11", [Planned("a rather long first sentence", 2.0, T + 0.2)], tempo=None)
    rig.speaker.step()
    proposed[0] = 0.8  # what the first chunks measured needed, + the margin
    rig.say("reply#12", [Planned("and a second one that is long", 2.0, rig.clock.t + 0.2)], tempo=None)
    rig.speaker.step()
    assert rig.of("reply#11~ahead450")[1] and rig.of("reply#12~ahead800")[1]
    assert rig.speaker.status()[2]["ahead_delay_next_s"] == 0.8
    proposed[0] = 99.0  # not a delay: the configured one
    assert rig.speaker.delay_ahead() == 0.45 and Rig().speaker.delay_ahead() == 0.0  # 0 = off, whatever is proposed


def test_ahead_a_short_first_sentence_starts_the_reply_alone_with_a_pause_after_it():
    # "Hmm, let me think." (1.5 s) + a pause of 0.6 s <= ahead_first_pause_max_s (1.0 s) covers the
    # first chunk's 2.1 s: the reply starts when sentence 1 is made, not when sentence 2 is
    rig = Rig(ahead_delay=0.5)
    plan = [Planned("hmm let me think", 1.5, T + 0.2), Planned("did you check up high", 1.5, T + 0.9)]
    rig.say("reply#13", plan, tempo=None)
    rig.speaker.step()
    sent_at, blocks = rig.of("reply#13~ahead500")
    stamps, durs, steps = timeline(blocks)
    assert stamps[0] == pytest.approx(T + 0.2, abs=0.011)  # not T + 0.9
    assert np.all(np.abs(steps) < EPS)  # contiguous: the pause is silence blocks, not a gap in the stamps
    x = np.concatenate([b.samples for b in blocks])
    n0, n_pause = int(round(1.5 * SR)), int(round(0.6 * SR))
    np.testing.assert_array_equal(x[:n0], audio(1.5, 0))
    assert not np.any(x[n0 : n0 + n_pause]) and np.any(x[n0 + n_pause + 1 :])
    # the first chunk's 2.1 s all went out at once, before the second sentence existed
    first = [t for t, b in zip(sent_at, blocks, strict=True) if b.t0 < stamps[0] + 2.1 - EPS]
    assert max(first) <= T + 0.2 + 0.011
    second = next(e for e in rig.events if e["sentence"] == 1)
    assert second["t_audio_start"] == pytest.approx(stamps[0] + 2.1, abs=0.021)  # the pause replaces the gap
    assert second["words"][0][1] == pytest.approx(second["t_audio_start"], abs=1e-3)
    c = rig.speaker.counts
    assert c["first_pause_s"] == pytest.approx(0.6, abs=0.021) and c["silence_fill_s"] == 0
    assert c["late_sentences"] == 0
    assert rig.voice.calls[0]["first_credit_s"] == 1.0  # the TTS pauses after sentence 1 too
    assert rig.speaker.status()[2]["first_pause_s"] == c["first_pause_s"]


def test_ahead_a_first_sentence_too_short_for_the_pause_waits_for_the_next_one():
    # 1.0 s + 1.0 s < 2.1 s: as before, the reply starts once sentence 2 is made, with the usual gap;
    # likewise with the pause off (0) for a 1.5 s sentence, and for a reply of one short sentence
    for kw, first_s in (({}, 1.0), ({"ahead_first_pause_max_s": 0.0}, 1.5)):
        rig = Rig(ahead_delay=0.5, **kw)
        rig.say("reply#14", [Planned("well", first_s, T + 0.2), Planned("let us see now", 1.5, T + 0.9)], tempo=None)
        rig.speaker.step()
        _, blocks = rig.of("reply#14~ahead500")
        stamps, _, steps = timeline(blocks)
        assert stamps[0] == pytest.approx(T + 0.9, abs=0.011)
        assert steps[np.abs(steps) > EPS] == pytest.approx([GAP]) and rig.speaker.counts["first_pause_s"] == 0
    rig = Rig(ahead_delay=0.5)
    rig.say("reply#15", [Planned("yes indeed", 1.5, T + 0.2)], tempo=None)
    rig.speaker.step()
    _, blocks = rig.of("reply#15~ahead500")
    assert sum(b.samples.size for b in blocks) == int(round(1.5 * SR)) and blocks[-1].end_of_utterance
    assert rig.speaker.counts["first_pause_s"] == 0
    with pytest.raises(ValueError, match="ahead_first_pause_max_s"):
        Rig(ahead_delay=0.5, ahead_first_pause_max_s=-1.0)


def test_a_reply_never_starts_on_top_of_the_previous_one_still_heard():
    # ahead of real time a reply's audio is on the timeline seconds before it is heard: the next
    # reply (a question asked meanwhile) starts where the first one ends + the gap, not at "now";
    # a later reply after a quiet spell starts at once again
    rig = Rig(ahead_delay=0.5)
    rig.say("reply#16", [Planned("a long answer indeed", 3.0, T + 0.2)], tempo=None)
    rig.speaker.step()
    rig.say("reply#17", [Planned("and another one", 1.0, rig.clock.t + 0.2)], tempo=None)
    rig.speaker.step()
    _, first = rig.of("reply#16~ahead500")
    sent_at, second = rig.of("reply#17~ahead500")
    end1 = first[-1].t0 + len(first[-1].samples) / SR
    assert end1 == pytest.approx(T + 0.2 + 3.0, abs=0.011) and rig.clock.t < end1 - 2.0  # made long before heard
    assert second[0].t0 == pytest.approx(end1 + GAP, abs=1e-6)  # after it, not at the clock's time
    assert max(sent_at) < second[0].t0 - 2.0  # still released ahead of real time
    start2 = next(e for e in rig.events if e["reply_id"] == "reply#17" and e["event"] == "start")
    assert start2["t_audio_start"] == pytest.approx(second[0].t0)
    rig.clock.advance(10.0)
    t_ready = rig.clock.t + 0.2
    end2 = second[-1].t0 + len(second[-1].samples) / SR
    assert t_ready > end2 + 0.5 + GAP  # reply#17 has been heard by then
    rig.say("reply#18", [Planned("later", 0.5, t_ready)], tempo=None)
    rig.speaker.step()
    _, third = rig.of("reply#18~ahead500")
    assert third[0].t0 == pytest.approx(t_ready, abs=0.011)  # at once: nothing is heard then
