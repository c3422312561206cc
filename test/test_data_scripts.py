"""Scenario scripts, gesture tagging, word alignment, splits and the (offline) LLM answer parser."""

from __future__ import annotations

import numpy as np
import pytest

from robogesture.audio.words import text_words
from robogesture.data.llm import LLMError, parse_response
from robogesture.data.pipeline import load_synth_config
from robogesture.data.scripts import Script, Tag, TemplateScripts, make_sentences, tagged_words_ok
from robogesture.data.splits import SPLITS, SettingsGrid, split_of_text
from robogesture.data.tagging import TaggingError, align_words, find_triggers, place_tags, resolve_tags, schedule
from robogesture.gestures.library import load_library


@pytest.fixture(scope="module")
def lib():
    return load_library()


@pytest.fixture(scope="module")
def gen(lib):
    return TemplateScripts(lib)


def test_template_scripts_are_varied_and_tagged(gen, lib):
    rng = np.random.default_rng(0)
    scripts = [gen.semantic(rng) for _ in range(600)]
    texts = {s.text for s in scripts}
    assert len(texts) >= 550  # thousands of distinct sentences over a corpus
    emotions = set(gen.lex["emotions"])
    used = set()
    for s in scripts:
        assert s.tags and tagged_words_ok(s), s
        assert s.emotion in emotions
        for t in s.tags:
            assert t.cls in lib and t.trigger in lib[t.cls].triggers
            used.add(t.cls)
    assert len(used) > 0.9 * len(lib)
    beat = [gen.beat(rng) for _ in range(200)]
    assert all(not b.tags for b in beat) and len({b.text for b in beat}) == 200


def test_resolve_tags_rejects_unknown_class_and_bad_index(lib):
    rng = np.random.default_rng(0)
    with pytest.raises(TaggingError, match="unknown gesture class"):
        resolve_tags(Script("Hello there.", "neutral", tags=[Tag("no_such_class", 0)]), lib, rng)
    with pytest.raises(TaggingError, match="outside"):
        resolve_tags(Script("Hello there.", "neutral", tags=[Tag("wave_hello", 7)]), lib, rng)
    with pytest.raises(TaggingError, match="not the trigger"):
        resolve_tags(Script("Hello there.", "neutral", tags=[Tag("wave_hello", 1, "hello")]), lib, rng)


def test_keyword_scan_for_untagged_text(lib):
    words = text_words("Well, on the other hand, the cake was huge and I think it was a bad idea.")
    hits = {(i, n): c for i, n, c in find_triggers(words, lib)}
    assert hits[(1, 4)] == ["on_other_hand"]  # longest match wins over shorter phrases
    assert ["big"] == hits[(next(i for i, w in enumerate(words) if w == "huge"), 1)]
    tags = resolve_tags(Script(" ".join(words), "neutral"), lib, np.random.default_rng(1), max_gestures=2)
    assert 1 <= len(tags) <= 2 and all(t.cls in lib for t in tags)
    assert all(abs(a.word_index - b.word_index) >= 4 for a, b in zip(tags, tags[1:]))


def test_alignment_survives_split_and_dropped_words():
    script = text_words("The movie was so-so, on the other hand.")
    tts = ["The", "movie", "was", "so", "so", "on", "other", "hand"]  # TTS split the hyphen, dropped "the"
    m = align_words(script, tts)
    assert m[3] == 3 and m[4] == 5 and m[5] is None and m[6] == 6
    words = [(w, 0.3 * i, 0.3 * i + 0.25) for i, w in enumerate(tts)]
    placed, dropped = place_tags([Tag("so_so", 3, "so-so"), Tag("on_other_hand", 5)], script, words, lead=0.4)
    assert [p.tag.cls for p in placed] == ["so_so"] and placed[0].start == pytest.approx(0.9 - 0.4)
    assert dropped and "not found" in dropped[0]


