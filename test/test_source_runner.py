"""The audio source runner of the tokenizer and listener nodes (robogesture.audio.source_runner), ROS-free.

Every test runs on a simulated clock (:class:`SimClock`: waiting advances it) with audio files the
test writes: when each block reaches the sink, on which timeline, under which id, how the start
waits for consumers, what stop and errors do. Then the topic intake (stamps, joins, rejected
messages) and the listener's endpointer on a stream of blocks (any rate, jumps, muting, the end).
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from robogesture.audio.source_runner import (
    ChunkRejected,
    SourceClock,
    SourceRunner,
    TopicIntake,
    file_utterances,
    tts_utterances,
)
from robogesture.audio.sources import AudioBlock, AudioSource
from robogesture.dialogue.endpoint import EndpointConfig, Endpointer, StreamEndpointer

SR = 16000


class SimClock(SourceClock):
    """The audio clock at ``t``, a monotonic clock and a wall clock; waiting advances all three."""

    def __init__(self, t: float = 100.0) -> None:
        super().__init__()
        self.t, self.mono, self.wall_t = t, 0.0, 5000.0
        self.waits = 0

    def now(self) -> float:
        return self.t

    def monotonic(self) -> float:
        return self.mono

    def wall(self) -> float:
        return self.wall_t

    def wait(self, stop: threading.Event, seconds: float) -> bool:
        assert seconds > 0
        self.waits += 1
        self.t += seconds
        self.mono += seconds
        self.wall_t += seconds
        return stop.is_set()


class Log:
    """A logger that keeps what it was told."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, m: str) -> None:
        self.lines.append(("info", m))

    def warning(self, m: str) -> None:
        self.lines.append(("warning", m))

    def error(self, m: str) -> None:
        self.lines.append(("error", m))

    def of(self, level: str) -> list[str]:
        return [m for lv, m in self.lines if lv == level]


class Sink:
    """Records (clock time, wall time, block) for every block handed over."""

    def __init__(self, clock: SimClock) -> None:
        self.clock = clock
        self.got: list[tuple[float, float, AudioBlock]] = []

    def __call__(self, block: AudioBlock, wall: float) -> None:
        self.got.append((self.clock.now(), wall, block))

    @property
    def blocks(self) -> list[AudioBlock]:
        return [b for _, _, b in self.got]


class ListSource(AudioSource):
    """Given blocks; ``on_first`` runs before the first one (e.g. time spent synthesizing)."""

    def __init__(self, blocks, on_first=None, fail_at: int | None = None, start_error: str = "") -> None:
        self.items, self.on_first, self.fail_at, self.start_error = list(blocks), on_first, fail_at, start_error
        self.sample_rate = SR
        self.closed = False

    def start(self) -> ListSource:
        if self.start_error:
            raise RuntimeError(self.start_error)
        return self

    def blocks(self):
        for i, b in enumerate(self.items):
            if i == 0 and self.on_first is not None:
                self.on_first()
            if i == self.fail_at:
                raise OSError("device went away")
            yield b

    def close(self) -> None:
        self.closed = True


def wav(path: Path, n: int, seed: int) -> np.ndarray:
    x = (0.1 * np.random.default_rng(seed).standard_normal(n)).astype(np.float32)
    sf.write(str(path), x, SR, subtype="FLOAT")
    return x


def end_of(b: AudioBlock) -> float:
    return b.t0 + len(b.samples) / b.sample_rate


@pytest.fixture
def two_files(tmp_path):
    """Two files, neither a whole number of 20 ms blocks: 105 ms and 50 ms."""
    a, b = tmp_path / "alpha.wav", tmp_path / "beta.wav"
    return [a, b], [wav(a, 1680, 0), wav(b, 800, 1)]


