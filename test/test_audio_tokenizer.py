"""The rvq_mel tokenizer (whisper_rvq shares its first 5 codebooks): streaming == offline, hierarchy,
config switch, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robogesture import paths
from robogesture.audio import tts
from robogesture.audio.frontend import AudioFrontEnd
from robogesture.audio.resample import resample
from robogesture.audio.tokenizer import load_config, make_tokenizer, tokenizer_spec
from robogesture.audio.tokenizer.rvq_mel import RvqMelTokenizer

MODEL_DIR = paths.models_dir() / "tokenizer_rvq"


@pytest.fixture(scope="module")
def tok() -> RvqMelTokenizer:
    t = make_tokenizer(
        {"backend": "rvq_mel"}
    )  # the configured default (config/tokenizer.yaml); whisper_rvq uses it too
    assert isinstance(t, RvqMelTokenizer)
    return t


@pytest.fixture(scope="module")
def speech(tok) -> np.ndarray:
    utt = tts.synthesize(
        "Streaming and offline codes must agree on every single frame, even here.", engine="piper", seed=11
    )
    return resample(utt.samples, utt.sample_rate, tok.sample_rate)


@pytest.fixture(scope="module")
def speech_espeak(tok) -> np.ndarray:
    utt = tts.synthesize("A second voice speaks with another rhythm and pitch.", engine="espeak", voice="en-gb+f4")
    return resample(utt.samples, utt.sample_rate, tok.sample_rate)


def _stream(tok, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    enc = tok.stream()
    rows, i = [], 0
    while i < x.size:
        n = int(rng.integers(1, 3 * tok.frame_size))
        rows.append(enc.push(x[i : i + n]))
        i += n
    rows.append(enc.flush())
    return np.concatenate(rows)


def test_geometry_of_the_shipped_model(tok):
    assert (tok.name, tok.sample_rate, tok.frame_size) == ("rvq_mel", 16000, 320)
    assert tok.frame_rate == 50.0 and tok.num_codebooks >= 4
    card = (MODEL_DIR / "MODEL_CARD.md").read_text()
    assert "Reconstruction error" in card
    cfg = json.loads((MODEL_DIR / "config.json").read_text())
    assert cfg["frame_rate"] == 50.0 and cfg["num_codebooks"] == tok.num_codebooks


@pytest.mark.parametrize("signal", ["tts", "noise"])
def test_streaming_equals_offline_bit_for_bit(tok, speech, signal):
    rng = np.random.default_rng(7)
    x = speech if signal == "tts" else (0.3 * rng.standard_normal(3 * tok.sample_rate + 123)).astype(np.float32)
    offline = tok.encode(x, pad_end=True)
    streamed = _stream(tok, x, rng)
    assert offline.shape == (int(np.ceil(x.size / tok.frame_size)), tok.num_codebooks)
    assert offline.dtype == np.int32
    assert np.array_equal(streamed, offline)
    assert np.array_equal(tok.encode(x), offline[: x.size // tok.frame_size])
    assert offline.min() >= 0 and offline.max() < tok.codebook_size
    if signal == "tts":
        assert len(np.unique(offline[:, 0])) > 10, "coarse codes follow the speech"


def test_reset_starts_a_fresh_utterance(tok, speech):
    enc = tok.stream()
    enc.push(np.random.default_rng(0).standard_normal(5000).astype(np.float32))
    enc.reset()
    assert enc.frames_done == 0
    assert np.array_equal(np.concatenate([enc.push(speech), enc.flush()]), tok.encode(speech, pad_end=True))


def test_front_end_codes_match_offline_codes_of_resampled_audio(tok):
    """Native-rate blocks through the chunker give the codes of the resampled clip."""
    utt = tts.synthesize("Chunker and tokenizer together.", engine="espeak")
    fe = AudioFrontEnd(tok)
    out = []
    n = 700
    for i in range(0, utt.samples.size, n):
        last = i + n >= utt.samples.size
        out += fe.push(utt.samples[i : i + n], utt.sample_rate, seq=i // n, utterance_id="u", end_of_utterance=last)
    codes = np.concatenate([f.codes for f in out])
    want = tok.encode(resample(utt.samples, utt.sample_rate, tok.sample_rate), pad_end=True)
    assert np.array_equal(codes, want)
    assert out[-1].end_of_utterance and all(not f.end_of_utterance for f in out[:-1])
    assert np.allclose([f.stamp for f in out], np.arange(len(out)) * 0.02)
    diag = fe.diagnostics()
    assert diag["resampled_blocks"] > 0 and diag["encode_ms_median"] > 0


def test_reconstruction_error_falls_as_codebooks_are_added(tok, speech, speech_espeak):
    """On audio made here (two TTS voices and noisy speech), each codebook lowers the feature error."""
    rng = np.random.default_rng(3)
    noisy = speech + 0.01 * rng.standard_normal(speech.size).astype(np.float32)
    feats = np.concatenate([tok.features(x) for x in (speech, speech_espeak, noisy)])
    codes = np.concatenate([tok.encode(x) for x in (speech, speech_espeak, noisy)])
    errs = [float(np.mean(feats**2))]
    for q in range(1, tok.num_codebooks + 1):
        errs.append(float(np.mean((feats - tok.decode_features(codes, q)) ** 2)))
    assert all(b < a for a, b in zip(errs, errs[1:])), errs
    # hierarchy: the first (coarse) codebook removes more error than any later one
    gains = -np.diff(errs)
    assert gains[0] == gains.max()
    assert errs[-1] < 0.35 * errs[0]


def test_backend_switch_is_one_config_value(tmp_path):
    spec = tokenizer_spec()  # config/tokenizer.yaml: the shipped models' codes
    assert (spec.name, spec.frame_rate, spec.num_codebooks) == ("whisper_rvq", 50.0, make_tokenizer().num_codebooks)
    r = tokenizer_spec({"backend": "rvq_mel"})
    assert (r.name, r.frame_rate, r.num_codebooks, r.codebook_size) == ("rvq_mel", 50.0, 8, 256)
    w = tokenizer_spec({"backend": "whisper_rvq"})
    assert (w.name, w.frame_rate, w.num_codebooks, w.codebook_size) == ("whisper_rvq", 50.0, 8, 256)
    mimi = tokenizer_spec({"backend": "mimi"})
    assert (mimi.name, mimi.sample_rate, mimi.frame_size, mimi.frame_rate) == ("mimi", 24000, 1920, 12.5)
    assert (mimi.num_codebooks, mimi.codebook_size) == (8, 2048)
    cfg_file = tmp_path / "tok.yaml"
    cfg_file.write_text("backend: mimi\nmimi:\n  num_codebooks: 4\n")
    assert tokenizer_spec(cfg_file).num_codebooks == 4
    with pytest.raises(ValueError, match="mimi.weights"):
        make_tokenizer(cfg_file)
    with pytest.raises(ValueError, match="not one of"):
        load_config({"backend": "encodec"})
    with pytest.raises(FileNotFoundError, match="train-tokenizer"):
        make_tokenizer({"backend": "rvq_mel", "rvq_mel": {"model_dir": str(tmp_path / "missing")}})
    with pytest.raises(FileNotFoundError, match="train-tokenizer --backend whisper_rvq"):
        make_tokenizer({"backend": "whisper_rvq", "whisper_rvq": {"model_dir": str(tmp_path / "missing")}})


def test_encode_rejects_what_the_chunker_must_handle(tok):
    with pytest.raises(ValueError, match="NaN"):
        tok.encode(np.array([0.0, np.nan] * 400, np.float32))
    with pytest.raises(ValueError, match="mono"):
        tok.stream().push(np.zeros((640, 2), np.float32))
    assert tok.encode(np.zeros(100, np.float32)).shape == (0, tok.num_codebooks)


def test_save_load_round_trip(tok, tmp_path, speech):
    tok.save(tmp_path / "copy")
    again = RvqMelTokenizer.load(tmp_path / "copy")
    assert np.array_equal(again.encode(speech), tok.encode(speech))
