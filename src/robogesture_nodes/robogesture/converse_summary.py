"""Turns, gesture hits, latency and video of a conversation run, from its rosbag2 (`graph.sh converse`).

ROS-free, like :mod:`robogesture.demo_summary` (whose figures it reuses). ``summary.json``:

- ``turns``: one per user utterance the listener published (ok or unintelligible), in order:
  ``user_text``, ``reply_text``, ``reply_tag``, ``triggers`` (a list of {``class``, ``t``}: the
  gesture library's trigger phrases in the reply's spoken words, ``t`` the keyword's audio time),
  ``gesture_hits`` (the trigger classes that the project's motion classifier recognises in the
  commanded motion within the eval harness's hit window of their keyword, with the same rules:
  :func:`robogesture.evaluation.semantic_metrics.keyword_hits`), ``t_user_end`` (end of the user's
  speech), ``t_first_reply_audio`` (the reply's first audio as played: its audio time + the playout
  delay), ``t_first_motion`` (the commanded time of the reply's first /robot/joint_cmd frame),
  ``playout_delay_s`` (the reply's: its own for known audio released ahead of real time) and
  ``word_sync_max_s`` (:func:`word_sync`: the largest offset between a word as heard and the motion
  frame commanded nearest to it);
- ``latency_s`` {``median``, ``max``} over the turns of ``t_first_motion - t_user_end``;
  ``word_sync_max_s``: the largest of the turns';
- ``joint_cmd_rate_hz``, ``limit_violations``, ``collision_frames``, ``late_chunks``: as the demo's.

Times are seconds on the ROS clock. ``converse.mp4`` is the measured robot (/joint_states) from the
start of the user's recording, with the recording and then the robot's spoken reply (its
/audio/chunk audio, played the playout delay after its stamps, as the tokenizer plays it) on the
sound track.

CLI::

    python -m robogesture.converse_summary --bag DIR/bag --out DIR [--listen FILE.wav] [--video]
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robogesture.demo_summary import _float, _last, commanded_frames, read_bag, render_frames, summarize
from robogesture.node_params import MpcFilterParams

DIALOGUE = ("/dialogue/utterance", "/dialogue/reply", "/dialogue/speech")
MOTION_TAIL_S = 1.0  # frames of a reply: its audio span (+ the playout delay) and this much after
DEFAULT_PLAYOUT_S = MpcFilterParams().playout_delay  # when the bag has no mpc_filter report


@dataclass
class ConverseBag:
    """The dialogue side of a converse bag (JSON payloads in order) and the robot's audio."""

    utterances: list[dict] = field(default_factory=list)
    replies: list[dict] = field(default_factory=list)
    speech: list[dict] = field(default_factory=list)
    delays: list[tuple[float, float]] = field(default_factory=list)  # (delay, effective_from)
    # /audio/chunk: (stamp, sample rate, samples, utterance id)
    audio: list[tuple[float, int, np.ndarray, str]] = field(default_factory=list)


def read_converse(bag: str | Path) -> ConverseBag:
    from rosbags.highlevel import AnyReader

    out = ConverseBag()
    with AnyReader([Path(bag)]) as reader:
        want = {*DIALOGUE, "/pipeline/playout_delay", "/audio/chunk"}
        conns = [c for c in reader.connections if c.topic in want]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic in DIALOGUE:
                try:
                    payload = json.loads(msg.data)
                except json.JSONDecodeError:
                    continue
                if isinstance(payload, dict):
                    {
                        "/dialogue/utterance": out.utterances,
                        "/dialogue/reply": out.replies,
                        "/dialogue/speech": out.speech,
                    }[conn.topic].append(payload)
            elif conn.topic == "/pipeline/playout_delay":
                d = list(msg.data)
                if len(d) >= 2:
                    out.delays.append((float(d[0]), float(d[1])))
            else:
                t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                out.audio.append((t, int(msg.sample_rate), np.asarray(msg.samples, np.float32), str(msg.utterance_id)))
    return out


def delay_for(conv: ConverseBag, start: float, default: float, utterance_id: str = "") -> float:
    """The playout delay of an utterance starting at audio time ``start`` (mpc_filter's rule: the
    one its id carries, else the adaptive delay in effect then)."""
    from robogesture.playout import PlayoutDelays

    delays = PlayoutDelays(default)
    for d, t in conv.delays:
        delays.set(d, t)
    return delays.for_utterance(start, utterance_id)