# ---------------------------------------------------------------------------------------------- runner
def test_files_stream_in_realtime_on_the_clock_after_the_consumers(two_files):
    paths, data = two_files
    clock, log = SimClock(100.0), Log()
    sink = Sink(clock)

    def consumers():  # the second one comes 0.3 s late
        return 2 if clock.now() >= 101.3 else 1

    runner = SourceRunner(
        sink,
        clock,
        utterances=file_utterances([str(p) for p in paths], 0.02),
        realtime=True,
        start_delay=1.0,
        utterance_gap=0.5,
        wait_for_subscribers=2,
        subscribers=consumers,
        topic="/audio/tokens",
        logger=log,
    )
    assert runner.state == "waiting"
    runner.run()

    assert runner.state == "done" and runner.error == "" and runner.utterances == 2
    blocks = sink.blocks
    first = [b for b in blocks if b.utterance_id == "alpha#0"]
    second = [b for b in blocks if b.utterance_id == "beta#1"]
    assert len(first) + len(second) == len(blocks)
    # the timeline starts when the second consumer came (after the start delay), at the clock's time
    assert first[0].t0 == pytest.approx(101.3, abs=0.05 + 1e-9) and first[0].t0 >= 101.3
    assert runner.t0 == first[0].t0
    # contiguous within an utterance; the next one a gap after the previous one's last sample
    for utt in (first, second):
        assert [b.seq for b in utt] == list(range(len(utt)))
        np.testing.assert_allclose([b.t0 for b in utt[1:]], [end_of(b) for b in utt[:-1]], rtol=0, atol=1e-9)
        assert [b.end_of_utterance for b in utt] == [False] * (len(utt) - 1) + [True]
    assert second[0].t0 == pytest.approx(end_of(first[-1]) + 0.5, abs=1e-9)
    # realtime: a block reaches the sink when the clock reaches its last sample, not before
    for t, wall, b in sink.got:
        assert t >= end_of(b) - 1e-9 and t == pytest.approx(end_of(b), abs=1e-9)
        assert wall == pytest.approx(5000.0 + (t - 100.0), abs=1e-9)  # the receive time: the wall clock
    # the files' samples, in 20 ms blocks (the last one shorter)
    for utt, x in zip((first, second), data):
        np.testing.assert_array_equal(np.concatenate([b.samples for b in utt]), x)
        assert all(len(b.samples) == 320 for b in utt[:-1]) and len(utt[-1].samples) == len(x) % 320
    assert log.of("warning") == [] and log.of("info") == ["end of the audio: 2 utterance(s) streamed"]


def test_without_realtime_the_timeline_runs_ahead_of_the_clock(two_files):
    paths, _ = two_files
    clock = SimClock(50.0)
    sink = Sink(clock)
    runner = SourceRunner(
        sink,
        clock,
        utterances=file_utterances([str(p) for p in paths], 0.02),
        realtime=False,
        start_delay=0.0,
        utterance_gap=0.25,
    )
    runner.run()
    assert runner.state == "done" and clock.waits == 0  # nothing waited for
    assert {t for t, _, _ in sink.got} == {50.0}
    blocks = sink.blocks
    first_end = max(end_of(b) for b in blocks if b.utterance_id == "alpha#0")
    assert blocks[0].t0 == 50.0 and first_end == pytest.approx(50.105)
    assert min(b.t0 for b in blocks if b.utterance_id == "beta#1") == pytest.approx(first_end + 0.25)


def test_the_wait_for_consumers_times_out_with_a_warning(two_files):
    paths, _ = two_files
    clock, log = SimClock(0.0), Log()
    sink = Sink(clock)
    runner = SourceRunner(
        sink,
        clock,
        utterances=file_utterances([str(paths[0])], 0.02),
        realtime=False,
        start_delay=0.5,
        wait_for_subscribers=1,
        wait_timeout=2.0,
        subscribers=lambda: 0,
        topic="/dialogue/utterance",
        logger=log,
    )
    runner.run()
    assert runner.state == "done" and len(sink.got) == 6
    assert clock.mono > 2.5 and sink.blocks[0].t0 == pytest.approx(2.5, abs=0.05 + 1e-9)  # start delay + timeout
    assert log.of("warning") == ["only 0 subscriber(s) on /dialogue/utterance after 2 s (wanted 1): streaming anyway"]


def test_synthesis_happens_before_the_timeline_starts_and_empty_utterances_are_skipped():
    clock = SimClock(10.0)
    sink = Sink(clock)
    blocks = [AudioBlock(np.zeros(160, np.float32), SR, k * 0.01, k, "x", k == 2) for k in range(3)]

    def synthesize():  # 0.7 s of synthesis on the clock before the first block exists
        clock.t += 0.7

    utterances = [
        ("tts", ListSource([])),
        ("tts", ListSource(blocks, on_first=synthesize)),
        ("tts", ListSource(blocks)),
    ]
    runner = SourceRunner(sink, clock, utterances=utterances, realtime=True, utterance_gap=0.5)
    runner.run()
    assert runner.utterances == 2 and [b.utterance_id for b in sink.blocks] == ["tts#0"] * 3 + ["tts#1"] * 3
    assert sink.blocks[0].t0 == pytest.approx(10.7)  # the first utterance starts once its audio is there
    assert sink.blocks[3].t0 == pytest.approx(10.7 + 0.03 + 0.5)


