"""TTS with word times: both engines, determinism, word-time sanity, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import soundfile as sf

from robogesture.audio import tts

TEXT = "Hello there, my name is Robo. Look at the big red box on the left!"


def _frame_rms(x: np.ndarray, sr: int, t0: float, t1: float) -> float:
    seg = x[int(t0 * sr) : max(int(t1 * sr), int(t0 * sr) + 1)]
    return float(np.sqrt(np.mean(seg.astype(np.float64) ** 2))) if seg.size else 0.0


def _check_words(utt: tts.Utterance) -> None:
    words = tts.text_words(utt.text)
    assert [w for w, _, _ in utt.words] == words
    starts = [s for _, s, _ in utt.words]
    assert starts == sorted(starts)
    for _, s, e in utt.words:
        assert 0.0 <= s <= e <= utt.duration
    # every word's span holds speech, and speech is louder inside words than in the pause after "Robo."
    peak = float(np.max(np.abs(utt.samples)))
    for w, s, e in utt.words:
        assert _frame_rms(utt.samples, utt.sample_rate, s, e) > 0.02 * peak, w


@pytest.mark.parametrize(
    "engine,kwargs",
    [("espeak", {"voice": "en-gb+f3", "rate": 190, "pitch": 60}), ("piper", {"length_scale": 1.1})],
)
def test_words_and_determinism(engine, kwargs):
    a = tts.synthesize(TEXT, engine=engine, seed=5, **kwargs)
    b = tts.synthesize(TEXT, engine=engine, seed=5, **kwargs)
    assert a.sample_rate == 22050 and a.samples.dtype == np.float32
    assert 2.0 < a.duration < 10.0
    assert np.isfinite(a.samples).all() and np.max(np.abs(a.samples)) == pytest.approx(0.8, abs=1e-3)
    assert np.array_equal(a.samples, b.samples), "same text, settings and seed must give the same audio"
    assert a.words == b.words
    assert a.settings["engine"] == engine and a.settings["seed"] == 5
    _check_words(a)


def test_piper_seed_and_prosody_change_the_audio():
    base = tts.synthesize("Please stop and take a deep breath.", engine="piper", seed=1)
    other_seed = tts.synthesize("Please stop and take a deep breath.", engine="piper", seed=2)
    slow = tts.synthesize("Please stop and take a deep breath.", engine="piper", seed=1, length_scale=1.5)
    assert not np.array_equal(base.samples, other_seed.samples)
    assert slow.duration > 1.25 * base.duration
    assert base.settings["word_timing"] == "alignment"


def test_piper_numbers_fall_back_to_espeak_relative_times():
    # "42" is two spoken words for one text word: Piper's grouping cannot match, times come from espeak
    utt = tts.synthesize("I have 42 friends.", engine="piper", seed=0)
    assert utt.settings["word_timing"] in ("espeak_relative", "mixed")
    assert [w for w, _, _ in utt.words] == ["I", "have", "42", "friends"]
    starts = [s for _, s, _ in utt.words]
    assert starts == sorted(starts) and all(0 <= s <= utt.duration for s in starts)


def test_espeak_voices_differ():
    a = tts.synthesize("Good morning everyone.", engine="espeak", voice="en-us")
    b = tts.synthesize("Good morning everyone.", engine="espeak", voice="en-gb-scotland+f2", pitch=70)
    assert a.samples.size != b.samples.size or not np.allclose(a.samples, b.samples)


def test_random_settings_are_valid_and_seeded():
    rng1, rng2 = np.random.default_rng(3), np.random.default_rng(3)
    for engine in tts.ENGINES:
        s1, s2 = tts.random_settings(engine, rng1), tts.random_settings(engine, rng2)
        assert s1 == s2
        voice = s1.pop("voice", None)
        utt = tts.synthesize("Okay.", engine=engine, voice=voice, **s1)
        assert utt.duration > 0.1


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="no words"):
        tts.synthesize("  ...  ", engine="espeak")
    with pytest.raises(ValueError, match="no voice"):
        tts.synthesize("hello", engine="espeak", voice="xx-nonexistent")
    with pytest.raises(ValueError, match="unknown TTS engine"):
        tts.synthesize("hello", engine="festival")
    with pytest.raises(TypeError):
        tts.synthesize("hello", engine="espeak", length_scale=2.0)


def test_save_and_cli(tmp_path):
    from robogesture.cli import main

    out = tmp_path / "hi.wav"
    assert (
        main(["tts", "--text", "Hi there, robot.", "--out", str(out), "--engine", "espeak", "--voice", "en-us+m3"]) == 0
    )
    data, sr = sf.read(str(out), dtype="float32")
    words = json.loads(out.with_suffix(".words.json").read_text())
    assert sr == words["sample_rate"] == 22050
    assert [w["word"] for w in words["words"]] == ["Hi", "there", "robot"]
    assert words["duration_s"] == pytest.approx(len(data) / sr, abs=1e-6)
    assert main(["tts", "--text", "x", "--out", str(out), "--engine", "espeak", "--length-scale", "2"]) == 2
