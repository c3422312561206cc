"""Scenario scripts: what the robot says, with an emotion tag and (semantic corpus) gesture tags.

The default backend is a template/lexicon generator (:class:`TemplateScripts`): a semantic-centric
utterance is an optional opener, one or two *gesture carriers* (a class's ``examples`` from the
gesture library, with ``{t}`` replaced by one of its trigger phrases and the lexicon slots filled)
joined by connectors, and an optional tail; a beat-centric utterance is two to four neutral
clauses. The generator knows where it put each trigger, so a script carries exact tags
(class, word index). The optional LLM backend (:mod:`robogesture.data.llm`) produces the same
:class:`Script` objects from an OpenAI-compatible endpoint.

Word indices count the words of :func:`robogesture.audio.words.text_words` (the TTS word
tokenization), so a tag points at the same word the TTS reports a time for.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import yaml

from robogesture.audio.words import text_words
from robogesture.config_files import read_mapping
from robogesture.gestures.library import GestureLibrary

_SLOT_RE = re.compile(r"\{(t(?::[^}]*)?|thing|place|person|time)\}")
_FIRST_PERSON = {"i", "i'm", "i've", "i'll", "i'd"}


@dataclass
class Tag:
    """A semantic gesture request: perform ``cls`` on the word at ``word_index`` (the trigger's first word)."""

    cls: str
    word_index: int
    trigger: str = ""


@dataclass
class Script:
    text: str
    emotion: str
    scenario: str = ""
    tags: list[Tag] = field(default_factory=list)
    template: str = ""  # which templates made it (provenance, not used for splitting)
    source: str = "template"

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, d: dict) -> Script:
        return cls(
            text=d["text"],
            emotion=d["emotion"],
            scenario=d.get("scenario", ""),
            tags=[Tag(**t) for t in d.get("tags", [])],
            template=d.get("template", ""),
            source=d.get("source", "template"),
        )


def load_lexicon(path: str | Path | None = None) -> dict:
    """The script generator's lexicon (default config/synth_lexicon.yaml), checked for its sections."""
    lex, path = read_mapping(path, "synth_lexicon.yaml")
    for key in ("emotions", "scenarios", "persons", "times", "openers", "connectors", "tails", "neutral"):
        if not lex.get(key):
            raise ValueError(f"lexicon {path}: missing or empty {key!r}")
    if len(lex.get("emotion_weights", lex["emotions"])) != len(lex["emotions"]):
        raise ValueError(f"lexicon {path}: emotion_weights must match emotions")
    return lex


def lexicon_digest(lex: dict) -> str:
    return hashlib.sha256(yaml.safe_dump(lex, sort_keys=True).encode()).hexdigest()[:16]


def example_triggers(example: str, triggers: list[str]) -> list[str]:
    """Triggers an example accepts: those listed in its ``{t:a|b}`` slot, else all of the class's."""
    m = re.search(r"\{t:([^}]*)\}", example)
    return [a.strip().lower() for a in m.group(1).split("|")] if m else list(triggers)


def _fix_case(text: str) -> str:
    """Capital 'I' in first-person words; capital letter after sentence ends."""
    text = re.sub(r"\bi\b(?=['’]?\w*)", "I", text)
    text = re.sub(r"(^|[.!?]\s+)([a-z])", lambda m: m.group(1) + m.group(2).upper(), text)
    return text


