"""Audio sources (file, TTS, topic) and the optional speaker playback without a device."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import soundfile as sf

from robogesture.audio.chunker import Chunker, ChunkerConfig
from robogesture.audio.playback import SpeakerPlayback
from robogesture.audio.resample import resample
from robogesture.audio.sources import FileSource, TopicSource, make_source


def _stereo(sr: int, seconds: float) -> np.ndarray:
    t = np.arange(int(sr * seconds)) / sr
    return np.stack([0.4 * np.sin(2 * np.pi * 220 * t), 0.2 * np.sin(2 * np.pi * 660 * t)], axis=1).astype(np.float32)


@pytest.mark.parametrize(
    "suffix,subtype,tol", [(".wav", "FLOAT", 0.0), (".flac", "PCM_16", 1e-4), (".ogg", "VORBIS", None)]
)
def test_file_source_reads_every_sample(tmp_path, suffix, subtype, tol):
    data = _stereo(44100, 1.3)
    path = tmp_path / f"clip{suffix}"
    sf.write(str(path), data, 44100, subtype=subtype)
    src = FileSource(path, block_s=0.02, t0=5.0)
    blocks = list(src)
    assert src.sample_rate == 44100 and src.channels == 2
    got = np.concatenate([b.samples for b in blocks])
    assert got.shape == data.shape
    if tol is not None:
        assert np.max(np.abs(got - data)) <= tol
    else:  # lossy: the signal is still the same one
        assert np.corrcoef(got[:, 0], data[:, 0])[0, 1] > 0.99
    assert [b.seq for b in blocks] == list(range(len(blocks)))
    assert blocks[0].t0 == 5.0 and blocks[1].t0 == pytest.approx(5.0 + 882 / 44100)
    assert blocks[-1].end_of_utterance and not any(b.end_of_utterance for b in blocks[:-1])
    assert blocks[0].utterance_id == "clip"


def test_file_source_into_the_chunker(tmp_path):
    data = _stereo(22050, 1.0)
    path = tmp_path / "s.wav"
    sf.write(str(path), data, 22050, subtype="FLOAT")
    ch = Chunker(ChunkerConfig(16000, 320))
    frames = []
    for b in FileSource(path, block_s=0.03, t0=2.0):
        frames += ch.push(b.samples, b.sample_rate, b.t0, b.seq, b.utterance_id, b.end_of_utterance)
    got = np.concatenate([f.samples for f in frames])[:16000]
    assert np.allclose(got, resample(data.mean(axis=1), 22050, 16000), atol=1e-6)
    assert frames[0].stamp == 2.0 and frames[-1].end_of_utterance


def test_file_source_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        FileSource(tmp_path / "missing.wav")
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"RIFF nonsense")
    with pytest.raises(ValueError, match="cannot read"):
        FileSource(bad)
    with pytest.raises(ValueError, match="unsupported"):
        FileSource(__file__)


def test_tts_source_blocks_and_word_times():
    src = make_source("tts", texts=["One two three.", "Four five."], engine="espeak", gap_s=0.25)
    blocks = list(src)
    assert {b.utterance_id for b in blocks} == {"tts-0", "tts-1"}
    ends = [b for b in blocks if b.end_of_utterance]
    assert len(ends) == 2 and len(src.utterances) == 2
    first_of_second = next(b for b in blocks if b.utterance_id == "tts-1")
    assert first_of_second.t0 == pytest.approx(src.utterances[0].duration + 0.25)
    n0 = sum(b.samples.size for b in blocks if b.utterance_id == "tts-0")
    assert n0 == src.utterances[0].samples.size
    assert [w for w, _, _ in src.utterances[1].words] == ["Four", "five"]


def test_topic_source_feed_poll_and_iterate():
    src = TopicSource(max_blocks=3)
    for i in range(4):
        src.feed(np.full(320, i, np.float32), 16000, stamp=i * 0.02, seq=i, utterance_id="t")
    assert src.dropped == 1
    assert [b.seq for b in src.poll()] == [0, 1, 2]
    got = []

    def consume():
        got.extend(b.seq for b in src.blocks(timeout=0.02))

    th = threading.Thread(target=consume)
    th.start()
    src.feed(np.zeros(10, np.float32), 16000, 1.0, 7, end_of_utterance=True)
    src.close()
    th.join(timeout=5)
    assert not th.is_alive() and got == [7]


def test_unknown_source_kind():
    with pytest.raises(ValueError, match="unknown audio source"):
        make_source("radio")


def test_speaker_playback_without_a_device_disables_itself():
    sp = SpeakerPlayback(delay_s=1.0, device="no-such-speaker-device")
    assert sp.start() is False
    assert not sp.enabled and "disabled" in sp.error
    sp.play(np.zeros(320, np.float32), stamp=0.0)
    sp.play(np.zeros(441, np.float32), stamp=0.02, sample_rate=22050)
    assert 320 <= sp.stats["skipped_samples"] <= 640  # the 22.05 kHz block is resampled to 16 kHz
    sp.close()
    with pytest.raises(ValueError):
        SpeakerPlayback(delay_s=-1.0)
