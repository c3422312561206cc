"""Replies to the user: a tagged sentence or two, as the paper's LoRA-tuned LLM gives them.

Every reply starts with an emotion/action tag in brackets (``[chat]``, ``[excited]``, ``[warm]``,
``[angry]`` ...) followed by the words (the paper's prompt, :data:`SYSTEM_PROMPT`).
:func:`parse_tagged` turns any model output into ``(tag, text)``: a missing or unknown tag becomes
the default tag, markup is removed, the length is capped.

Backends (:func:`make_responder`):

- :class:`EmbeddedResponder` (default, no service): keyword intents (greeting, farewell, thanks,
  questions about the robot, weather, finding things, help, compliments, jokes, negative and
  positive feelings, questions, statements, and not understood) with several tagged templates
  each. The choice is deterministic for a seed, the turn number and the text, so a conversation
  replays exactly, yet varies from turn to turn. The words use trigger phrases of the gesture
  library (config/gestures/*.yaml: "hello", "welcome", "let me help", "over there", "wow" ...)
  so the robot's gestures have semantic cues to follow.
- :class:`ChatEndpointResponder`: any OpenAI-compatible ``/chat/completions`` endpoint through
  urllib with a timeout. Any failure (down, slow, bad JSON, empty answer) falls back to the
  embedded backend; the reply records why (``fallback``).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
import urllib.error
import urllib.request
from dataclasses import dataclass, field

from robogesture.dialogue.style import GestureStyle

SYSTEM_PROMPT = (
    "You are an expressive humanoid robot companion. You must respond to the user colloquially with rich "
    "emotions. CRITICAL: You MUST begin every response with an emotion/action tag enclosed in brackets "
    "(e.g., [chat], [excited], [warm], [angry]), followed by your verbal reply."
)
TAGS = ("chat", "excited", "warm", "angry", "sad", "surprised", "calm", "thinking")
DEFAULT_TAG = "chat"
_TAG_RE = re.compile(r"^\s*[\[(]\s*([A-Za-z_ -]{1,24})\s*[\])]\s*")
_MARKUP_RE = re.compile(r"[*_`#~<>|]+|\s*\([^)]*\)\s*(?=$)")


@dataclass
class Reply:
    """A tagged reply. ``text`` has no tag; :attr:`tagged` is the paper's form."""

    tag: str
    text: str
    intent: str
    backend: str  # embedded | chat_endpoint
    compute_s: float = 0.0
    fallback: str = ""  # why the configured backend was not used ("" = it was)
    raw: str = ""

    @property
    def tagged(self) -> str:
        return f"[{self.tag}] {self.text}"


def parse_tagged(raw: str, tags=TAGS, default: str = DEFAULT_TAG, max_chars: int = 400) -> tuple[str, str]:
    """``"[Excited] Wow!"`` -> ``("excited", "Wow!")``; a missing or unknown tag gives ``default``.

    Extra leading tags are dropped, markdown-ish markup removed, whitespace collapsed and the text
    cut at a sentence end before ``max_chars``.
    """
    text = str(raw or "").strip()
    tag = ""
    while True:
        m = _TAG_RE.match(text)
        if not m:
            break
        if not tag:
            tag = m.group(1).strip().lower().replace(" ", "_")
        text = text[m.end() :]
    if tag not in tags:
        tag = default
    text = re.sub(r"\s+", " ", _MARKUP_RE.sub(" ", text)).strip()
    if len(text) > max_chars:
        cut = max(text.rfind(p, 0, max_chars) for p in ".!?")
        text = text[: cut + 1] if cut > 0 else text[:max_chars].rsplit(" ", 1)[0] + "."
    return tag, text


# ------------------------------------------------------------------------------------------ embedded

