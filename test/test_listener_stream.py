"""robogesture.dialogue.listener_stream: the listener node's endpointing and recognition, ROS-free.

The real endpointer hears audio the test makes (quiet floor, speech-like bursts) on a simulated
clock; the recognizer is a script of transcripts (whisper itself runs in the slow tier:
test_dialogue, test_converse_graph). Checked: the utterance payloads and their times, what is
counted and not published, the busy queue, recognizer errors, the robot's own voice, the report.
"""

from __future__ import annotations

import numpy as np
import pytest

from robogesture.audio.source_runner import ChunkRejected, SourceRunner, TopicIntake
from robogesture.diagnostics import ERROR, OK, WARN
from robogesture.dialogue.asr import Transcript
from robogesture.dialogue.endpoint import EndpointConfig, Endpointer
from robogesture.dialogue.listener_stream import ListenerStream

SR = 16000
T0 = 1_700_000_000.0


def speechlike(seconds: float, seed: int) -> np.ndarray:
    """Loud noise bursts of 100 ms with 40 ms pauses: voiced far above a quiet floor."""
    n = int(seconds * SR)
    on = (np.arange(n) / SR % 0.14) < 0.1
    return (0.2 * np.random.default_rng(seed).standard_normal(n) * on).astype(np.float32)


def quiet(seconds: float) -> np.ndarray:
    return (1e-4 * np.random.default_rng(9).standard_normal(int(seconds * SR))).astype(np.float32)


class Recognizer:
    """Transcripts in order (an exception: the recognizer fails on that utterance); keeps what it heard."""

    def __init__(self, *results) -> None:
        self.results, self.heard = list(results), []

    def transcribe(self, samples: np.ndarray, sample_rate: int) -> Transcript:
        self.heard.append((len(samples), sample_rate))
        r = self.results.pop(0)
        if isinstance(r, Exception):
            raise r
        return r


class Log:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, m: str) -> None:
        self.lines.append(("info", m))

    def error(self, m: str) -> None:
        self.lines.append(("error", m))


class Clock:
    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def make(*results, mute=False, max_queued=8):
    clock, out, log = Clock(T0), [], Log()
    ls = ListenerStream(
        Endpointer(EndpointConfig(idle_s=0.5)), Recognizer(*results), out.append, clock, mute, log, max_queued
    )
    return ls, out, log, clock


def feed(ls: ListenerStream, x: np.ndarray, t0: float, block: int = 320, final: bool = False) -> tuple[int, int]:
    nonfinite = dropped = 0
    for k in range(0, len(x), block):
        bad, lost = ls.feed(x[k : k + block], SR, t0 + k / SR, final and k + block >= len(x))
        nonfinite, dropped = nonfinite + bad, dropped + lost
    return nonfinite, dropped


def said(text: str, status: str = "ok") -> Transcript:
    return Transcript(text, status, 0.9, 0.25, avg_logprob=-0.3, no_speech_prob=0.05)


def test_an_utterance_is_recognized_and_published_with_its_times():
    ls, out, log, clock = make(said("where are my keys"))
    x = np.concatenate([quiet(0.5), speechlike(0.8, 1), quiet(1.0)])
    assert feed(ls, x, T0) == (0, 0)
    assert ls.status("file", None, TopicIntake(clock, 2.0))[2]["queued"] == 1 and not out
    clock.t = T0 + 2.5
    assert ls.step(timeout=0.01) and not ls.step(timeout=0.01)
    (u,) = out
    assert u["utterance_id"] == "user#1" and u["text"] == "where are my keys" and u["status"] == "ok"
    assert u["t_speech_start"] == pytest.approx(T0 + 0.5, abs=0.05) and u["t_speech_end"] == pytest.approx(
        T0 + 1.3, abs=0.05
    )
    assert u["t_endpoint"] == pytest.approx(u["t_speech_end"] + 0.5, abs=0.03) and u["endpoint_reason"] == "idle"
    assert u["t_asr_start"] == u["t_published"] == T0 + 2.5 and u["asr_s"] == 0.25
    assert (u["avg_logprob"], u["no_speech_prob"]) == (-0.3, 0.05) and u["audio_s"] > u["voiced_s"] > 0.4
    assert ls.asr.heard[0][1] == SR and ls.last_text == "where are my keys" and not ls.recognizing
    assert log.lines[-1][0] == "info" and log.lines[-1][1].startswith("user#1 (ok, ")
    level, message, values = ls.status("file", None, TopicIntake(clock, 2.0))
    assert (level, message) == (OK, "file: listening") and values["published"] == 1 and values["queued"] == 0
    assert values["asr_ms_median"] == pytest.approx(250.0) and values["in_speech"] is False


def test_no_speech_is_counted_not_published_and_unintelligible_is_published():
    ls, out, log, _ = make(Transcript("", "no_speech", 0.6, 0.1, no_speech_prob=0.9), said("mmh", "unintelligible"))
    x = np.concatenate([quiet(0.5), speechlike(0.6, 2), quiet(1.0), speechlike(0.6, 3), quiet(1.0)])
    feed(ls, x, T0)
    assert ls.step(timeout=0.01) and ls.step(timeout=0.01)
    assert [u["utterance_id"] for u in out] == ["user#2"] and out[0]["status"] == "unintelligible"
    assert ls.counts["no_speech"] == 1 and ls.counts["unintelligible"] == 1 and ls.counts["published"] == 0
    assert "user#1: " in log.lines[0][1] and log.lines[0][1].endswith("(no_speech_prob 0.90): no reply")


