"""Gesture tagging: which keyword triggers which class, and where the gesture is inserted.

Three steps, each with clear errors:

1. :func:`resolve_tags` -- a script's explicit tags are validated against the library (an unknown
   class or a word index outside the text is a :class:`TaggingError`); a script without tags (free
   text, e.g. from an LLM) is tagged by :func:`find_triggers`, a longest-match scan of the trigger
   phrases, keeping at most ``max_gestures`` non-adjacent hits.
2. :func:`align_words` -- maps the script's words onto the TTS word list (the TTS may split, merge
   or drop words), so each tag gets its keyword's start time from the speech.
3. :func:`schedule` -- a gesture starts ``lead`` seconds (0.4 s, paper) before its keyword; gestures
   whose intervals would overlap are dropped (reported), so every frame has at most one class.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass

import numpy as np

from robogesture.audio.words import text_words
from robogesture.data.scripts import Script, Tag
from robogesture.gestures.library import GestureLibrary


class TaggingError(ValueError):
    """A script's gesture tags cannot be used (unknown class, bad word index, keyword not spoken)."""


def _norm(word: str) -> str:
    return re.sub(r"[^\w]", "", word.lower().replace("’", "'"))


def trigger_index(library: GestureLibrary) -> dict[tuple[str, ...], list[str]]:
    """Trigger phrase (normalized word tuple) -> classes that use it."""
    out: dict[tuple[str, ...], list[str]] = {}
    for c in library:
        for t in c.triggers:
            out.setdefault(tuple(_norm(w) for w in text_words(t)), []).append(c.name)
    return out


def find_triggers(words: list[str], library: GestureLibrary) -> list[tuple[int, int, list[str]]]:
    """Longest-match scan: (word index, phrase length, candidate classes) for each trigger occurrence."""
    index = trigger_index(library)
    longest = max(len(k) for k in index)
    norm = [_norm(w) for w in words]
    hits, i = [], 0
    while i < len(norm):
        for n in range(min(longest, len(norm) - i), 0, -1):
            key = tuple(norm[i : i + n])
            if key in index:
                hits.append((i, n, sorted(index[key])))
                i += n
                break
        else:
            i += 1
    return hits


def resolve_tags(
    script: Script, library: GestureLibrary, rng: np.random.Generator, max_gestures: int = 2, min_word_gap: int = 4
) -> list[Tag]:
    """Validated tags of ``script`` (explicit ones checked, or found by trigger scan)."""
    words = text_words(script.text)
    if not words:
        raise TaggingError("script has no words")
    if script.tags:
        for t in script.tags:
            if t.cls not in library:
                raise TaggingError(f"unknown gesture class {t.cls!r} in script {script.text[:60]!r}")
            if not (0 <= t.word_index < len(words)):
                raise TaggingError(f"tag {t.cls!r}: word index {t.word_index} outside the {len(words)} words")
            if t.trigger:
                trig = [_norm(w) for w in text_words(t.trigger)]
                got = [_norm(w) for w in words[t.word_index : t.word_index + len(trig)]]
                if got != trig:
                    raise TaggingError(f"tag {t.cls!r}: words at {t.word_index} are {got}, not the trigger {trig}")
        return sorted(script.tags, key=lambda t: t.word_index)
    hits = find_triggers(words, library)
    order = rng.permutation(len(hits))
    chosen: list[Tag] = []
    for k in order:
        i, n, cands = hits[int(k)]
        if any(abs(i - t.word_index) < min_word_gap for t in chosen):
            continue
        chosen.append(Tag(cls=str(rng.choice(cands)), word_index=i, trigger=" ".join(words[i : i + n])))
        if len(chosen) >= max_gestures:
            break
    return sorted(chosen, key=lambda t: t.word_index)


def _subtokens(words: list[str]) -> tuple[list[str], list[int]]:
    """Normalized sub-tokens (hyphenated words split: "so-so" -> "so", "so") and their word index."""
    toks, owner = [], []
    for i, w in enumerate(words):
        for part in re.split(r"[-‐–]", w):
            p = _norm(part)
            if p:
                toks.append(p)
                owner.append(i)
    return toks, owner


def align_words(script_words: list[str], tts_words: list[str]) -> list[int | None]:
    """For each script word, the index of the matching TTS word (None where the TTS has no match).

    Matching runs on sub-tokens so that a TTS that splits or joins hyphenated words still matches;
    a script word maps to the TTS word holding its first matched sub-token.
    """
    a, a_owner = _subtokens(script_words)
    b, b_owner = _subtokens(tts_words)
    out: list[int | None] = [None] * len(script_words)
    sm = difflib.SequenceMatcher(a=a, b=b, autojunk=False)
    for block in sm.get_matching_blocks():
        for k in range(block.size):
            i = a_owner[block.a + k]
            if out[i] is None:
                out[i] = b_owner[block.b + k]
    return out


@dataclass
class Placement:
    """A tag with its keyword time and the gesture interval (seconds, on the sample's timeline)."""

    tag: Tag
    keyword: str
    keyword_start: float
    keyword_end: float
    start: float  # gesture onset = keyword_start - lead
    end: float = 0.0


def place_tags(
    tags: list[Tag], script_words: list[str], tts_words: list[tuple[str, float, float]], lead: float
) -> tuple[list[Placement], list[str]]:
    """Keyword times for tags; returns placements and the reasons for tags that could not be placed."""
    mapping = align_words(script_words, [w for w, _, _ in tts_words])
    placed, dropped = [], []
    for t in tags:
        j = mapping[t.word_index] if t.word_index < len(mapping) else None
        if j is None:
            dropped.append(f"{t.cls}: keyword {script_words[t.word_index]!r} not found in the TTS word times")
            continue
        w, s, e = tts_words[j]
        placed.append(Placement(t, w, float(s), float(e), float(s) - lead))
    return placed, dropped


def schedule(
    placements: list[Placement], durations: list[float], min_gap: float = 0.1, earliest: float = 0.0
) -> tuple[list[int], list[str]]:
    """Indices of the placements kept (in time order) so that gesture intervals never overlap."""
    order = sorted(range(len(placements)), key=lambda i: placements[i].start)
    kept, dropped, last_end = [], [], -np.inf
    for i in order:
        p = placements[i]
        if p.start < earliest:
            dropped.append(f"{p.tag.cls}: onset {p.start:.2f} s is before the audio starts")
            continue
        if p.start < last_end + min_gap:
            dropped.append(
                f"{p.tag.cls}: overlaps the previous gesture (onset {p.start:.2f} s < {last_end + min_gap:.2f} s)"
            )
            continue
        p.end = p.start + durations[i]
        last_end = p.end
        kept.append(i)
    return kept, dropped