def word_sync(words: list, delay: float, stamps: np.ndarray) -> float | None:
    """The largest offset (s) over a reply's words between a word's start as heard (its audio time
    + the reply's playout delay, as the tokenizer plays it) and the /robot/joint_cmd frame commanded
    nearest to it; None when there are no words or no frames. Within half a frame means a motion
    frame exists for every word at its time."""
    if not len(stamps) or not words:
        return None
    heard = np.asarray([float(w[1]) for w in words]) + delay
    i = np.clip(np.searchsorted(stamps, heard), 1, len(stamps) - 1)
    near = np.where(np.abs(stamps[i - 1] - heard) <= np.abs(stamps[i] - heard), stamps[i - 1], stamps[i])
    return float(np.max(np.abs(near - heard)))


def _classifier(directory: str | Path | None):
    from robogesture import paths
    from robogesture.evaluation.motion_classifier import load_classifier

    return load_classifier(directory or paths.models_dir() / "gesture_classifier")


def turns(conv: ConverseBag, data, classifier=None, default_delay: float = 1.5) -> list[dict]:
    """One entry per user utterance (module docstring)."""
    from robogesture.dialogue.text_semantics import TextSemantics
    from robogesture.evaluation.semantic_metrics import KeywordTag, keyword_hits
    from robogesture.gestures.library import load_library
    from robogesture.robot import RobotConfig

    cfg, lib = RobotConfig.load(), load_library()
    ids = {c.name: c.id for c in lib}
    stamps = np.asarray(data.cmd_stamp)
    Q = commanded_frames(data, list(cfg.ros_joint_names)) if len(stamps) else np.zeros((0, cfg.dim))
    out = []
    for u in conv.utterances:
        reply = next((r for r in conv.replies if r.get("utterance_id") == u.get("utterance_id")), None)
        rid = reply.get("reply_id") if reply else None
        events = [e for e in conv.speech if rid is not None and e.get("reply_id") == rid]
        sentences = [e for e in events if e.get("event") in ("start", "sentence")]
        end = next((e for e in events if e.get("event") == "end"), None)
        turn = {
            "user_text": u.get("text", ""),
            "reply_text": reply.get("text", "") if reply else "",
            "reply_tag": reply.get("tag", "") if reply else "",
            "triggers": [],
            "gesture_hits": [],
            "t_user_end": u.get("t_speech_end"),
            "t_first_reply_audio": None,
            "t_first_motion": None,
            "playout_delay_s": None,
            "word_sync_max_s": None,
        }
        if sentences:
            t_audio = float(sentences[0]["t_audio_start"])
            delay = delay_for(conv, t_audio, default_delay, str(sentences[0].get("audio_utterance_id") or ""))
            turn["t_first_reply_audio"] = t_audio + delay
            turn["playout_delay_s"] = delay
            words = [w for e in sentences for w in e.get("words") or [] if isinstance(w, list) and len(w) == 3]
            turn["word_sync_max_s"] = word_sync(words, delay, stamps)
            t_end = (
                float(end["t_audio_end"]) if end and end.get("t_audio_end") else float(sentences[-1]["t_audio_start"])
            )
            ts = TextSemantics(lib, ids, cfg.fps, cfg.chunk)
            gestures = []
            for e in sentences:
                try:
                    gestures += ts.add_sentence(str(rid), [tuple(w) for w in e.get("words") or []])
                except (ValueError, TypeError):
                    continue
            turn["triggers"] = [{"class": g.classes[0], "t": g.keyword_start} for g in gestures]
            sel = (stamps >= t_audio + delay - 0.5 / cfg.fps) & (stamps <= t_end + delay + MOTION_TAIL_S)
            if sel.any():
                turn["t_first_motion"] = float(stamps[sel][0])
                motion = Q[sel]
                if classifier is not None and gestures and np.all(np.isfinite(motion)):
                    clip_t0 = float(stamps[sel][0]) - delay  # the clip's first frame, on the audio timeline
                    times, probs = classifier.predict_windows(motion, stride=5)
                    tags = [KeywordTag(ids[g.classes[0]], g.keyword_start - clip_t0) for g in gestures]
                    hits = keyword_hits(tags, times, probs.argmax(axis=1), lib.family_ids())
                    turn["gesture_hits"] = [g.classes[0] for g, h in zip(gestures, hits) if h]
        out.append(turn)
    return out