def test_a_busy_recognizer_drops_utterances_and_errors_are_reported():
    ls, out, log, clock = make(RuntimeError("model gone"), said("two"), max_queued=1)
    x = np.concatenate([quiet(0.5), speechlike(0.6, 4), quiet(1.0), speechlike(0.6, 5), quiet(1.0)])
    assert feed(ls, x, T0) == (0, 1)  # the second utterance finds the queue full
    assert ls.counts["dropped_segments"] == 1
    assert ls.step(timeout=0.01)  # the recognizer fails on the first: counted, listening goes on
    assert (
        ls.counts["asr_errors"] == 1 and ("error", "speech recognition failed: RuntimeError: model gone") in log.lines
    )
    level, message, _ = ls.status("mic", None, TopicIntake(clock, 2.0))
    assert (level, message) == (WARN, "recognizer errors or dropped utterances")
    feed(ls, np.concatenate([speechlike(0.6, 6), quiet(1.0)]), T0 + 3.9)
    assert ls.step(timeout=0.01) and out[0]["utterance_id"] == "user#1"  # ids count the recognized ones


def test_the_robots_own_voice_and_broken_audio_are_not_listened_to():
    ls, out, _, clock = make(mute=True)
    ls.heard_speaker(T0 + 2.0)
    ls.heard_speaker(T0 + 1.0)  # an older event does not shorten it
    assert feed(ls, np.concatenate([quiet(0.5), speechlike(1.0, 7), quiet(0.6)]), T0) == (0, 0)
    assert ls.status("mic", None, TopicIntake(clock, 2.0))[2]["muted_blocks"] > 0
    assert not ls.step(timeout=0.01) and not out  # nothing heard while the robot spoke
    assert ls.feed(np.full(320, np.nan, np.float32), SR, T0 + 2.1) == (True, 0)
    ls.counts["failed_chunks"] += 1  # (the node counts a message it failed on)
    values = ls.status("mic", None, TopicIntake(clock, 2.0))[2]
    assert values["rejected_chunks"] == 2 and values["source"] == "mic"


def test_the_report_follows_the_source():
    ls, _, _, clock = make()
    intake = TopicIntake(clock, 2.0)
    with pytest.raises(ChunkRejected):
        intake.admit(SR * 3, SR, "u", 0, 0.0, False)
    runner = SourceRunner(lambda b, w: None, None, live=object())  # never started: waiting
    assert ls.status("mic", runner, intake)[:2] == (OK, "mic: waiting")
    runner.state = "streaming"
    level, message, values = ls.status("mic", runner, intake)
    assert (level, message) == (OK, "mic: listening") and values["rejected_too_long"] == 1
    assert values["rejected_chunks"] == 1 and values["file_t0"] == 0.0
    runner.state, runner.error = "error", "no such device"
    assert ls.status("mic", runner, intake)[:2] == (ERROR, "audio source failed: no such device")


def make_speculating(*results, speculate_s=0.15):
    clock, out = Clock(T0), []
    cfg = EndpointConfig(idle_s=0.5, speculate_s=speculate_s)
    return ListenerStream(Endpointer(cfg), Recognizer(*results), out.append, clock, False, Log()), out, clock


def test_speculative_recognition_during_t_idle_is_used_when_no_voice_follows():
    ls, out, clock = make_speculating(said("where are my keys"))
    speech = np.concatenate([quiet(0.5), speechlike(0.8, 1)])
    feed(ls, np.concatenate([speech, quiet(0.2)]), T0)  # 0.2 s of pause: the utterance so far is offered
    assert ls.step(timeout=0.01) and not out and ls.counts["speculative"] == 1
    feed(ls, quiet(0.8), T0 + speech.size / SR + 0.2)  # no voice until T_idle: the final segment
    assert ls.step(timeout=0.01)
    (u,) = out
    assert u["text"] == "where are my keys" and u["endpoint_reason"] == "idle" and len(ls.asr.heard) == 1
    assert ls.counts["speculative_used"] == 1 and ls.counts["speculative_wasted"] == 0
    # the speculative segment held the speech up to the pause, the final one only adds silence
    assert ls.asr.heard[0][0] < u["audio_s"] * SR and u["t_speech_end"] == pytest.approx(T0 + 1.3, abs=0.05)


def test_speculation_is_wasted_when_speech_goes_on_and_off_by_default():
    ls, out, clock = make_speculating(said("where are"), said("where are my keys"))
    a, b = np.concatenate([quiet(0.5), speechlike(0.8, 1)]), speechlike(0.6, 2)
    feed(ls, np.concatenate([a, quiet(0.25)]), T0)
    assert ls.step(timeout=0.01) and ls.counts["speculative"] == 1
    feed(ls, np.concatenate([b, quiet(1.0)]), T0 + a.size / SR + 0.25)  # the user went on after a pause
    while ls.step(timeout=0.01):
        pass
    (u,) = out
    assert u["text"] == "where are my keys" and len(ls.asr.heard) == 2 and ls.counts["speculative_used"] == 0
    assert ls.counts["speculative_wasted"] >= 1  # the first pause's (a second pause's, queued behind: skipped)
    ls, out, _, _ = make(said("x"))  # speculate_s 0 (the default): one recognition, after T_idle
    feed(ls, np.concatenate([quiet(0.5), speechlike(0.8, 1), quiet(0.3)]), T0)
    assert not ls.step(timeout=0.01) and ls.counts["speculative"] == 0
    with pytest.raises(ValueError, match="speculate_s"):
        EndpointConfig(idle_s=0.5, speculate_s=0.5)