class TemplateScripts:
    """The template/lexicon script generator (see the module docstring)."""

    def __init__(self, library: GestureLibrary, lexicon: dict | None = None) -> None:
        self.lib = library
        self.lex = lexicon or load_lexicon()
        self.scenarios = sorted(self.lex["scenarios"])
        w = np.asarray(self.lex.get("emotion_weights", [1.0] * len(self.lex["emotions"])), dtype=float)
        self.emotion_p = w / w.sum()

    # ------------------------------------------------------------------ pieces
    def _fill(
        self, template: str, rng: np.random.Generator, scenario: str, trigger: str | None = None
    ) -> tuple[str, int | None]:
        """Fill slots; returns the text and the character offset of the trigger (if ``{t}`` present)."""
        sc = self.lex["scenarios"][scenario]
        out, pos, trig_at = [], 0, None
        for m in _SLOT_RE.finditer(template):
            out.append(template[pos : m.start()])
            slot = m.group(1)
            if slot == "t" or slot.startswith("t:"):
                trig_at = sum(len(s) for s in out)
                value = trigger or ""
            elif slot == "thing":
                value = str(rng.choice(sc["things"]))
            elif slot == "place":
                value = str(rng.choice(sc["places"]))
            elif slot == "person":
                value = str(rng.choice(self.lex["persons"]))
            else:
                value = str(rng.choice(self.lex["times"]))
            out.append(value)
            pos = m.end()
        out.append(template[pos:])
        return "".join(out), trig_at

    def _emotion(self, rng: np.random.Generator, forced: str | None = None) -> str:
        if forced:
            return forced
        return str(rng.choice(self.lex["emotions"], p=self.emotion_p))

    def _assemble(
        self, clauses: list[tuple[str, int | None, bool]], rng: np.random.Generator
    ) -> tuple[str, list[int | None]]:
        """Join (clause, trigger offset, starts with a name) with an opener, connectors and sentence ends.

        Returns the text and each clause's trigger character offset in it. A clause that continues a
        sentence is lower-cased at its first letter unless it starts with a name; sentence starts are
        capitalized later by :func:`_fix_case` (which also keeps "I" upper-case).
        """
        text = ""
        offsets: list[int | None] = []
        if rng.random() < float(self.lex.get("opener_rate", 0.3)):
            text = str(rng.choice(self.lex["openers"])) + " "
        for k, (clause, trig, named) in enumerate(clauses):
            if k > 0:
                conn = str(rng.choice(self.lex["connectors"]))
                if text.rstrip()[-1:] in ".!?":  # the previous clause already ended its sentence
                    conn = " "
                text += conn
            if text and text.rstrip()[-1:] not in ".!?" and not named:
                clause = clause[:1].lower() + clause[1:]
            offsets.append(None if trig is None else len(text) + trig)
            text += clause
        text = text.strip()
        if text[-1:] not in ".!?":
            text += "."
        return text, offsets

    # ------------------------------------------------------------------ scripts
    def semantic(self, rng: np.random.Generator, max_gestures: int = 2, classes: list[str] | None = None) -> Script:
        """An utterance carrying one or two semantic gestures (classes drawn uniformly unless given)."""
        if classes is None:
            n = 1 + int(max_gestures > 1 and rng.random() < 0.45)
            classes = [str(c) for c in rng.choice(self.lib.names, size=n, replace=False)]
        names = list(classes)
        scenario = str(rng.choice(self.scenarios))
        clauses, chosen, templ = [], [], []
        for name in names:
            cls = self.lib[name]
            k = int(rng.integers(len(cls.examples)))
            trig = str(rng.choice(example_triggers(cls.examples[k], cls.triggers)))
            text, at = self._fill(cls.examples[k], rng, scenario, trig)
            clauses.append((text, at, cls.examples[k].startswith("{person}")))
            chosen.append((name, trig))
            templ.append(f"{name}/{k}")
        if rng.random() < float(self.lex.get("tail_rate", 0.3)):
            k = int(rng.integers(len(self.lex["tails"])))
            tail = self.lex["tails"][k]
            clauses.append((self._fill(tail, rng, scenario)[0], None, tail.startswith("{person}")))
            templ.append(f"tail/{k}")
        text, offsets = self._assemble(clauses, rng)
        text = _fix_case(text)
        tags = []
        for (name, trig), off in zip(chosen, offsets):
            if off is None:
                continue
            idx = len(text_words(text[:off]))
            tags.append(Tag(cls=name, word_index=idx, trigger=trig))
        emotions = [self.lib[n].emotion for n in names if self.lib[n].emotion]
        return Script(
            text=text,
            emotion=self._emotion(rng, emotions[0] if emotions else None),
            scenario=scenario,
            tags=tags,
            template="+".join(templ),
            source="template",
        )

    def beat(self, rng: np.random.Generator) -> Script:
        """A neutral utterance of two to four clauses (no gesture tags)."""
        scenario = str(rng.choice(self.scenarios))
        n = int(rng.integers(2, 5))
        ks = rng.choice(len(self.lex["neutral"]), size=n, replace=False)
        neutral = [self.lex["neutral"][int(k)] for k in ks]
        clauses = [(self._fill(t, rng, scenario)[0], None, t.startswith("{person}")) for t in neutral]
        text, _ = self._assemble(clauses, rng)
        return Script(
            text=_fix_case(text),
            emotion=self._emotion(rng),
            scenario=scenario,
            tags=[],
            template="+".join(f"neutral/{int(k)}" for k in ks),
            source="template",
        )


def tagged_words_ok(script: Script) -> bool:
    """True when every tag's word index points at the first word of its trigger."""
    words = [w.lower() for w in text_words(script.text)]
    for t in script.tags:
        trig = [w.lower() for w in text_words(t.trigger)] if t.trigger else []
        if not (0 <= t.word_index < len(words)):
            return False
        if trig and words[t.word_index : t.word_index + len(trig)] != trig:
            return False
    return True


def make_sentences(
    n: int, seed: int = 0, split: str | None = None, library: GestureLibrary | None = None, lexicon: dict | None = None
) -> list[str]:
    """``n`` utterance texts of :class:`TemplateScripts`, semantic and beat scripts drawn half and half.

    Deterministic for a seed, given the gesture library and the lexicon (config/gestures,
    config/synth_lexicon.yaml). With ``split``, only texts that land in that split of the corpora
    (config/synth.yaml ``splits``, :func:`robogesture.data.splits.split_of_text`) are kept: the
    audio tokenizers train on ``"train"`` sentences, so the corpora's val/test sentences stay unheard.
    """
    from robogesture.data.splits import split_of_text

    if library is None:
        from robogesture.gestures.library import load_library

        library = load_library()
    scripts = TemplateScripts(library, lexicon)
    ratios = salt = None
    if split is not None:
        from robogesture.data.pipeline import load_synth_config

        cfg = load_synth_config()["splits"]
        ratios, salt = cfg["ratios"], cfg["salt"]
    rng = np.random.default_rng(seed)
    out: list[str] = []
    for _ in range(100 * (n + 1)):  # bounded: a split of (almost) zero ratio is an error, not a hang
        if len(out) == n:
            break
        text = (scripts.semantic(rng) if rng.random() < 0.5 else scripts.beat(rng)).text
        if split is None or split_of_text(text, ratios, salt) == split:
            out.append(text)
    if len(out) < n:
        raise ValueError(f"make_sentences: only {len(out)} of {n} texts land in split {split!r} (config/synth.yaml)")
    return out