def summarize_converse(bag: str | Path, classifier_dir: str | Path | None = None) -> tuple[dict, object, ConverseBag]:
    data = read_bag(bag)
    conv = read_converse(bag)
    demo = summarize(data)
    default = _float(_last(data, "mpc_filter", "playout_delay_initial_s")) or DEFAULT_PLAYOUT_S
    t = turns(conv, data, _classifier(classifier_dir), default)
    lat = [x["t_first_motion"] - x["t_user_end"] for x in t if x["t_first_motion"] is not None and x["t_user_end"]]
    summary = {
        "turns": t,
        "latency_s": {"median": float(np.median(lat)) if lat else None, "max": float(np.max(lat)) if lat else None},
        "word_sync_max_s": max((x["word_sync_max_s"] for x in t if x["word_sync_max_s"] is not None), default=None),
        **{k: demo[k] for k in ("joint_cmd_rate_hz", "limit_violations", "collision_frames", "late_chunks")},
    }
    return summary, data, conv


def sound_track(
    conv: ConverseBag, data, t0: float, seconds: float, listen: tuple[np.ndarray, int] | None, sr: int = 16000
) -> np.ndarray:
    """The user's recording from ``t0`` (the listener's first sample) and the robot's audio chunks at
    their stamps + the playout delay, mixed at ``sr``."""
    from robogesture.audio.resample import resample

    track = np.zeros(int(seconds * sr) + 1, np.float32)

    def put(x: np.ndarray, at: float) -> None:
        i = int(round((at - t0) * sr))
        if i >= track.size or i + x.size <= 0:
            return
        a, b = max(i, 0), min(i + x.size, track.size)
        track[a:b] += x[a - i : b - i]

    if listen is not None:
        x, rate = listen
        put(resample(np.asarray(x, np.float32), rate, sr).astype(np.float32), t0)
    default = _float(_last(data, "mpc_filter", "playout_delay_initial_s")) or DEFAULT_PLAYOUT_S
    delays: dict[str, float] = {}  # the delay is an utterance's: from its first chunk's stamp (and its id)
    for stamp, rate, x, uid in conv.audio:
        if uid not in delays:
            delays[uid] = delay_for(conv, stamp, default, uid)
        if x.size:
            y = resample(x, rate, sr).astype(np.float32) if rate != sr else x
            put(y, stamp + delays[uid])
    peak = float(np.abs(track).max()) if track.size else 0.0
    return track / peak * 0.9 if peak > 1.0 else track


def render_converse(conv: ConverseBag, data, out: str | Path, listen: tuple[np.ndarray, int] | None) -> Path:
    t0 = _float(_last(data, "listener", "file_t0")) or (data.js_stamp[0] if data.js_stamp else 0.0)
    t_end = (data.cmd_stamp[-1] if data.cmd_stamp else t0) + 1.0
    frames, fps = render_frames(data, t0, t_end)
    audio = sound_track(conv, data, t0, len(frames) / fps, listen)
    from robogesture.sim.render import Renderer

    return Renderer(640, 480).render_trajectory(frames, fps, out, audio=(audio, 16000), progress=sys.stderr.isatty())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m robogesture.converse_summary", description=__doc__.split("\n")[0])
    ap.add_argument("--bag", required=True, type=Path)
    ap.add_argument("--out", required=True, type=Path, help="output directory")
    ap.add_argument("--listen", type=Path, help="the user's recording (for the video's sound track)")
    ap.add_argument("--video", action="store_true", help="render OUT/converse.mp4 from /joint_states")
    ap.add_argument("--classifier", type=Path, help="motion classifier (default models/gesture_classifier)")
    args = ap.parse_args(argv)
    if not args.bag.is_dir():
        print(f"converse_summary: no bag at {args.bag}", file=sys.stderr)
        return 2
    summary, data, conv = summarize_converse(args.bag, args.classifier)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if args.video:
        listen = None
        if args.listen:
            import soundfile as sf

            x, sr = sf.read(args.listen, dtype="float32", always_2d=True)
            listen = (x.mean(axis=1), int(sr))
        render_converse(conv, data, args.out / "converse.mp4", listen)
    print(json.dumps({k: v for k, v in summary.items() if k != "turns"} | {"turns": len(summary["turns"])}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
