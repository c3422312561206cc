"""How the listener's speech judgement treats short, clear words and what it rejects (docs/DIALOGUE.md).

    python scripts/diagnostics/asr_judgement.py [--out reports/asr_judgement.json] [--limit N] [--threads N]
                                                [--beam-size N]

Recordings made here, none by the robot's own voice (Piper joe): espeak-ng voices (several
languages' English variants, male and female, rates 140-220 wpm) speaking one to four words, in
four conditions: clean 16 kHz; telephone (8 kHz, 300-3400 Hz band, mu-law); noisy (babble of
three other espeak voices at 10 dB SNR); far (-16 dB, in a room with a 0.4 s reverberation time). Negatives: the
same words played backwards (speech-like, no words: should be unintelligible or no speech), and
noise alone (no speech). Each is recognized with the listener's config (config/listener.yaml) at
its own sample rate, as the listener gets it. Prints the status rates per condition and kind and
writes every result (text, status, the decoder's evidence) as JSON.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "src" / "robogesture_nodes"))

from robogesture.audio import tts
from robogesture.audio.augment import add_reverb, telephone
from robogesture.audio.resample import resample
from robogesture.config_files import ros_parameters
from robogesture.dialogue.asr import AsrConfig, SpeechRecognizer

PHRASES = [
    "hello",
    "yes",
    "no",
    "thanks",
    "stop",
    "goodbye",
    "help me",
    "thank you",
    "good morning",
    "come here",
    "what time is it",
    "where are my keys",
    "can you help me",
    "nice to meet you",
    "how are you",
    "wave to me",
]
VOICES = [
    "en-us",
    "en-gb+f3",
    "en-us+m3",
    "en-029+f2",
    "en-gb-scotland+m5",
    "en-us+f4",
    "en-gb-x-rp+m2",
    "en-us-nyc+f1",
]
SR = 16000


def _norm(text: str) -> list[str]:
    return re.findall(r"[a-z']+", text.lower().replace("-", " "))


def babble(n: int, rng: np.random.Generator) -> np.ndarray:
    out = np.zeros(n, np.float32)
    for k in range(3):
        u = tts.synthesize(
            "the weather was fine and everybody went out to the market on sunday",
            engine="espeak",
            voice=VOICES[(k + 3) % len(VOICES)],
            rate=200,
        )
        b = resample(u.samples, u.sample_rate, SR)
        b = np.tile(b, n // b.size + 2)
        o = int(rng.integers(0, b.size - n))
        out += b[o : o + n]
    return out


def conditions(x: np.ndarray, rng: np.random.Generator) -> dict[str, tuple[np.ndarray, int]]:
    lead = np.zeros(int(0.3 * SR), np.float32)
    x = np.concatenate([lead, x, lead])
    rms = np.sqrt(np.mean(x[np.abs(x) > 0.01] ** 2)) if np.any(np.abs(x) > 0.01) else 0.1
    noisy = x + babble(x.size, rng) * (rms / 10 ** (10 / 20)) / 0.2
    far = 0.15 * add_reverb(x, SR, rng, rt60=0.4) + 0.002 * rng.standard_normal(x.size)
    return {
        "clean": (x, SR),
        "telephone": (telephone(x, SR, rng), 8000),
        "noisy": (noisy.astype(np.float32), SR),
        "far": (far.astype(np.float32), SR),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="reports/asr_judgement.json")
    ap.add_argument("--limit", type=int, default=0, help="phrases x voices to use (0 = all)")
    ap.add_argument("--threads", type=int, default=0, help="ASR threads (0 = listener.yaml's cpu_threads)")
    ap.add_argument("--beam-size", type=int, default=0, help="decoder beam (0 = listener.yaml's beam_size)")
    args = ap.parse_args()
    params, _ = ros_parameters("listener")  # config/listener.yaml
    if args.threads:
        params["cpu_threads"] = args.threads
    if args.beam_size:
        params["beam_size"] = args.beam_size
    keys = set(AsrConfig.__dataclass_fields__)
    rec = SpeechRecognizer(AsrConfig(**{k: v for k, v in params.items() if k in keys}))
    rng = np.random.default_rng(0)
    items = [(p, v) for p in PHRASES for v in VOICES]
    rng.shuffle(items)
    items = items[: args.limit] if args.limit else items
    results = []
    t0 = time.perf_counter()
    for n, (phrase, voice) in enumerate(items):
        u = tts.synthesize(phrase, engine="espeak", voice=voice, rate=int(rng.integers(140, 221)))
        x = resample(u.samples, u.sample_rate, SR).astype(np.float32)
        cases = {f"speech/{c}": a for c, a in conditions(x, rng).items()}
        cases["reversed/clean"] = (
            np.concatenate([np.zeros(4800, np.float32), x[::-1], np.zeros(4800, np.float32)]),
            SR,
        )
        if n % 4 == 0:
            cases["noise/babble"] = (babble(int(1.5 * SR), rng) * 0.3, SR)
        for case, (audio, sr) in cases.items():
            tr = rec.transcribe(audio, sr)
            results.append(
                {
                    "phrase": phrase,
                    "voice": voice,
                    "case": case,
                    "text": tr.text,
                    "status": tr.status,
                    "correct": _norm(tr.text) == _norm(phrase),
                    "avg_logprob": tr.avg_logprob,
                    "no_speech_prob": tr.no_speech_prob,
                    "word_logprobs": tr.word_logprobs,
                    "seconds": tr.seconds,
                    "asr_s": tr.compute_s,
                }
            )
        print(f"\r{n + 1}/{len(items)} ({time.perf_counter() - t0:.0f} s)", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    table = {}
    for r in results:
        t = table.setdefault(r["case"], {"n": 0, "ok": 0, "unintelligible": 0, "no_speech": 0, "ok_and_correct": 0})
        t["n"] += 1
        t[r["status"]] += 1
        t["ok_and_correct"] += int(r["status"] == "ok" and r["correct"])
    print(f"{'case':18s} {'n':>4s} {'ok':>6s} {'unintel.':>8s} {'no sp.':>7s} {'ok+right':>8s}")
    for case, t in sorted(table.items()):
        print(
            f"{case:18s} {t['n']:4d} {t['ok'] / t['n']:6.1%} {t['unintelligible'] / t['n']:8.1%} "
            f"{t['no_speech'] / t['n']:7.1%} {t['ok_and_correct'] / t['n']:8.1%}"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "command": " ".join(sys.argv),
                "config": {k: params[k] for k in sorted(keys & set(params))},
                "rates": table,
                "results": results,
            },
            indent=1,
        )
        + "\n"
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