# intent -> patterns (searched in the lower-cased text, word boundaries), in priority order
_INTENTS: list[tuple[str, tuple[str, ...]]] = [
    ("farewell", (r"good ?bye", r"bye", r"see you", r"good night", r"i have to go", r"i'?m leaving", r"farewell")),
    ("thanks", (r"thanks?", r"thank you", r"appreciate", r"grateful")),
    (
        "negative",
        (
            r"sad",
            r"tired",
            r"upset",
            r"angry",
            r"stress(ed)?",
            r"lonely",
            r"bad day",
            r"worried",
            r"frustrat\w*",
            r"annoy\w*",
            r"awful",
            r"terrible",
            r"depress\w*",
            r"not (feeling )?(well|good)",
        ),
    ),
    (
        "compliment",
        (
            r"you'?re (so |very |really )?(cool|great|smart|awesome|amazing|cute|nice|clever)",
            r"good (job|robot)",
            r"well done",
            r"i like you",
            r"i love you",
            r"nice (moves|robot)",
        ),
    ),
    (
        "positive",
        (r"happy", r"great news", r"excited", r"i passed", r"i won", r"got the job", r"wonderful", r"birthday"),
    ),
    (
        "weather",
        (r"weather", r"rain\w*", r"sunny", r"snow\w*", r"cold outside", r"hot outside", r"forecast", r"temperature"),
    ),
    ("find", (r"where (is|are|did)", r"find", r"looking for", r"do you see", r"can you see", r"lost my")),
    ("help", (r"help", r"can you (do|show|tell)", r"how do i", r"could you", r"assist")),
    ("joke", (r"joke", r"funny", r"make me laugh")),
    ("wellbeing", (r"how are you", r"how'?s it going", r"how do you feel", r"are you (ok|okay|alright)")),
    (
        "about_robot",
        (
            r"who are you",
            r"what are you",
            r"your name",
            r"are you a robot",
            r"how old are you",
            r"what can you do",
            r"tell me about yourself",
            r"how do you move",
        ),
    ),
    (
        "greeting",
        (r"hello", r"hi", r"hey", r"good (morning|afternoon|evening)", r"greetings", r"howdy", r"nice to meet you"),
    ),
    ("question", (r"^(what|why|how|when|who|which|where|do|does|did|is|are|can|could|would|should|will)\b", r"\?$")),
]
_COMPILED = [(name, [re.compile(rf"(?<![\w']){p}(?![\w'])") for p in pats]) for name, pats in _INTENTS]

# intent -> (tag, text) templates; {topic} is a short echo of the user's words where it reads well
TEMPLATES: dict[str, list[tuple[str, str]]] = {
    "greeting": [
        ("excited", "Hello! Welcome, I'm so glad you're here. What shall we talk about?"),
        ("warm", "Hi there, nice to meet you! Come in and make yourself at home."),
        ("chat", "Hey there! Good to see you. How can I help you today?"),
        ("excited", "Oh, hello everyone! I can't wait to hear what's on your mind."),
    ],
    "farewell": [
        ("warm", "Goodbye! It was lovely talking with you. Take care, and see you soon!"),
        ("chat", "Bye bye! Come back any time, I'll be right here."),
        ("sad", "Oh, leaving already? Too bad. Goodbye, and see you later!"),
    ],
    "thanks": [
        ("warm", "You're very welcome! It's my pleasure, honestly."),
        ("chat", "No problem at all. Happy to help, any time!"),
        ("excited", "Aw, thank you for saying that! Let me know if you need a hand again."),
    ],
    "about_robot": [
        ("excited", "I'm a humanoid robot, and I move my hands while I talk! Look, watch this."),
        ("chat", "Me? I'm a robot companion. I listen, I think, and I gesture with both hands when I speak."),
        ("thinking", "Let me think. I'm a robot that turns words into gestures, step by step."),
    ],
    "wellbeing": [
        ("warm", "I'm doing great, thanks for asking! It's always nice to have someone to talk to."),
        ("excited", "I'm fantastic! My batteries are full and I'm so excited to chat with you."),
        ("chat", "Pretty good, thank you! Everything is okay here. And how about you?"),
    ],
    "weather": [
        (
            "chat",
            "I can't look outside from here, but if you see clouds up there in the sky, take an umbrella for the rain!",
        ),
        ("thinking", "Hmm, I don't know the forecast, I'm not connected. Maybe look out the window, over there."),
        ("warm", "Whatever the weather, I hope it's a wonderful day for you. Dress warm if it's cold!"),
    ],
    "find": [
        ("chat", "Let me take a look. Ah, yes! I think it's right over there, on the left."),
        ("thinking", "Hmm, let me think. Did you check up high, at the top of the shelf? Or maybe down below?"),
        ("chat", "Let me help you look. Is it big or small? Tell me, and we'll find it together."),
    ],
    "help": [
        ("warm", "Of course, let me help! Tell me what you need, and we'll do it step by step."),
        ("chat", "Sure, I can help. First of all, tell me a little bit more about it."),
        ("excited", "Yes, absolutely! How can I help? I'm all ears, so go ahead."),
    ],
    "compliment": [
        ("excited", "Wow, thank you! That's so nice of you. You made my day!"),
        ("warm", "Aw, that means a lot to me. I mean it, from the heart. Thank you!"),
        ("excited", "Awesome! I'm proud of my moves. Give me five!"),
    ],
    "joke": [
        ("excited", "Okay, here you go! Why did the robot go on holiday? To recharge its batteries! So funny, right?"),
        ("chat", "A joke? Let me think. What do you call a robot that sings? A high voltage tenor! Ha!"),
    ],
    "negative": [
        ("warm", "Oh, I'm sorry to hear that. Take it easy, I'm right here with you, and I'm listening."),
        ("calm", "That sounds hard. Relax, take a deep breath. One step at a time, and it will get better."),
        ("sad", "Unfortunately, days like that happen. I'm sorry. Do you want to tell me about it?"),
    ],
    "positive": [
        ("excited", "Wow, that's amazing! I'm so excited for you. Well done!"),
        ("excited", "Hooray! That's fantastic news. Let's celebrate!"),
        ("warm", "That's wonderful, I'm really happy for you. You deserve it!"),
    ],
    "question": [
        ("thinking", "Good question. Let me think. I'm not sure, but maybe we can figure it out together."),
        ("chat", "Hmm, that's a big one. On one hand it's simple, on the other hand there's a lot to it."),
        ("chat", "I don't know for sure. What do you think? I'd love to hear your idea."),
    ],
    "statement": [
        ("chat", "Oh, really? Tell me more about that, I'm listening."),
        ("surprised", "Wow, I didn't know that! That's interesting."),
        ("chat", "I see. That's a good point, and I think it really matters."),
        ("warm", "Okay, I get it. Thanks for telling me."),
    ],
    "unintelligible": [
        ("chat", "Sorry, I didn't catch that. Could you say it again, a little bit slower?"),
        ("calm", "Hmm, I couldn't hear you well. Please say it once more."),
        ("chat", "Sorry, one more time please? I missed that."),
    ],
}


