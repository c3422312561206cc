"""`robogesture train-tokenizer` on a folder corpus (tiny model), and the sentence generator."""

from __future__ import annotations

import json

import numpy as np
import soundfile as sf

from robogesture.audio import tts
from robogesture.audio.tokenizer.rvq_mel import RvqMelTokenizer
from robogesture.cli import main
from robogesture.data.scripts import make_sentences


def test_sentences_are_varied_and_seeded():
    a, b = make_sentences(30, seed=4), make_sentences(30, seed=4)
    assert a == b and len(set(a)) > 25
    assert make_sentences(30, seed=5) != a
    assert all(tts.text_words(s) for s in a)


def test_train_from_a_folder_of_audio(tmp_path):
    corpus = tmp_path / "corpus" / "nested"
    corpus.mkdir(parents=True)
    for i, text in enumerate(make_sentences(12, seed=1)):
        utt = tts.synthesize(text, engine="espeak", voice=tts.ESPEAK_VOICES[i * 7 % len(tts.ESPEAK_VOICES)])
        suffix = ".flac" if i % 3 == 0 else ".wav"
        sf.write(str(corpus / f"u{i}{suffix}"), utt.samples, utt.sample_rate)
    (corpus / "notes.txt").write_text("not audio")
    out = tmp_path / "tok"
    rc = main(
        [
            "train-tokenizer",
            "--corpus",
            str(tmp_path / "corpus"),
            "--out",
            str(out),
            "--codebooks",
            "4",
            "--codebook-size",
            "16",
            "--iters",
            "3",
            "--seed",
            "2",
        ]
    )
    assert rc == 0
    tok = RvqMelTokenizer.load(out)
    assert (tok.num_codebooks, tok.codebook_size) == (4, 16)
    extra = json.loads((out / "config.json").read_text())["extra"]
    errs = extra["recon_mse_heldout"]
    assert len(errs) == 5 and all(b < a for a, b in zip(errs, errs[1:]))
    assert extra["corpus"]["clips"] == {"folder": 12}
    card = (out / "MODEL_CARD.md").read_text()
    assert "| 4 |" in card and "Reconstruction error" in card
    codes = tok.encode(np.random.default_rng(0).standard_normal(16000).astype(np.float32) * 0.1)
    assert codes.shape == (50, 4) and codes.max() < 16


def test_train_cli_rejects_bad_arguments(tmp_path):
    assert main(["train-tokenizer", "--out", str(tmp_path / "x")]) == 2
    assert main(["train-tokenizer", "--corpus", str(tmp_path / "missing"), "--out", str(tmp_path / "x")]) == 2
    assert main(["train-tokenizer", "--tts", "3", "--codebooks", "2", "--out", str(tmp_path / "x")]) == 2
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["train-tokenizer", "--corpus", str(empty), "--out", str(tmp_path / "x")]) == 1