def test_stop_ends_the_stream_and_no_block_follows(two_files):
    paths, _ = two_files
    clock = SimClock()
    got: list[AudioBlock] = []
    runner = None

    def sink(block: AudioBlock, wall: float) -> None:
        got.append(block)
        if len(got) == 2:
            runner.stop()  # from the runner's own thread: it returns at once

    runner = SourceRunner(sink, clock, utterances=file_utterances([str(p) for p in paths], 0.02))
    runner.start()  # (assigned first: on the simulated clock the sink may run before start() returns)
    assert runner.join(timeout=30)
    assert len(got) == 2 and runner.state == "streaming" and runner.stopped and runner.error == ""

    # a stop during the start delay (the real clock: the wait itself is what stop ends)
    waiting = SourceRunner(
        lambda b, wall: got.append(b),
        SourceClock(),
        utterances=file_utterances([str(paths[0])], 0.02),
        start_delay=3600.0,
    ).start()
    waiting.stop(timeout=30)
    assert waiting.join(timeout=0) and waiting.state == "waiting" and len(got) == 2


def test_errors_end_the_stream_and_are_reported_not_raised(two_files, tmp_path):
    paths, _ = two_files
    clock, log = SimClock(), Log()

    def failing_sink(block: AudioBlock, wall: float) -> None:
        raise RuntimeError("boom")

    runner = SourceRunner(failing_sink, clock, utterances=file_utterances([str(paths[0])], 0.02), logger=log)
    runner.run()
    assert runner.state == "error" and runner.error == "RuntimeError: boom"
    assert log.of("error") == ["audio source failed: RuntimeError: boom"]

    block = AudioBlock(np.zeros(320, np.float32), SR, 0.0, 0, "x")
    sink = Sink(clock)
    mid = SourceRunner(sink, clock, utterances=[("dev", ListSource([block] * 3, fail_at=2))], realtime=False)
    mid.run()
    assert mid.state == "error" and mid.error == "OSError: device went away" and len(sink.got) == 2

    # the configuration errors come at once, before any thread
    with pytest.raises(ValueError, match="no audio file"):
        file_utterances([], 0.02)
    with pytest.raises(ValueError, match="not found"):
        file_utterances([str(paths[0]), str(tmp_path / "missing.wav")], 0.02)
    with pytest.raises(ValueError, match="no text"):
        tts_utterances(["", "  "], "espeak", None, 0.02)
    with pytest.raises(ValueError, match="either utterances or a live source"):
        SourceRunner(sink, clock)
    with pytest.raises(ValueError, match="subscribers"):
        SourceRunner(sink, clock, utterances=[("x", ListSource([block]))], wait_for_subscribers=1)


def test_a_live_source_streams_its_own_blocks_until_stopped():
    clock, log = SimClock(20.0), Log()
    sink = Sink(clock)
    blocks = [AudioBlock(np.full(320, k, np.float32), SR, 19.0 + 0.02 * k, k, "mic#0") for k in range(4)]
    mic = ListSource(blocks)
    runner = SourceRunner(sink, clock, live=mic, start_delay=5.0, logger=log)  # a live source starts at once
    runner.run()
    assert sink.blocks == blocks and {t for t, _, _ in sink.got} == {20.0}  # its stamps, paced by the device
    assert runner.state == "streaming" and runner.utterances == 1 and runner.t0 == 20.0
    runner.stop()
    assert mic.closed

    absent = SourceRunner(sink, clock, live=ListSource(blocks, start_error="cannot open microphone 'usb'"), logger=log)
    absent.run()
    assert absent.state == "error" and absent.error == "cannot open microphone 'usb'" and len(sink.got) == 4
    assert log.of("error") == ["cannot open microphone 'usb'"]


def test_the_thread_runs_the_same_stream(two_files):
    paths, _ = two_files
    clock = SimClock()
    sink = Sink(clock)
    runner = SourceRunner(sink, clock, utterances=file_utterances([str(p) for p in paths], 0.02), start_delay=0.2)
    assert runner.start("test-source").join(timeout=30)
    assert runner.state == "done" and len(sink.got) == 6 + 3


# ---------------------------------------------------------------------------------------------- topic intake
def test_topic_intake_keeps_stamps_continues_unstamped_chunks_and_rejects_oversized_ones():
    clock = SimClock(7.0)
    intake = TopicIntake(clock.now, max_chunk_s=2.0)
    assert intake.admit(320, SR, "a", 0, 3.5, False) == ("a", 3.5)  # stamped: kept
    assert intake.admit(320, SR, "a", 1, 0.0, False) == ("a", None)  # unstamped, same utterance: continues
    assert intake.admit(320, SR, "a", 2, 0.0, True) == ("a", None)
    assert intake.admit(320, SR, "a", 0, 0.0, False) == ("a", 7.0)  # after its end: a new timeline, now
    assert intake.admit(320, SR, "b", 0, 0.0, False) == ("b", 7.0)  # another utterance: now
    with pytest.raises(ChunkRejected, match="outside 8000-96000 Hz") as exc:
        intake.admit(320, 200_000, "b", 1, 0.0, False)
    assert exc.value.reason == "sample_rate"
    with pytest.raises(ChunkRejected, match="max_chunk_s 2") as exc:
        intake.admit(3 * SR, SR, "b", 1, 0.0, False)
    assert exc.value.reason == "too_long" and intake.rejected == {"sample_rate": 1, "too_long": 1}
    assert intake.admit(320, SR, "b", 1, 0.0, False) == ("b", None)  # the rejected ones changed nothing
    with pytest.raises(ValueError, match="max_chunk_s"):
        TopicIntake(clock.now, max_chunk_s=float("nan"))


