"""The chunker: mono mixing, resampling, framing, stamps, and every kind of bad input."""

from __future__ import annotations

import numpy as np
import pytest

from robogesture.audio.chunker import Chunker, ChunkerConfig
from robogesture.audio.resample import StreamResampler, resample

SR, N = 16000, 320


def _tone(sr: int, seconds: float, f: float = 440.0, amp: float = 0.3) -> np.ndarray:
    t = np.arange(int(sr * seconds)) / sr
    return (amp * np.sin(2 * np.pi * f * t)).astype(np.float32)


def _collect(ch: Chunker, x: np.ndarray, sr: int, sizes, **kw):
    frames, i = [], 0
    for n in sizes:
        if i >= len(x):
            break
        frames += ch.push(x[i : i + n], sr, **kw)
        i += n
    return frames


def _codes(ch: Chunker) -> list[str]:
    return [e.code for e in ch.drain_events()]


def test_partial_blocks_are_buffered_into_exact_frames():
    x = _tone(SR, 1.0)
    rng = np.random.default_rng(0)
    ch = Chunker(ChunkerConfig(SR, N))
    frames = _collect(ch, x, SR, rng.integers(1, 777, size=10_000))
    assert len(frames) == len(x) // N
    assert ch.buffered_samples == len(x) % N
    assert np.array_equal(np.concatenate([f.samples for f in frames]), x[: len(frames) * N])
    assert [f.index for f in frames] == list(range(len(frames)))
    assert np.allclose([f.stamp for f in frames], np.arange(len(frames)) * N / SR)
    last = ch.flush()
    assert len(last) == 1 and last[0].end_of_utterance and last[0].valid == len(x) % N
    assert np.array_equal(last[0].samples[: last[0].valid], x[len(frames) * N :])
    assert not last[0].samples[last[0].valid :].any()


def test_stereo_44k_is_mixed_and_resampled_like_offline():
    left, right = _tone(44100, 1.0, 300.0), _tone(44100, 1.0, 1200.0, 0.1)
    stereo = np.stack([left, right], axis=1)
    ch = Chunker(ChunkerConfig(SR, N))
    frames = _collect(ch, stereo, 44100, [441] * 200) + ch.flush()
    got = np.concatenate([f.samples for f in frames])[: frames[-1].index * N + frames[-1].valid]
    want = resample(((left + right) / 2).astype(np.float32), 44100, SR)
    assert got.size == want.size == SR
    assert np.allclose(got, want, atol=1e-6)
    assert ch.stats["downmixed_blocks"] == 100 and ch.stats["resampled_blocks"] == 100


def test_streaming_resampler_equals_offline():
    x = np.random.default_rng(1).standard_normal(22050 * 2).astype(np.float32) * 0.1
    rs = StreamResampler(22050, 16000)
    parts = [rs.process(x[i : i + 1000]) for i in range(0, x.size, 1000)] + [rs.flush()]
    assert np.array_equal(np.concatenate(parts), resample(x, 22050, 16000))


def test_int16_and_channels_first_input():
    ch = Chunker(ChunkerConfig(SR, N))
    pcm = np.ones(N, np.int16) * 16384
    (f,) = ch.push(pcm, SR)
    assert np.allclose(f.samples, 0.5)
    ch2 = Chunker(ChunkerConfig(SR, N))
    cf = np.stack([np.full(N, 0.2, np.float32), np.full(N, 0.4, np.float32)])  # (2, 320)
    (g,) = ch2.push(cf, SR)
    assert np.allclose(g.samples, 0.3)
    assert "transposed" in _codes(ch2)


def test_nonfinite_block_is_rejected_reported_and_keeps_the_timeline():
    x = _tone(SR, 0.1)
    bad = x[:N].copy()
    bad[5] = np.nan
    bad[9] = np.inf
    ch = Chunker(ChunkerConfig(SR, N))
    out = ch.push(x[:N], SR, seq=0) + ch.push(bad, SR, seq=1) + ch.push(x[2 * N : 3 * N], SR, seq=2)
    assert len(out) == 3
    assert all(np.isfinite(f.samples).all() for f in out)
    assert not out[1].samples.any(), "the rejected block becomes silence"
    assert np.array_equal(out[2].samples, x[2 * N : 3 * N])
    assert out[2].stamp == pytest.approx(2 * N / SR)
    assert ch.stats["rejected_nonfinite"] == 1
    assert "nonfinite" in _codes(ch)


def test_nonfinite_block_can_be_dropped_instead():
    ch = Chunker(ChunkerConfig(SR, N, fill_rejected=False))
    out = ch.push(np.full(N, np.nan, np.float32), SR) + ch.push(np.full(N, 0.1, np.float32), SR)
    assert len(out) == 1 and np.allclose(out[0].samples, 0.1)
    assert ch.stats["rejected_nonfinite"] == 1


