"""The mimi backend through moshi's real loader, with random (non-zero) weights saved to safetensors."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robogesture.audio import tts
from robogesture.audio.frontend import AudioFrontEnd
from robogesture.audio.resample import resample
from robogesture.audio.tokenizer import make_tokenizer
from robogesture.audio.tokenizer.mimi import MimiTokenizer, make_random_weights

pytest.importorskip("moshi")
pytestmark = pytest.mark.slow  # builds and runs a Mimi codec (moshi) with random weights: ~6 s


@pytest.fixture(scope="module")
def mimi(tmp_path_factory) -> MimiTokenizer:
    torch.set_num_threads(1)
    path = make_random_weights(tmp_path_factory.mktemp("mimi") / "mimi_random.safetensors", seed=0)
    # the backend switch: one config value plus the local weights path
    tok = make_tokenizer({"backend": "mimi", "mimi": {"weights": str(path), "num_codebooks": 8, "threads": 1}})
    assert isinstance(tok, MimiTokenizer)
    return tok


@pytest.fixture(scope="module")
def speech(mimi) -> np.ndarray:
    utt = tts.synthesize("Mimi hears this short sentence.", engine="espeak", voice="en-us+m3")
    x = resample(utt.samples, utt.sample_rate, mimi.sample_rate)
    return x[: 2 * mimi.sample_rate]  # keep Mimi's share of the test time small: ~2 s of audio


def test_loaded_weights_are_the_saved_random_codebooks(mimi):
    assert (mimi.sample_rate, mimi.frame_size, mimi.frame_rate) == (24000, 1920, 12.5)
    assert (mimi.num_codebooks, mimi.codebook_size) == (8, 2048)
    books = [m for n, m in mimi.model.named_buffers() if n.endswith("embedding_sum")]
    assert len(books) == 32 and all(float(b.abs().sum()) > 0 for b in books)
    assert all(float(b) == 1.0 for n, b in mimi.model.named_buffers() if n.endswith("_initialized"))


def test_streaming_agrees_with_offline(mimi, speech):
    offline = mimi.encode(speech)
    enc = mimi.stream()
    rows = [enc.push(speech[i : i + 1000]) for i in range(0, speech.size, 1000)]
    enc.close()
    streamed = np.concatenate(rows)
    n = speech.size // mimi.frame_size
    assert offline.shape == streamed.shape == (n, 8)
    assert offline.min() >= 0 and offline.max() < 2048
    assert len(np.unique(offline[:, 0])) > 1 and len(np.unique(offline[:, -1])) > 1, "codes vary with the audio"
    agree = (offline == streamed).mean(axis=0)
    print("mimi streaming/offline agreement per codebook:", np.round(agree, 3).tolist())
    # not bit-exact (see tokenizer/mimi.py): the coarse first codebook must agree almost everywhere
    assert agree[0] >= 0.9
    assert agree.mean() >= 0.6


def test_front_end_resamples_16k_input_for_mimi(mimi, speech):
    fe = AudioFrontEnd(mimi)
    x16 = resample(speech, 24000, 16000)
    out = []
    for i in range(0, x16.size, 320):
        out += fe.push(x16[i : i + 320], 16000, seq=i // 320, utterance_id="m")
    out += fe.flush()
    fe.close()
    assert all(f.frame.samples.size == 1920 for f in out)
    assert np.allclose([f.stamp for f in out], np.arange(len(out)) * 0.08)
    assert sum(f.codes.shape[0] for f in out) == len(out)
    # one open stream per model: a second stream must wait for the first to close
    enc = mimi.stream()
    with pytest.raises(RuntimeError, match="one stream at a time"):
        mimi.stream()
    enc.close()


def test_missing_weights_are_a_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="docs/AUDIO.md"):
        make_tokenizer({"backend": "mimi", "mimi": {"weights": str(tmp_path / "nope.safetensors")}})
