"""Optional LLM script backend: any OpenAI-compatible ``/chat/completions`` endpoint (off by default).

Enable with ``scripts.backend: llm`` and ``scripts.llm.base_url`` / ``model`` in config/synth.yaml;
the API key is read from the environment variable named by ``api_key_env``. The model is asked
for one utterance in JSON: ``{"text": ..., "emotion": ..., "gestures": [{"class": ..., "keyword":
...}]}`` for a scenario, an emotion and a few candidate classes with their triggers.
:func:`parse_response` turns the reply into a :class:`~robogesture.data.scripts.Script`; the
tagging stage then validates it like any script (an unknown class or a keyword missing from the
text rejects the sample). Only ``urllib`` is used; nothing here runs unless configured.
LLM output is not reproducible from a seed; the corpus index records ``script_source: llm``.
"""

from __future__ import annotations

import json
import os
import re
import urllib.error
import urllib.request

import numpy as np

from robogesture.audio.words import text_words
from robogesture.data.scripts import Script, Tag
from robogesture.gestures.library import GestureLibrary

PROMPT = (
    "You write one short thing a friendly humanoid robot says in an everyday scenario ({scenario}), "
    "with the emotion '{emotion}'. Use one or two of these gesture classes, each triggered by saying "
    "one of its trigger phrases verbatim:\n{classes}\n"
    'Reply with JSON only: {{"text": "...", "emotion": "{emotion}", "gestures": '
    '[{{"class": "<class name>", "keyword": "<trigger phrase as it appears in the text>"}}]}}'
)


class LLMError(RuntimeError):
    """The endpoint failed or answered something that is not a usable script."""


def parse_response(content: str, scenario: str = "", source: str = "llm") -> Script:
    """Parse the model's JSON answer (possibly inside a code fence) into a Script with tags."""
    m = re.search(r"\{.*\}", content, flags=re.S)
    if not m:
        raise LLMError(f"no JSON object in the LLM answer: {content[:120]!r}")
    try:
        obj = json.loads(m.group(0))
    except json.JSONDecodeError as exc:
        raise LLMError(f"invalid JSON from the LLM: {exc}") from None
    text = str(obj.get("text", "")).strip()
    if not text_words(text):
        raise LLMError("the LLM answer has no text")
    words = [w.lower() for w in text_words(text)]
    tags = []
    for g in obj.get("gestures", []) or []:
        cls = str(g.get("class", "")).strip()
        kw = [w.lower() for w in text_words(str(g.get("keyword", "")))]
        idx = next((i for i in range(len(words)) if kw and words[i : i + len(kw)] == kw), None)
        if idx is None:
            raise LLMError(f"keyword {g.get('keyword')!r} of class {cls!r} does not occur in the text")
        tags.append(Tag(cls=cls, word_index=idx, trigger=" ".join(text_words(str(g.get("keyword", ""))))))
    return Script(text=text, emotion=str(obj.get("emotion", "neutral")), scenario=scenario, tags=tags, source=source)


class LLMScripts:
    """Semantic scripts from an OpenAI-compatible chat endpoint."""

    def __init__(
        self,
        library: GestureLibrary,
        base_url: str = "",
        model: str = "",
        api_key_env: str = "OPENAI_API_KEY",
        timeout_s: float = 30.0,
        emotions: tuple[str, ...] = ("neutral", "happy", "excited", "calm", "sad"),
        scenarios: tuple[str, ...] = ("cafe", "museum", "school", "office", "travel", "home"),
    ) -> None:
        if not base_url or not model:
            raise ValueError("scripts.llm needs base_url and model (config/synth.yaml) to use the LLM backend")
        self.lib = library
        self.url = base_url.rstrip("/") + "/chat/completions"
        self.model = model
        self.key = os.environ.get(api_key_env, "")
        self.timeout = float(timeout_s)
        self.emotions, self.scenarios = emotions, scenarios

    def _prompt(self, rng: np.random.Generator, max_gestures: int) -> tuple[str, str]:
        scenario = str(rng.choice(self.scenarios))
        emotion = str(rng.choice(self.emotions))
        names = rng.choice(self.lib.names, size=min(4, len(self.lib)), replace=False)
        lines = "\n".join(f"- {n}: {', '.join(self.lib[str(n)].triggers)}" for n in names)
        return scenario, PROMPT.format(scenario=scenario, emotion=emotion, classes=lines)

    def semantic(self, rng: np.random.Generator, max_gestures: int = 2) -> Script:
        scenario, prompt = self._prompt(rng, max_gestures)
        body = json.dumps({"model": self.model, "messages": [{"role": "user", "content": prompt}], "temperature": 0.9})
        req = urllib.request.Request(self.url, data=body.encode(), headers={"Content-Type": "application/json"})
        if self.key:
            req.add_header("Authorization", f"Bearer {self.key}")
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as resp:
                reply = json.loads(resp.read().decode())
            content = reply["choices"][0]["message"]["content"]
        except (urllib.error.URLError, TimeoutError, OSError, KeyError, IndexError, ValueError) as exc:
            raise LLMError(f"LLM request to {self.url} failed: {exc}") from None
        return parse_response(content, scenario)