def test_empty_and_garbage_blocks_never_raise():
    ch = Chunker(ChunkerConfig(SR, N))
    ok = np.full(N // 2, 0.1, np.float32)
    out = ch.push(ok, SR)
    for junk, sr in [
        (np.zeros(0, np.float32), SR),
        (None, SR),
        ("not audio", SR),
        (np.zeros((3, 3, 3), np.float32), SR),
        (ok, 0),
        (ok, float("nan")),
        (ok, None),
        ([object()], SR),
    ]:
        out += ch.push(junk, sr)
    assert out == [] and ch.buffered_samples == N // 2, "accepted audio is kept"
    out += ch.push(ok, SR)
    assert len(out) == 1 and np.allclose(out[0].samples, 0.1)
    assert ch.stats["empty_blocks"] == 1 and ch.stats["bad_input"] == 7
    codes = _codes(ch)
    assert {"empty", "bad_samples", "bad_shape", "bad_sample_rate"} <= set(codes)


def test_clipping_is_counted_and_over_range_clamped():
    x = np.linspace(-1.5, 1.5, N).astype(np.float32)
    ch = Chunker(ChunkerConfig(SR, N))
    (f,) = ch.push(x, SR)
    assert f.samples.max() == 1.0 and f.samples.min() == -1.0
    assert ch.stats["clipped_samples"] == int(np.sum(np.abs(x) >= 0.999))
    assert ch.stats["over_range_samples"] == int(np.sum(np.abs(x) > 1.0))
    assert "clipping" in _codes(ch)


def test_long_silence_is_reported_once_per_stretch():
    ch = Chunker(ChunkerConfig(SR, N, long_silence_s=1.0))
    quiet = np.zeros(SR // 10, np.float32)
    for _ in range(25):
        ch.push(quiet, SR)
    assert ch.stats["long_silence_events"] == 1
    ch.push(_tone(SR, 0.1), SR)
    for _ in range(11):
        ch.push(quiet, SR)
    assert ch.stats["long_silence_events"] == 2
    assert _codes(ch).count("long_silence") == 2


def test_out_of_order_and_skipped_seq():
    ch = Chunker(ChunkerConfig(SR, N))
    a, b, c = (np.full(N, v, np.float32) for v in (0.1, 0.2, 0.3))
    out = ch.push(a, SR, seq=0) + ch.push(c, SR, seq=2) + ch.push(b, SR, seq=1) + ch.push(b, SR, seq=2)
    assert [round(float(f.samples[0]), 2) for f in out] == [0.1, 0.3]
    assert ch.stats["out_of_order"] == 2 and ch.stats["seq_gaps"] == 1
    assert _codes(ch).count("out_of_order") == 2


def test_time_gaps_are_filled_and_big_jumps_restart_the_timeline():
    ch = Chunker(ChunkerConfig(SR, N, max_gap_fill_s=0.5))
    blk = np.full(N, 0.1, np.float32)
    out = ch.push(blk, SR, t0=10.0) + ch.push(blk, SR, t0=10.0 + 3 * N / SR)  # 2 frames missing
    assert [f.stamp for f in out] == pytest.approx([10.0, 10.02, 10.04, 10.06])
    assert not out[1].samples.any() and not out[2].samples.any()
    assert ch.stats["gap_fill_s"] == pytest.approx(0.04)
    # a stale block (wholly before the timeline) is dropped; a 5 s jump starts a new timeline
    out = ch.push(blk, SR, t0=9.0)
    assert out == [] and ch.stats["out_of_order"] == 1
    out = ch.push(blk, SR, t0=15.0)
    assert ch.stats["timeline_jumps"] == 1
    assert out[-1].stamp == pytest.approx(15.0)


def test_utterances_restart_frames_and_continue_the_clock():
    ch = Chunker(ChunkerConfig(SR, N))
    x = np.full(N + 100, 0.2, np.float32)
    a = ch.push(x, SR, utterance_id="u1")
    b = ch.push(x, SR, utterance_id="u2", end_of_utterance=True)
    # u1's partial frame was flushed when u2 began
    assert [(f.utterance_id, f.index, f.end_of_utterance) for f in a + b] == [
        ("u1", 0, False),
        ("u1", 1, True),
        ("u2", 0, False),
        ("u2", 1, True),
    ]
    assert b[1].stamp == pytest.approx(2 * N / SR), "timeline continues across utterances"
    assert ch.stats["utterances"] == 2


def test_message_problem_bounds_the_rate_and_the_length_of_one_message():
    from robogesture.audio.chunker import message_problem

    assert message_problem(16000, 16000, 2.0) is None
    assert message_problem(32000, 16000, 2.0) is None  # exactly 2 s
    assert message_problem(32001, 16000, 2.0)[0] == "too_long"
    assert message_problem(10, 200_000, 2.0)[0] == "sample_rate"
    assert message_problem(10, 7999, 2.0)[0] == "sample_rate"
    assert message_problem(10, 0, 2.0)[0] == "sample_rate"
    assert message_problem(10, float("nan"), 2.0)[0] == "sample_rate"
    assert message_problem(96000, 96000, 2.0) is None and message_problem(800, 8000, 2.0) is None
