"""The ``whisper_rvq`` tokenizer (shipped in models/tokenizer_whisper_rvq) on speech made here.

- streaming equals offline for any way of cutting the audio into pushes, the last partial block
  included; codes come out one whole 1 s block at a time, at the frame that completes it;
- its acoustic codebooks are rvq_mel's, frame for frame;
- the semantic codebooks carry what is said more than who says it: one sentence by two different
  voices shares more semantic codes than two different sentences by one voice;
- the tokenizer stage (AudioFrontEnd) hands a block's codes out with the frame that completes
  it, stamped and numbered with the block's first frame; the utterance's last frame (here the
  empty end marker) carries the last partial block.
"""

from __future__ import annotations

import numpy as np
import pytest

from robogesture.audio import tts
from robogesture.audio.frontend import AudioFrontEnd
from robogesture.audio.resample import resample
from robogesture.audio.tokenizer import make_tokenizer, tokenizer_spec


@pytest.fixture(scope="module")
def tok():
    return make_tokenizer({"backend": "whisper_rvq"})


def speech(tok, text: str, engine: str = "espeak", voice: str | None = None) -> np.ndarray:
    u = tts.synthesize(text, engine=engine, voice=voice)
    return resample(u.samples, u.sample_rate, tok.sample_rate).astype(np.float32)


def test_geometry_and_spec(tok):
    spec = tokenizer_spec({"backend": "whisper_rvq"})
    assert (spec.name, spec.sample_rate, spec.frame_size, spec.num_codebooks, spec.codebook_size) == (
        "whisper_rvq",
        16000,
        320,
        8,
        256,
    )
    assert tok.spec == spec and tok.block_frames == 50 and tok.frame_rate == 50.0


def test_streaming_equals_offline_in_blocks(tok):
    x = speech(tok, "Put the red box on the table, and then wave goodbye to everyone.")
    x = x[: 320 * 143 + 100]  # 143 whole frames and a partial one: two full blocks and a partial block
    offline = tok.encode(x, pad_end=True)
    assert offline.shape == (144, 8) and offline.dtype == np.int32
    assert offline.min() >= 0 and offline.max() < 256
    rng = np.random.default_rng(0)
    for _ in range(2):
        enc = tok.stream()
        cuts = np.sort(rng.choice(np.arange(1, x.size), size=25, replace=False))
        rows = []
        for a, b in zip(np.r_[0, cuts], np.r_[cuts, x.size]):
            got = enc.push(x[a:b])
            assert len(got) % 50 == 0  # whole blocks only, until the flush
            assert len(got) == 0 or enc.frames_done >= sum(map(len, rows)) + len(got)
            rows.append(got)
        rows.append(enc.flush())
        assert len(rows[-1]) == 144 - 100  # the partial block
        np.testing.assert_array_equal(np.concatenate(rows), offline)
        enc.close()
    # frame by frame: nothing until frame 50 completes the first block
    enc = tok.stream()
    out = [enc.push(x[i * 320 : (i + 1) * 320]) for i in range(50)]
    assert all(len(o) == 0 for o in out[:49]) and len(out[49]) == 50
    np.testing.assert_array_equal(out[49], offline[:50])


def test_acoustic_codebooks_are_rvq_mel(tok):
    x = speech(tok, "Hello there, my friend.")
    rvq = make_tokenizer({"backend": "rvq_mel"})
    np.testing.assert_array_equal(tok.encode(x)[:, 3:], rvq.encode(x)[:, :5])


def dtw_mismatch(p: np.ndarray, q: np.ndarray) -> float:
    """Mean fraction of differing codes along the best monotonic alignment of two code sequences."""
    cost = (p[:, None, :] != q[None, :, :]).mean(axis=-1)
    n, m = cost.shape
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            acc[i, j] = cost[i - 1, j - 1] + min(acc[i - 1, j], acc[i, j - 1], acc[i - 1, j - 1])
    return float(acc[n, m] / (n + m))


@pytest.mark.slow  # Piper and espeak-ng speech through whisper-base's encoder, DTW: ~4 s
def test_semantic_codes_follow_the_words_more_than_the_voice(tok):
    """Two sentences, each by Piper (joe) and espeak-ng (en-us): aligned code sequences of the same
    words by two voices differ less than those of other words by one voice; rvq_mel's hardly tell."""
    texts = {
        "a": "Could you please open the window and look at the mountains?",
        "b": "Seven hungry cats were sleeping quietly under my old bicycle.",
    }
    clips = {
        (k, eng): speech(tok, t, engine=eng, voice=None if eng == "piper" else "en-us")
        for k, t in texts.items()
        for eng in ("piper", "espeak")
    }
    rvq = make_tokenizer({"backend": "rvq_mel"})
    margins = {}
    for name, codes in (("semantic", lambda x: tok.encode(x)[:, :3]), ("rvq_mel", rvq.encode)):
        c = {k: codes(x) for k, x in clips.items()}
        same_words = [dtw_mismatch(c[(k, "piper")], c[(k, "espeak")]) for k in texts]
        same_voice = [dtw_mismatch(c[("a", e)], c[("b", e)]) for e in ("piper", "espeak")]
        margins[name] = min(same_voice) - max(same_words)
        print(
            f"{name}: same words, two voices {np.round(same_words, 3)}; same voice, other words "
            f"{np.round(same_voice, 3)}; margin {margins[name]:.3f}"
        )
    assert margins["semantic"] > 0.05 and margins["semantic"] > margins["rvq_mel"] + 0.05


def test_frontend_hands_out_blocks_with_their_first_frame(tok):
    x = speech(tok, "One two three four five six seven eight nine ten.")[: 320 * 120]
    fe = AudioFrontEnd(tok)
    frames = fe.push(x[:16000], 16000, t0=100.0, seq=0, utterance_id="u1")
    frames += fe.push(x[16000:], 16000, seq=1, utterance_id="u1", end_of_utterance=True)
    assert len(frames) == 121  # 120 frames of audio + the empty end marker (the audio ended on a frame)
    assert frames[-1].frame.valid == 0
    with_codes = [(i, f) for i, f in enumerate(frames) if len(f.codes)]
    assert [i for i, _ in with_codes] == [49, 99, 120]  # the marker carries the last partial block
    assert [len(f.codes) for _, f in with_codes] == [50, 50, 20]
    assert [f.codes_seq for _, f in with_codes] == [0, 50, 100]
    np.testing.assert_allclose([f.codes_stamp for _, f in with_codes], [100.0, 101.0, 102.0], atol=1e-9)
    assert frames[-1].end_of_utterance
    np.testing.assert_array_equal(np.concatenate([f.codes for _, f in with_codes]), tok.encode(x))
    fe.close()
