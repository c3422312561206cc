"""robogesture.tokenizer_stream: the tokenizer node's stream and its report, ROS-free, on a simulated clock.

The real front end (chunker + the rvq_mel tokenizer) takes blocks of audio the test makes; checked:
one emitted frame per tokenizer frame with the wall time its audio came, the lag behind the audio
on the clock, the chunker's events (logged, counted, the last kept), the report's levels (WARN for
rejected chunks since the last report, ERROR for a failed source) and the config/audio.yaml reader.
"""

from __future__ import annotations

import numpy as np
import pytest

from robogesture.audio.frontend import AudioFrontEnd
from robogesture.audio.playback import SpeakerPlayback
from robogesture.audio.source_runner import ChunkRejected, SourceRunner, TopicIntake
from robogesture.audio.sources import AudioBlock
from robogesture.audio.tokenizer import make_tokenizer
from robogesture.diagnostics import ERROR, OK, WARN
from robogesture.tokenizer_stream import TokenizerStream, chunker_options

T0 = 1_700_000_000.0


@pytest.fixture(scope="module")
def tok():
    return make_tokenizer({"backend": "rvq_mel"})


class Clock:
    def __init__(self, t: float) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def make(tok, source="topic"):
    out, events, clock = [], [], Clock(T0 + 5.0)
    fe = AudioFrontEnd(tok, chunker_options())
    stream = TokenizerStream(fe, source, lambda f, wall: out.append((f, wall)), clock, events.append)
    return stream, out, events, clock


def tone(seconds: float, sr: int) -> np.ndarray:
    return (0.3 * np.sin(2 * np.pi * 220 * np.arange(int(seconds * sr)) / sr)).astype(np.float32)


def test_every_tokenizer_frame_is_emitted_with_its_receive_time_and_lag(tok):
    stream, out, events, clock = make(tok)
    sr, n = tok.sample_rate, tok.frame_size
    x = tone(0.5, sr)
    blocks = range(0, len(x), 2 * n)
    for k, i in enumerate(blocks):
        stream.process(AudioBlock(x[i : i + 2 * n], sr, T0 + i / sr, k, "u#0", i + 2 * n >= len(x)), 42.0 + k)
    frames = [f for f, _ in out]  # 25 frames of audio, then the (empty) end-of-utterance frame
    assert len(frames) == len(x) // n + 1 and stream.frames_published == len(frames)
    assert [f.frame.valid for f in frames] == [n] * (len(frames) - 1) + [0] and frames[-1].end_of_utterance
    assert [f.frame.index for f in frames] == list(range(len(frames)))
    np.testing.assert_allclose([f.stamp for f in frames], T0 + np.arange(len(frames)) * n / sr, atol=1e-6)
    assert [w for _, w in out][:2] == [42.0, 42.0] and out[-1][1] == 42.0 + len(blocks) - 1  # 2 frames a block
    frame_s = n / sr
    np.testing.assert_allclose(
        stream.realtime_lag_ms, [(clock.t - (f.stamp + frame_s)) * 1e3 for f in frames], rtol=1e-12
    )
    assert sum(len(f.codes) for f in frames) == len(frames) - 1 and not events  # frame by frame
    level, message, values = stream.status(TopicIntake(clock, 2.0), None)
    assert (level, message) == (OK, "topic: listening") and values["tokenizer"] == tok.name
    assert values["frames_published"] == len(frames) and values["rejected_chunks"] == 0
    assert values["realtime_lag_ms_median"] == pytest.approx(np.median(stream.realtime_lag_ms))
    assert values["events"] == "" and values["last_event"] == "" and "playback_delay_s" not in values


def test_bad_input_is_counted_logged_and_warned_about_once(tok):
    stream, out, events, clock = make(tok)
    sr, n = tok.sample_rate, tok.frame_size
    stream.process(AudioBlock(tone(0.02, sr), sr, T0, 0, "u#0"), 1.0)
    bad = np.full(n, np.nan, np.float32)
    stream.process(AudioBlock(bad, sr, T0 + n / sr, 1, "u#0"), 1.0)  # NaN: silence of its length
    stream.process(AudioBlock(tone(0.02, sr), sr, T0, 1, "u#0"), 1.0)  # the same seq again: dropped
    assert [e.code for e in events] == ["nonfinite", "out_of_order"]
    intake = TopicIntake(clock, 2.0)
    with pytest.raises(ChunkRejected):
        intake.admit(sr * 3, sr, "u#0", 2, T0, False)
    stream.note("rejected_too_long: seq 2 ('u#0'): 3 s")
    level, message, values = stream.status(intake, None)
    assert (level, message) == (WARN, "3 audio chunk(s) rejected since the last report")
    assert values["rejected_chunks"] == 3 and values["rejected_too_long"] == 1
    assert values["events"] == "nonfinite:1,out_of_order:1" and values["last_event"].startswith("rejected_too_long")
    assert stream.status(intake, None)[:2] == (OK, "topic: listening")  # nothing new since
    stream.processing_error("processing_error: ValueError: odd")
    assert stream.status(intake, None)[2]["processing_errors"] == 1 and len(out) == 2  # the NaN block's frame too


def test_the_report_carries_the_source_and_the_playback(tok):
    stream, _, _, clock = make(tok, source="file")
    intake = TopicIntake(clock, 2.0)
    runner = SourceRunner(lambda b, w: None, None, live=object())
    runner.state, runner.utterances = "done", 2
    playback = SpeakerPlayback(delay_s=1.5, device="no-such-speaker-device")  # not started: disabled
    level, message, values = stream.status(intake, runner, playback, "no speaker", 3)
    assert (level, message) == (OK, "file: done") and values["utterances_streamed"] == 2
    assert values["playback_delay_s"] == 1.5 and values["playback_delay_updates"] == 3
    assert values["playback_enabled"] is False and values["playback_error"] == "no speaker"
    assert values["playback_skipped_samples"] == 0
    runner.state, runner.error = "error", "no such file"
    assert stream.status(intake, runner)[:2] == (ERROR, "audio source failed: no such file")
    playback.close()


def test_chunker_options_come_from_audio_yaml(tmp_path):
    assert chunker_options()["fill_rejected"] is True  # config/audio.yaml
    f = tmp_path / "audio.yaml"
    f.write_text("chunker:\n  clip_level: 0.5\nsource: {}\n")
    assert chunker_options(f) == {"clip_level": 0.5}
    f.write_text("source: {}\n")
    assert chunker_options(str(f)) == {}
    assert chunker_options(tmp_path / "missing.yaml") == {}  # no file: the chunker's defaults
    f.write_text("chunker: [1, 2\n")
    with pytest.raises(ValueError, match=r"audio\.yaml is not valid YAML"):
        chunker_options(f)