def test_topic_intake_joins_an_utterance_met_in_flight():
    intake = TopicIntake(lambda: 1.0, max_chunk_s=2.0, join=True)
    assert intake.admit(320, SR, "reply#3", 12, 5.0, False) == ("reply#3~join12", 5.0)
    assert intake.admit(320, SR, "reply#3", 13, 0.0, True) == ("reply#3~join12", None)
    assert intake.admit(320, SR, "reply#4", 0, 0.0, False) == ("reply#4", 1.0) and intake.joins == 1


# ---------------------------------------------------------------------------------------------- listener intake
def speechlike(seconds: float, rate: int, seed: int) -> np.ndarray:
    """Loud noise bursts of 100 ms with 40 ms pauses: voiced far above a quiet floor."""
    n = int(seconds * rate)
    t = np.arange(n) / rate
    on = (t % 0.14) < 0.1
    return (0.2 * np.random.default_rng(seed).standard_normal(n) * on).astype(np.float32)


def quiet(seconds: float, rate: int) -> np.ndarray:
    return (1e-4 * np.random.default_rng(9).standard_normal(int(seconds * rate))).astype(np.float32)


def feed(stream: StreamEndpointer, x: np.ndarray, rate: int, t0: float | None, block: int, final: bool = False):
    segs = []
    for k in range(0, len(x), block):
        last = k + block >= len(x)
        segs += stream.push(x[k : k + block], rate, t0 + k / rate if t0 is not None else None, final and last)
    return segs


def test_stream_endpointer_resamples_continues_and_closes_at_the_end():
    clock = SimClock(30.0)
    ep = Endpointer(EndpointConfig(idle_s=0.5))
    stream = StreamEndpointer(ep, clock.now)
    rate = 8000  # a telephone-band source, stereo: mixed and resampled to 16 kHz
    x = np.concatenate([quiet(0.5, rate), speechlike(0.8, rate, 1), quiet(1.0, rate), speechlike(0.6, rate, 2)])
    stereo = np.stack([x, x], axis=1)
    segs = feed(stream, stereo, rate, None, 160, final=True)  # unstamped: the timeline starts at now (30.0)
    assert [s.reason for s in segs] == ["idle", "flush"]  # the end of the stream closes the second one
    assert segs[0].t_speech_start == pytest.approx(30.5, abs=0.05) and segs[0].sample_rate == 16000
    assert segs[0].t_speech_end == pytest.approx(31.3, abs=0.06)
    assert segs[1].t_speech_start == pytest.approx(32.3, abs=0.05)
    assert stream.rejected == 0 and stream.muted_blocks == 0


def test_stream_endpointer_a_jump_ends_the_utterance_nan_is_ignored_and_own_speech_muted():
    speaking_until = 0.0
    stream = StreamEndpointer(Endpointer(EndpointConfig(idle_s=0.5)), lambda: 0.0, muted=lambda t0: t0 < speaking_until)
    a = np.concatenate([quiet(0.5, SR), speechlike(0.6, SR, 3)])
    assert feed(stream, a, SR, 10.0, 320) == []  # still in speech
    segs = stream.push(speechlike(0.1, SR, 4), SR, 20.0)  # 9 s later: what was said has ended
    assert [s.reason for s in segs] == ["flush"] and segs[0].t_speech_end == pytest.approx(11.1, abs=0.06)
    bad = np.full(320, np.nan, np.float32)
    assert stream.push(bad, SR, None) == [] and stream.rejected == 1
    dropped = stream.endpointer.stats["dropped_short"]
    assert stream.push(np.zeros(0, np.float32), SR, None, final=True) == []  # its end: 0.1 s is too short to keep
    assert stream.endpointer.stats["dropped_short"] == dropped + 1
    speaking_until = 50.0  # the robot speaks until 50 s: what is heard before is not listened to
    loud = np.concatenate([speechlike(0.8, SR, 5), quiet(1.0, SR)])
    assert feed(stream, loud, SR, 40.0, 320, final=True) == []
    assert stream.muted_blocks == len(range(0, len(loud), 320))
    speaking_until = 0.0
    segs = feed(stream, loud, SR, 60.0, 320, final=True)
    assert len(segs) == 1 and segs[0].t_speech_start == pytest.approx(60.0, abs=0.05)
