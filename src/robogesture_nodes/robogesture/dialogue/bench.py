"""``robogesture bench --only dialogue``: time to first usable output of the interactive loop's stages.

- ASR: recognition time after the endpoint, for spoken questions (espeak-ng, 1.5-5 s), with the
  full 30 s Whisper window and with the reduced audio context (listener.yaml default 10 s);
  the listener's latency after the end of speech is ``T_idle`` (0.5 s) plus this.
- responder: the embedded backend's reply time.
- TTS: time until the first sentence's audio is ready (``SentenceStreamer``), Piper and espeak-ng,
  for tagged replies of the embedded backend.
"""

from __future__ import annotations

import os
import time

import numpy as np

from robogesture.timing import summarize_ms

QUESTIONS = (
    "Hello robot, can you help me find my keys?",
    "What is the weather like today?",
    "I'm trying to find the small, red book on the top shelf. Do you see it among the others?",
    "Thank you so much, goodbye!",
)


def bench_dialogue(quick: bool = False) -> dict:
    from robogesture.audio import tts
    from robogesture.audio.resample import resample
    from robogesture.dialogue.asr import AsrConfig, SpeechRecognizer
    from robogesture.dialogue.responder import EmbeddedResponder
    from robogesture.dialogue.speech import SentenceStreamer

    reps = 2 if quick else 5
    audio = [resample(tts.synthesize(q, engine="espeak").samples, 22050, 16000).astype(np.float32) for q in QUESTIONS]
    out: dict[str, object] = {
        "load_avg_1m": os.getloadavg()[0],
        "questions_s": [round(len(a) / 16000, 2) for a in audio],
    }
    for name, ctx in (("asr_full_window", 0.0), ("asr_context_10s", 10.0)):
        r = SpeechRecognizer(AsrConfig(audio_context_s=ctx))
        r.transcribe(audio[0])  # warm-up
        times, ok = [], 0
        for _ in range(reps):
            for _q, a in zip(QUESTIONS, audio):
                tr = r.transcribe(a)
                times.append(tr.compute_s * 1e3)
                ok += tr.status == "ok"
        out[name] = {"per_utterance_ms": summarize_ms(times), "load_s": round(r.load_s, 3), "ok": ok, "n": len(times)}
    resp = EmbeddedResponder(0)
    times = []
    for _ in range(200 if not quick else 50):
        t = time.perf_counter()
        resp.reply(QUESTIONS[len(times) % len(QUESTIONS)])
        times.append((time.perf_counter() - t) * 1e3)
    out["responder_embedded"] = {"per_reply_ms": summarize_ms(times)}
    replies = [EmbeddedResponder(s).reply(q).text for s in range(2) for q in QUESTIONS]
    for engine in ("piper", "espeak"):
        tts.synthesize("Hello.", engine=engine)  # warm-up (Piper loads its voice)
        first, total = [], []
        for text in replies[: 4 if quick else len(replies)]:
            t = time.monotonic()
            st = SentenceStreamer(text, engine=engine)
            sentences = list(st)
            st.close()
            first.append((sentences[0].ready_at - t) * 1e3)
            total.append((sentences[-1].ready_at - t) * 1e3)
        out[f"tts_{engine}"] = {"first_sentence_ms": summarize_ms(first), "whole_reply_ms": summarize_ms(total)}
    out["load_avg_1m_end"] = os.getloadavg()[0]
    return out