def detect_intent(text: str) -> str:
    """The first matching intent of :data:`_INTENTS`; ``statement`` for other words, ``unintelligible`` for none."""
    t = re.sub(r"\s+", " ", str(text or "").lower()).strip()
    if not re.search(r"[a-z]", t):
        return "unintelligible"
    for name, pats in _COMPILED:
        if any(p.search(t) for p in pats):
            return name
    return "statement"


class EmbeddedResponder:
    """Rule/template replies: :func:`detect_intent` then a seeded choice among the intent's templates.

    The choice depends on ``seed``, the turn number and the text only, and never repeats the
    previous reply of the same intent while the intent has others.
    """

    name = "embedded"

    def __init__(self, seed: int = 0, templates: dict[str, list[tuple[str, str]]] | None = None) -> None:
        self.seed = int(seed)
        self.templates = templates or TEMPLATES
        missing = [k for k in (*[n for n, _ in _INTENTS], "statement", "unintelligible") if not self.templates.get(k)]
        if missing:
            raise ValueError(f"responder templates missing for intents {missing}")
        self.turn = 0
        self._last: dict[str, int] = {}

    def reply(self, text: str, intent: str | None = None) -> Reply:
        t = time.perf_counter()
        intent = intent or detect_intent(text)
        options = self.templates[intent]
        digest = hashlib.sha256(f"{self.seed}|{self.turn}|{str(text).strip().lower()}".encode()).digest()
        k = int.from_bytes(digest[:8], "little") % len(options)
        if len(options) > 1 and self._last.get(intent) == k:
            k = (k + 1) % len(options)
        self._last[intent] = k
        self.turn += 1
        tag, words = options[k]
        return Reply(tag, words, intent, self.name, time.perf_counter() - t)


# ------------------------------------------------------------------------------------------ endpoint


@dataclass
class ChatEndpointConfig:
    url: str = "http://127.0.0.1:8000/v1"  # base URL; /chat/completions is appended
    model: str = "qwen3-4b-instruct"
    system_prompt: str = SYSTEM_PROMPT
    api_key_env: str = ""  # name of an environment variable holding a bearer token ("" = none)
    timeout_s: float = 2.0
    max_tokens: int = 80
    temperature: float = 0.7
    history_turns: int = 4