def test_schedule_drops_overlaps_and_early_onsets(lib):
    words = text_words("a b c d e f g h")
    times = [(w, 0.5 * i, 0.5 * i + 0.4) for i, w in enumerate(words)]
    tags = [Tag("wave_hello", 0), Tag("big", 2), Tag("small", 6)]
    placed, _ = place_tags(tags, words, times, lead=0.4)
    kept, dropped = schedule(placed, [1.5, 1.5, 1.5], min_gap=0.1)
    assert kept == [1, 2] and len(dropped) == 1 and "before the audio starts" in dropped[0]
    # shifted timeline: every onset is after 0 s, the second gesture overlaps the first
    times = [(w, 1.0 + 0.5 * i, 1.4 + 0.5 * i) for i, w in enumerate(words)]
    placed, _ = place_tags(tags, words, times, lead=0.4)
    kept, dropped = schedule(placed, [1.5, 1.5, 1.5], min_gap=0.1)
    assert kept == [0, 2] and "overlaps" in dropped[0]


def test_splits_are_disjoint_by_sentence_and_setting(gen):
    cfg = load_synth_config()
    ratios, salt = cfg["splits"]["ratios"], cfg["splits"]["salt"]
    rng = np.random.default_rng(3)
    texts = {gen.semantic(rng).text for _ in range(800)}
    by_split = {s: {t for t in texts if split_of_text(t, ratios, salt) == s} for s in SPLITS}
    assert all(by_split[s] for s in SPLITS)
    assert not (by_split["train"] & by_split["test"]) and not (by_split["train"] & by_split["val"])
    assert split_of_text("Hello, World!", ratios, salt) == split_of_text("hello world", ratios, salt)
    grid = SettingsGrid(cfg["tts"])
    ids = {s: {c.id for c in grid.cells[s]} for s in SPLITS}
    assert not (ids["train"] & ids["test"]) and not (ids["train"] & ids["val"]) and not (ids["val"] & ids["test"])
    assert "espeak:en-gb-x-gbcwmd+m1" in ids["test"] and "piper:joe:L3N0" in ids["test"]
    for split in SPLITS:
        for _ in range(50):
            st, kwargs = grid.draw(split, rng)
            assert grid.split_of[st.id] == split


def test_sentences_for_the_tokenizers_are_seeded_and_from_the_train_split(lib):
    cfg = load_synth_config()["splits"]
    a = make_sentences(60, seed=7, split="train", library=lib)
    assert a == make_sentences(60, seed=7, split="train", library=lib) and len(set(a)) == 60
    assert all(split_of_text(t, cfg["ratios"], cfg["salt"]) == "train" for t in a)
    assert a != make_sentences(60, seed=8, split="train", library=lib)
    anything = make_sentences(200, seed=7, library=lib)
    assert {split_of_text(t, cfg["ratios"], cfg["salt"]) for t in anything} == set(SPLITS)
    with pytest.raises(ValueError, match="split 'nowhere'"):
        make_sentences(3, seed=0, split="nowhere", library=lib)


def test_llm_answer_parsing_offline(lib):
    answer = (
        'Sure!\n```json\n{"text": "Hello there! The cake was huge.", "emotion": "happy", '
        '"gestures": [{"class": "wave_hello", "keyword": "Hello"}, {"class": "big", "keyword": "huge"}]}\n```'
    )
    s = parse_response(answer, "cafe")
    assert s.source == "llm" and [t.cls for t in s.tags] == ["wave_hello", "big"] and s.tags[1].word_index == 5
    assert resolve_tags(s, lib, np.random.default_rng(0))  # valid tags pass tagging
    bad = parse_response('{"text": "Hi there.", "gestures": [{"class": "moonwalk", "keyword": "Hi"}]}')
    with pytest.raises(TaggingError, match="unknown gesture class"):
        resolve_tags(bad, lib, np.random.default_rng(0))
    with pytest.raises(LLMError, match="does not occur"):
        parse_response('{"text": "Hi there.", "gestures": [{"class": "big", "keyword": "huge"}]}')
    with pytest.raises(LLMError):
        parse_response("no json here")