@dataclass
class ChatEndpointResponder:
    """An OpenAI-compatible chat endpoint; falls back to ``fallback`` on any failure."""

    config: ChatEndpointConfig
    fallback_responder: EmbeddedResponder
    history: list[dict] = field(default_factory=list)
    failures: int = 0
    name: str = "chat_endpoint"

    def _request(self, text: str) -> str:
        cfg = self.config
        messages = [
            {"role": "system", "content": cfg.system_prompt},
            *self.history[-2 * cfg.history_turns :],
            {"role": "user", "content": text},
        ]
        body = json.dumps(
            {
                "model": cfg.model,
                "messages": messages,
                "max_tokens": cfg.max_tokens,
                "temperature": cfg.temperature,
                "stream": False,
            }
        ).encode()
        headers = {"Content-Type": "application/json"}
        key = os.environ.get(cfg.api_key_env, "") if cfg.api_key_env else ""
        if key:
            headers["Authorization"] = f"Bearer {key}"
        req = urllib.request.Request(
            cfg.url.rstrip("/") + "/chat/completions", data=body, headers=headers, method="POST"
        )
        with urllib.request.urlopen(req, timeout=cfg.timeout_s) as resp:
            payload = json.loads(resp.read(1 << 20).decode("utf-8", "replace"))
        content = payload["choices"][0]["message"]["content"]
        if not isinstance(content, str) or not content.strip():
            raise ValueError("empty completion")
        return content

    def reply(self, text: str, intent: str | None = None) -> Reply:
        t = time.perf_counter()
        if intent == "unintelligible":  # nothing to send: the embedded fallback asks again
            r = self.fallback_responder.reply(text, intent)
            r.fallback = "unintelligible input"
            return r
        try:
            raw = self._request(text)
        except (urllib.error.URLError, TimeoutError, OSError, ValueError, KeyError, IndexError, TypeError) as exc:
            self.failures += 1
            r = self.fallback_responder.reply(text, intent)
            r.fallback = f"{type(exc).__name__}: {getattr(exc, 'reason', exc)}"
            r.compute_s = time.perf_counter() - t
            return r
        tag, words = parse_tagged(raw)
        if not words:
            r = self.fallback_responder.reply(text, intent)
            r.fallback = "completion had no words"
            return r
        self.history += [{"role": "user", "content": text}, {"role": "assistant", "content": f"[{tag}] {words}"}]
        return Reply(tag, words, intent or detect_intent(text), self.name, time.perf_counter() - t, raw=raw)


def make_responder(backend: str = "embedded", seed: int = 0, endpoint: ChatEndpointConfig | None = None):
    """``embedded`` or ``chat_endpoint`` (which needs ``endpoint``)."""
    embedded = EmbeddedResponder(seed)
    if backend == "embedded":
        return embedded
    if backend == "chat_endpoint":
        return ChatEndpointResponder(endpoint or ChatEndpointConfig(), embedded)
    raise ValueError(f"unknown responder backend {backend!r}; use embedded | chat_endpoint")


# ------------------------------------------------------------------------------------------ style

DEFAULT_STYLES: dict[str, tuple[float, float]] = {
    "chat": (1.0, 1.0),
    "excited": (1.3, 1.2),
    "warm": (0.9, 0.9),
    "angry": (1.25, 1.15),
    "sad": (0.7, 0.8),
    "surprised": (1.2, 1.1),
    "calm": (0.75, 0.85),
    "thinking": (0.8, 0.9),
}


def style_table(tags, amplitudes, tempos) -> dict[str, tuple[float, float]]:
    """``{tag: (amplitude, tempo)}`` from parallel lists (ROS parameters), validated."""
    tags, amplitudes, tempos = list(tags), [float(a) for a in amplitudes], [float(t) for t in tempos]
    if not (len(tags) == len(amplitudes) == len(tempos)) or not tags:
        raise ValueError("style_tags, style_amplitude and style_tempo must be non-empty lists of one length")
    bad = []
    for t, a, v in zip(tags, amplitudes, tempos):
        try:
            GestureStyle(str(t), a, v)  # the generator's ranges (robogesture.dialogue.style)
        except ValueError:
            bad.append(t)
    if bad:
        raise ValueError(f"style values out of range (amplitude 0..3, tempo 0.25..4) for tags {bad}")
    return {str(t).lower(): (a, v) for t, a, v in zip(tags, amplitudes, tempos)}
