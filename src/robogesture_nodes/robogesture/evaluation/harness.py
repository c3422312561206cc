"""The evaluation harness: ``evaluate(...)`` assembles the report of ``robogesture eval``.

The JSON has the metric keys of the project's evaluation issue at the top level, exactly::

    fgd, bc, bc_gt, div, mse, col_raw, col_filtered,
    semantic {top1, top5, f1, top1_equiv, top5_equiv, classes},
    semantic_hit_rate, semantic_hit_rate_oracle,
    eclipse {audio_swap_mse, history_swap_mse, ratio, normal_fgd, shuffle_fgd, grad_hist, grad_audio}

plus ``details`` (counts, secondary figures such as EMAGE's BC and the ground truth's own DIV, the
generator diagnostics ``energy`` / ``energy_ratio`` / ``div_within``, the protocol parameters) and
``meta`` (inputs, command, time). A figure that cannot be computed -- no
trained generator yet, no FGD encoder, no corpus -- is the string ``"unavailable: <reason>"``,
never a made-up number, NaN or Inf.

Protocol (docs/EVAL.md): every utterance of the test split is generated chunk by chunk by the
streaming stages from the rest pose, then passed through the MPC safety filter; FGD, BC, DIV, MSE
and the hit rate are measured on the filtered motion (what the robot executes), Col before and
after the filter. The eclipse probes use validation chunks with a full ground-truth history.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from robogesture.evaluation import eclipse as ecl
from robogesture.evaluation import motion_metrics as mm
from robogesture.evaluation import semantic_metrics as sm
from robogesture.models.joints import LIMIT_TOLERANCE

log = logging.getLogger(__name__)

METRIC_KEYS = (
    "fgd",
    "bc",
    "bc_gt",
    "div",
    "mse",
    "col_raw",
    "col_filtered",
    "semantic",
    "semantic_hit_rate",
    "semantic_hit_rate_oracle",
    "eclipse",
)
SEMANTIC_KEYS = ("top1", "top5", "f1", "top1_equiv", "top5_equiv", "classes")
ECLIPSE_KEYS = ("audio_swap_mse", "history_swap_mse", "ratio", "normal_fgd", "shuffle_fgd", "grad_hist", "grad_audio")
PREFIX = "unavailable: "


def unavailable(reason: str) -> str:
    return PREFIX + reason


def is_unavailable(value: Any) -> bool:
    return isinstance(value, str) and value.startswith(PREFIX)


def _num(x: Any, reason: str) -> float | str:
    """A finite float, or the unavailable string (NaN / Inf / None never reach the JSON)."""
    if x is None:
        return unavailable(reason)
    x = float(x)
    return x if math.isfinite(x) else unavailable(reason)


def _clean(obj: Any, reason: str = "not a finite number") -> Any:
    """Recursively replace NaN / Inf floats in nested dicts and lists."""
    if isinstance(obj, dict):
        return {k: _clean(v, reason) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v, reason) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(float(obj)) else unavailable(reason)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


@dataclass
class EvalConfig:
    split: str = "test"
    eclipse_split: str = "val"
    max_utterances: int | None = None  # None: the whole split
    fgd_stride: int = 30  # frames between FGD clip starts (overlapping 4 s clips)
    div_samples: int = 500  # clips sampled for DIV (fixed seed)
    eclipse_samples: int = 64  # validation chunks for the swap and gradient probes (paper: 50)
    shuffle_samples: int = 512  # validation chunks for the audio-shuffle FGD (needs more than the feature dims)
    grad_batch_size: int = 16
    hit_stride: int = 5  # frames between motion classifier windows
    use_filter: bool = True
    seed: int = 0
    num_threads: int = 2  # torch threads of the model stages
    # noise: each utterance its own (a hash of its id and ``seed``); False = v1's protocol, in which
    # every utterance replayed the same noise sequence (kept to compare old figures)
    seed_per_utterance: bool = True
    oracle: bool = True  # semantic_hit_rate_oracle: the test split again, conditioned on the true classes
    energy_utterances: int = 60  # test utterances also generated chunk by chunk from ground-truth history
    div_condition_utterances: int = 20  # DIV within one condition: utterances ...
    div_condition_seeds: int = 5  # ... each generated with this many seeds

    def __post_init__(self) -> None:
        for name in (
            "fgd_stride",
            "div_samples",
            "eclipse_samples",
            "shuffle_samples",
            "grad_batch_size",
            "hit_stride",
            "num_threads",
            "energy_utterances",
            "div_condition_utterances",
        ):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"EvalConfig.{name} must be positive")
        if self.max_utterances is not None and self.max_utterances < 1:
            raise ValueError("EvalConfig.max_utterances must be positive")
        if int(self.div_condition_seeds) < 2:
            raise ValueError("EvalConfig.div_condition_seeds must be at least 2")

    def utterance_seed(self, utterance_id: str) -> int:
        """The noise seed of one test utterance (0 with seed_per_utterance off: v1's fixed stream)."""
        from robogesture.models.inference import utterance_seed_of

        return utterance_seed_of(f"{utterance_id}#{self.seed}") if self.seed_per_utterance else 0


@dataclass
class _Utt:
    entry: dict
    audio: np.ndarray
    gt: np.ndarray
    labels: np.ndarray
    onsets: np.ndarray
    raw: np.ndarray | None = None
    filtered: np.ndarray | None = None
    probs: np.ndarray | None = None
    codes: np.ndarray | None = None


def _load(what: str, loader: Callable[[Path], Any], path: str | Path | None, notes: dict) -> Any:
    if path is None:
        notes[what] = "not given"
        return None
    try:
        obj = loader(Path(path))
        notes[what] = str(path)
        return obj
    except (FileNotFoundError, ValueError, KeyError, OSError, RuntimeError) as exc:
        notes[what] = unavailable(f"{path}: {exc}")
        return None


def _made_by(path: str | Path | None, sub: str = "") -> str | None:
    """The command recorded in a saved model's config.json ``meta`` (None when there is none)."""
    from robogesture.models.checkpoint import read_config

    try:
        meta = read_config(Path(path) / sub).get("meta") or {}
    except (OSError, ValueError, TypeError):
        return None
    cmd = meta.get("command")
    return str(cmd) if cmd else None


def _why(inputs: dict, key: str) -> str:
    v = str(inputs.get(key, "not given"))
    return v[len(PREFIX) :] if v.startswith(PREFIX) else v


def _skeleton(reason: str) -> dict:
    out: dict[str, Any] = {k: unavailable(reason) for k in METRIC_KEYS}
    out["semantic"] = {k: unavailable(reason) for k in SEMANTIC_KEYS}
    out["eclipse"] = {k: unavailable(reason) for k in ECLIPSE_KEYS}
    return out


def evaluate(
    corpus: str | Path | None = None,
    model_dir: str | Path | None = None,
    fgd_encoder: str | Path | None = None,
    classifier: str | Path | None = None,
    config: EvalConfig | None = None,
    backend: Any = None,
    progress: bool = True,
    command: str | None = None,
) -> dict:
    """Run the evaluation and return the report dict (see the module docstring).

    ``corpus``: a corpus folder with ``test`` (and ``val``) utterances; ``model_dir``: the folder
    holding the trained ``aligner/`` and ``generator/`` (or pass a ready ``backend``);
    ``fgd_encoder`` / ``classifier``: the shipped evaluation models.
    """
    from tqdm import tqdm

    from robogesture.evaluation.backend import ModelBackend
    from robogesture.evaluation.motion_classifier import load_classifier
    from robogesture.evaluation.motion_encoder import cut_clips, load_motion_encoder

    cfg = config or EvalConfig()
    t_start = time.perf_counter()
    inputs: dict[str, Any] = {}
    out = _skeleton("not computed")
    details: dict[str, Any] = {"protocol": asdict(cfg)}
    report = {
        **out,
        "details": details,
        "meta": {"inputs": inputs, "command": command, "created": time.strftime("%Y-%m-%d %H:%M:%S")},
    }

    def finish() -> dict:
        report["meta"]["wall_s"] = round(time.perf_counter() - t_start, 1)
        return _clean(report)

    from robogesture.data.corpus import Corpus

    corp = _load("corpus", Corpus, corpus, inputs)
    encoder = _load("fgd_encoder", load_motion_encoder, fgd_encoder, inputs)
    clf = _load("classifier", load_classifier, classifier, inputs)
    if backend is None:
        backend = _load("model", lambda p: ModelBackend(p, num_threads=cfg.num_threads), model_dir, inputs)
    else:
        inputs["model"] = type(backend).__name__
    made_by = report["meta"]["made_by"] = {}
    if corp is not None and corp.meta.get("command"):
        made_by["corpus"] = corp.meta["command"]
    for key, path in (("fgd_encoder", fgd_encoder), ("classifier", classifier), ("model", model_dir)):
        for sub in ("",) if key != "model" else ("aligner", "generator"):
            cmd = _made_by(path, sub) if inputs.get(key) == str(path) else None
            if cmd:
                made_by[f"{key}/{sub}" if sub else key] = cmd
    no_model = "no trained gesture model (" + _why(inputs, "model") + ")"
    no_encoder = "no FGD motion encoder (" + _why(inputs, "fgd_encoder") + ")"
    if corp is None:
        report.update(_skeleton("no corpus (" + _why(inputs, "corpus") + ")"))
        return finish()

    # ---------------------------------------------------------------- the test utterances
    from robogesture.audio.onset import onset_times

    entries = corp.split(cfg.split)
    if cfg.max_utterances is not None and len(entries) > cfg.max_utterances:
        pick = np.sort(np.random.default_rng(cfg.seed).choice(len(entries), cfg.max_utterances, replace=False))
        entries = [entries[i] for i in pick]
    if not entries:
        report.update(_skeleton(f"the corpus has no {cfg.split!r} utterances"))
        return finish()
    fps, sr = corp.fps, corp.sample_rate
    utts = []
    for e in tqdm(entries, desc="load + onsets", disable=not progress, leave=False):
        s = corp.load(e["id"])
        utts.append(_Utt(e, s.audio, s.motion.astype(np.float64), s.labels, onset_times(s.audio, sr)))
    details["utterances"] = len(utts)
    details["frames"] = int(sum(len(u.gt) for u in utts))

    bc_gt = mm.BeatConsistency(fps=fps)
    for u in utts:
        bc_gt.add(u.gt, u.onsets)
    out["bc_gt"] = _num(bc_gt.score, "no motion beat and onset in the ground truth")
    details["bc_gt"] = bc_gt.summary()

    meta_classes = corp.meta.get("classes", {})
    names = list(meta_classes.get("names", []))
    family_ids = list(meta_classes.get("family_ids", [])) or None
    gt_clips = cut_clips([u.gt for u in utts], 120 if encoder is None else encoder.cfg.clip_frames)
    details["div_gt"] = _num(
        mm.diversity(gt_clips, num_samples=cfg.div_samples, seed=cfg.seed) if len(gt_clips) >= 2 else None,
        "fewer than 2 clips",
    )

    real_features = None
    if encoder is not None:
        real_clips = cut_clips([u.gt for u in utts], encoder.cfg.clip_frames, cfg.fgd_stride)
        real_features = encoder.features(real_clips)
        details["fgd_clips"] = int(len(real_clips))

    # classifier on the ground truth: how well the judge itself recognises the authored gestures
    if clf is not None and clf.cfg.num_outputs != len(names):
        why = f"classifier has {clf.cfg.num_outputs} outputs, the corpus {len(names)} classes"
        inputs["classifier"] = unavailable(why)
        clf = None
    no_clf = "no motion classifier (" + _why(inputs, "classifier") + ")"
    if clf is not None:
        details["semantic_hit_rate_gt"] = _hit_rates(clf, utts, [u.gt for u in utts], family_ids, names, cfg)

    model_keys = ("fgd", "bc", "div", "mse", "col_raw", "col_filtered", "semantic_hit_rate", "semantic_hit_rate_oracle")

    def without_model(reason: str) -> dict:
        for k in model_keys:
            out[k] = unavailable(reason)
        out["semantic"] = {k: unavailable(reason) for k in SEMANTIC_KEYS}
        out["eclipse"] = {k: unavailable(reason) for k in ECLIPSE_KEYS}
        if clf is None:
            out["semantic_hit_rate"] = unavailable(f"{reason}; {no_clf}")
        report.update(out)
        return finish()

    if backend is None:
        return without_model(no_model)
    if backend.num_joints != gt_clips.shape[2]:
        return without_model(f"the generator produces {backend.num_joints} joints, the corpus has {gt_clips.shape[2]}")

    # ---------------------------------------------------------------- generation + filter
    filt = None
    if cfg.use_filter:
        from robogesture.safety import SafetyFilter

        filt = SafetyFilter()
    try:
        for u in tqdm(utts, desc="generate + filter", disable=not progress, leave=False):
            run = backend.utterance(u.audio, sr, utterance_seed=cfg.utterance_seed(u.entry["id"]))
            n = min(len(run.raw), len(u.gt))
            u.raw = run.raw[:n]
            u.probs = run.probs
            u.codes = run.codes
            u.filtered = filt.filter_trajectory(u.raw)[0] if filt is not None else u.raw
    except (ValueError, RuntimeError) as exc:  # a model that cannot run on this corpus: say why
        return without_model(f"generation failed: {exc}")
    log.info(f"generated {len(utts)} utterances")

    gen = [u.filtered for u in utts]
    if real_features is not None:
        gen_features = encoder.features(cut_clips(gen, encoder.cfg.clip_frames, cfg.fgd_stride))
        out["fgd"] = _num(mm.fgd(real_features, gen_features), "FGD not finite")
    else:
        out["fgd"] = unavailable(no_encoder)
    bc = mm.BeatConsistency(fps=fps)
    for u in utts:
        bc.add(u.filtered, u.onsets)
    out["bc"] = _num(bc.score, "no motion beat and onset in the generated motion")
    details["bc"] = bc.summary()
    gen_clips = cut_clips(gen, 120 if encoder is None else encoder.cfg.clip_frames)
    out["div"] = _num(
        mm.diversity(gen_clips, num_samples=cfg.div_samples, seed=cfg.seed) if len(gen_clips) >= 2 else None,
        "fewer than 2 clips",
    )
    out["mse"] = _num(mm.mse(gen, [u.gt for u in utts]), "no paired frames")
    col_raw, hits_raw, frames = mm.collision_rate([u.raw for u in utts])
    out["col_raw"] = col_raw
    if filt is not None:
        col_f, hits_f, _ = mm.collision_rate(gen)
        out["col_filtered"] = col_f
    else:
        hits_f = None
        out["col_filtered"] = unavailable("run without the safety filter")
    details["col"] = {"frames": frames, "colliding_raw": hits_raw, "colliding_filtered": hits_f}
    # config/robot.yaml limits, as the generator stage counts them (a baseline backend carries its own)
    joints = backend.joints if hasattr(backend, "joints") else backend.generator.joints
    # one pass over the raw motion: how far each value lies outside its limits (0 inside)
    over = np.concatenate([joints.overshoot(u.raw) for u in utts]) if utts else np.zeros((0, len(joints.names)))
    details["limit_violations"] = {
        "raw": int((over > 0).sum()),
        "raw_beyond_tolerance": int((over > LIMIT_TOLERANCE).sum()),
        "tolerance_rad": LIMIT_TOLERANCE,
        "filtered": int(sum(joints.limit_violations(u.filtered, tol=1e-6) for u in utts)) if filt else None,
        "frames": len(over),
        "joints": int(backend.num_joints),
    }
    if over.size:  # where the raw motion leaves the limits, and by how much: what to fix first
        beyond = (over > LIMIT_TOLERANCE).sum(axis=0)
        details["limit_violations"]["raw_beyond_tolerance_by_joint"] = {
            n: int(c) for n, c in sorted(zip(joints.names, beyond), key=lambda x: -x[1]) if c
        }
        details["limit_violations"]["raw_max_overshoot_rad"] = float(over.max())

    # semantic head: per-chunk probabilities against the corpus chunk labels
    probs, labels = [], []
    no_head = any(u.probs is None for u in utts)  # a backend without a semantic head (retrieval baseline)
    for u in [] if no_head else utts:
        cl = list(u.entry.get("chunk_labels", []))
        k = min(len(cl), len(u.probs))
        probs.extend(u.probs[:k])
        labels.extend(cl[:k])
    if probs and np.asarray(probs).shape[1] == len(names):
        s = sm.semantic_scores(np.asarray(probs), np.asarray(labels), family_ids, names)
        out["semantic"] = {k: s[k] for k in SEMANTIC_KEYS}
        details["semantic"] = {"chunks": s["samples"], "k": s["k"]}
    elif no_head:
        why = str(getattr(backend, "semantic_unavailable", "the backend has no semantic head"))
        out["semantic"] = {k: unavailable(why) for k in SEMANTIC_KEYS}
    else:
        out["semantic"] = {
            k: unavailable("the semantic head's classes do not match the corpus classes") for k in SEMANTIC_KEYS
        }

    if clf is not None:
        hits = _hit_rates(clf, utts, gen, family_ids, names, cfg)
        details["semantic_hit_rate"] = hits
        out["semantic_hit_rate"] = _num(hits["rate"], "no tagged keyword in the test utterances")
    else:
        out["semantic_hit_rate"] = unavailable(no_clf)

    # ---------------------------------------------------------------- generator diagnostics
    try:
        out["semantic_hit_rate_oracle"] = _oracle_hit_rate(
            clf, utts, backend, filt, family_ids, names, cfg, details, progress, no_clf
        )
        _energy_diagnostics(utts, backend, cfg, fps, details, progress)
        _div_within(utts, backend, sr, cfg, encoder, details, progress)
    except (ValueError, RuntimeError) as exc:
        details.setdefault("diagnostics_error", str(exc))
    if is_unavailable(out.get("semantic_hit_rate_oracle")) and out["semantic_hit_rate_oracle"].endswith("not computed"):
        out["semantic_hit_rate_oracle"] = unavailable("diagnostics failed: " + str(details.get("diagnostics_error")))

    # ---------------------------------------------------------------- modality eclipse
    try:
        out["eclipse"] = _eclipse(corp, backend, encoder, cfg, details, progress, no_encoder)
    except (ValueError, RuntimeError) as exc:
        out["eclipse"] = {k: unavailable(f"eclipse probes failed: {exc}") for k in ECLIPSE_KEYS}
    report.update(out)
    return finish()


def _tags(entry: dict) -> list[sm.KeywordTag]:
    return [sm.KeywordTag(int(iv["class_id"]), float(iv["keyword_start"])) for iv in entry.get("semantic", [])]


def _hit_rates(clf, utts: list[_Utt], motions: list[np.ndarray], family_ids, names, cfg: EvalConfig) -> dict:
    """Hit rate of ``motions`` against their own utterance's tags, and the chance level: the same tags
    scored against the motion of another utterance (a seeded derangement)."""
    preds = [clf.predict_windows(m, stride=cfg.hit_stride) for m in motions]
    own = sm.HitRate(family_ids=family_ids)
    for u, (times, probs) in zip(utts, preds):
        if _tags(u.entry):
            own.add(_tags(u.entry), times, probs.argmax(axis=1))
    out = own.summary(names)
    if len(utts) >= 2:
        other = sm.HitRate(family_ids=family_ids)
        for u, j in zip(utts, ecl.derangement(len(utts), cfg.seed)):
            times, probs = preds[int(j)]
            tags = [t for t in _tags(u.entry) if t.time <= times[-1] + 1.0]  # keywords the other clip covers
            if tags:
                other.add(tags, times, probs.argmax(axis=1))
        out["chance_rate"] = other.rate
    return out


def _oracle_hit_rate(
    clf, utts, backend, filt, family_ids, names, cfg: EvalConfig, details: dict, progress: bool, no_clf: str
) -> float | str:
    """The hit rate of the test split generated with every chunk conditioned on its ground-truth
    class (the corpus' chunk labels) instead of the semantic head's answer: high here and low in
    ``semantic_hit_rate`` = the aligner does not recognise; low in both = the generator cannot perform."""
    from tqdm import tqdm

    if not cfg.oracle:
        return unavailable("switched off (EvalConfig.oracle)")
    if clf is None:
        return unavailable(no_clf)
    if not getattr(backend, "class_conditioned", False):
        return unavailable("the backend has no class conditioning to replace")
    motions = []
    for u in tqdm(utts, desc="oracle classes", disable=not progress, leave=False):
        labels = np.asarray(u.entry.get("chunk_labels", []), dtype=np.int64)
        run = backend.utterance(
            u.audio, 0, utterance_seed=cfg.utterance_seed(u.entry["id"]), classes=labels, codes=u.codes
        )
        raw = run.raw[: len(u.gt)]
        motions.append(filt.filter_trajectory(raw)[0] if filt is not None else raw)
    hits = _hit_rates(clf, utts, motions, family_ids, names, cfg)
    details["semantic_hit_rate_oracle"] = hits
    return _num(hits["rate"], "no tagged keyword in the test utterances")


def _joint_groups(backend) -> tuple[np.ndarray, np.ndarray]:
    """Column masks (arms, hands) of the backend's joint space: hands = the hand flags, arms = the
    other joints but the waist."""
    joints = backend.joints if hasattr(backend, "joints") else backend.generator.joints
    hands = np.asarray(joints.hand, dtype=bool)
    arms = ~hands & ~np.asarray([n.startswith("waist") for n in joints.names])
    return arms, hands


def _chunk_speeds(motion: np.ndarray, fps: float, T: int, cols: np.ndarray) -> np.ndarray:
    """Mean joint speed (rad/s) over ``cols`` of each chunk of ``motion`` (frames, D)."""
    m = np.asarray(motion, dtype=np.float64)
    speed = np.abs(np.diff(m, axis=0, prepend=m[:1]))[:, cols].mean(axis=1) * fps
    k = len(m) // T
    return speed[: k * T].reshape(k, T).mean(axis=1) if k else np.zeros(0)


def _by_index(rows: list[np.ndarray], max_chunks: int) -> list[float | None]:
    out = []
    for k in range(max_chunks):
        vals = [r[k] for r in rows if len(r) > k]
        out.append(round(float(np.mean(vals)), 5) if vals else None)
    return out


def _energy_diagnostics(utts, backend, cfg: EvalConfig, fps: float, details: dict, progress: bool) -> None:
    """Motion energy (mean joint speed, arms and hands apart) per chunk index: generated (own history,
    what the robot does), ground truth, and generated chunk by chunk from the ground-truth history
    (``energy_utterances`` of them); ``energy_ratio`` = generated / ground-truth mean arm speed."""
    from tqdm import tqdm

    T, H = backend.chunk_frames, backend.history_frames
    arms, hands = _joint_groups(backend)
    max_chunks = max(len(u.gt) // T for u in utts)
    energy: dict[str, Any] = {"chunk_index": list(range(max_chunks))}
    speeds = {
        (name, which): [_chunk_speeds(u.filtered if which == "generated" else u.gt, fps, T, cols) for u in utts]
        for name, cols in (("arms", arms), ("hands", hands))
        for which in ("generated", "gt")
    }
    for (name, which), rows in speeds.items():
        energy[f"{name}_{which}"] = _by_index(rows, max_chunks)
    gen_arm = float(np.mean(np.concatenate(speeds["arms", "generated"])))
    gt_arm = float(np.mean(np.concatenate(speeds["arms", "gt"])))
    details["energy_ratio"] = _num(gen_arm / gt_arm if gt_arm > 0 else None, "the ground truth does not move")
    energy["arms_mean"] = {"generated": round(gen_arm, 5), "gt": round(gt_arm, 5)}
    # the same utterances, each chunk generated from the ground truth's past motion (teacher forced)
    sub = utts[: cfg.energy_utterances]
    rows_arms, rows_hands, gt_arms = [], [], []
    for i, u in enumerate(tqdm(sub, desc="energy from true history", disable=not progress, leave=False)):
        feats = backend.features(u.codes)
        K = min(len(feats), len(u.gt) // T)
        if K == 0:
            continue
        pad = np.repeat(u.gt[:1], H, axis=0)
        gt_padded = np.vstack([pad, u.gt])  # frames before the utterance: its first pose held
        hist = np.stack([gt_padded[k * T : k * T + H] for k in range(K)])
        seed = cfg.utterance_seed(u.entry["id"])
        seeds = None if not seed else [seed + k for k in range(K)]
        chunks = backend.generate_chunks(hist, feats[:K], seeds=seeds)
        tf = np.vstack([np.vstack([h[-1:], c]) for h, c in zip(hist, chunks)])  # speed from the true last frame
        rows_arms.append(_chunk_speeds_with_context(tf, fps, T, arms))
        rows_hands.append(_chunk_speeds_with_context(tf, fps, T, hands))
        gt_arms.append(speeds["arms", "gt"][i][:K])
    energy["arms_gt_history"] = _by_index(rows_arms, max_chunks)
    energy["hands_gt_history"] = _by_index(rows_hands, max_chunks)
    energy["gt_history_utterances"] = len(rows_arms)
    if rows_arms:
        tf_mean, gt_mean = float(np.mean(np.concatenate(rows_arms))), float(np.mean(np.concatenate(gt_arms)))
        energy["arms_mean"]["gt_history"] = round(tf_mean, 5)
        energy["energy_ratio_gt_history"] = round(tf_mean / gt_mean, 4) if gt_mean > 0 else None
    details["energy"] = energy


def _chunk_speeds_with_context(frames: np.ndarray, fps: float, T: int, cols: np.ndarray) -> np.ndarray:
    """Per-chunk mean speed of rows of (1 context frame + T generated frames) stacked."""
    m = np.asarray(frames, dtype=np.float64).reshape(-1, T + 1, frames.shape[1])
    return np.abs(np.diff(m, axis=1))[:, :, cols].mean(axis=(1, 2)) * fps


def _div_within(utts, backend, sr: int, cfg: EvalConfig, encoder, details: dict, progress: bool) -> None:
    """DIV within one condition: the same audio generated with ``div_condition_seeds`` seeds (first
    clip of each of ``div_condition_utterances`` test utterances), beside the DIV across the split."""
    from tqdm import tqdm

    if not cfg.seed_per_utterance:
        details["div_within"] = unavailable("seed_per_utterance is off: every run replays the same noise")
        return
    clip = 120 if encoder is None else encoder.cfg.clip_frames
    values = []
    for u in tqdm(
        utts[: cfg.div_condition_utterances], desc="DIV within a condition", disable=not progress, leave=False
    ):
        runs = []
        for j in range(cfg.div_condition_seeds):
            seed = cfg.utterance_seed(f"{u.entry['id']}/{j}")
            runs.append(backend.utterance(u.audio, sr, utterance_seed=seed, codes=u.codes).raw[:clip])
        n = min(len(r) for r in runs)
        if n >= 2:
            values.append(mm.diversity([r[:n] for r in runs]))
    details["div_within"] = _num(float(np.mean(values)) if values else None, "no utterance to repeat")
    details["div_within_utterances"] = len(values)


def _eclipse(corp, backend, encoder, cfg: EvalConfig, details: dict, progress: bool, no_encoder: str) -> dict:
    from tqdm import tqdm

    from robogesture.evaluation.backend import ChunkSample

    res: dict[str, Any] = {}
    T, H = backend.chunk_frames, backend.history_frames
    clip = encoder.cfg.clip_frames if encoder is not None else H + T
    first = max(int(math.ceil(H / T)), int(math.ceil((clip - T) / T)))  # full history (and FGD context)
    entries = [e for e in corp.split(cfg.eclipse_split) if e["num_frames"] // T > first]
    if not entries:
        return {
            k: unavailable(f"no {cfg.eclipse_split!r} utterance longer than {first + 1} chunks") for k in ECLIPSE_KEYS
        }
    rng = np.random.default_rng(cfg.seed)
    candidates = [(i, k) for i, e in enumerate(entries) for k in range(first, e["num_frames"] // T)]
    wanted = max(cfg.eclipse_samples, cfg.shuffle_samples if encoder is not None else 0)
    pick = rng.choice(len(candidates), size=min(wanted, len(candidates)), replace=False)
    chosen = [candidates[j] for j in pick]  # random order: the first eclipse_samples are a random subset
    cache: dict[int, tuple] = {}
    samples: list[ChunkSample] = []
    for i, k in tqdm(chosen, desc="eclipse samples", disable=not progress, leave=False):
        if i not in cache:
            s = corp.load(entries[i]["id"])
            codes = backend.codes(s.audio, corp.sample_rate)
            cache[i] = (codes, s.motion.astype(np.float64), s.labels, backend.features(codes))
        codes, motion, labels, feats = cache[i]
        if k >= len(feats):
            continue
        samples.append(ChunkSample(codes, motion, labels, k, feats[k]))
    if len(samples) < 2:
        return {k: unavailable("fewer than 2 validation chunks") for k in ECLIPSE_KEYS}
    all_samples = samples
    samples = all_samples[: cfg.eclipse_samples]
    hist = np.stack([s.motion[s.chunk * T - H : s.chunk * T] for s in samples])
    feats = [s.features for s in samples]

    def slot_chunks(h: np.ndarray, f: list, slots: np.ndarray) -> np.ndarray:  # each sample its own noise
        return backend.generate_chunks(h, f, seeds=slots + 1 if cfg.seed_per_utterance else None)

    swap = ecl.swap_sensitivity(slot_chunks, hist, feats, seed=cfg.seed, slots=True)
    res["audio_swap_mse"] = swap.audio_swap_mse
    res["history_swap_mse"] = swap.history_swap_mse
    res["ratio"] = _num(swap.ratio, "the audio swap changes nothing (the output ignores the audio)")
    details["eclipse"] = {"samples": len(samples), "split": cfg.eclipse_split, "noise_floor_mse": swap.noise_floor_mse}

    if encoder is not None:
        # clip = ground-truth context (clip - T frames, ending at the chunk start) + the generated
        # chunk; the real clips carry the ground-truth chunk instead
        context = clip - T
        sh = all_samples[: cfg.shuffle_samples]
        sh_hist = np.stack([s.motion[s.chunk * T - H : s.chunk * T] for s in sh])

        def generate_clips(order: np.ndarray) -> list[np.ndarray]:
            seeds = np.arange(len(sh)) + 1 if cfg.seed_per_utterance else None  # noise by position, not audio
            chunks = backend.generate_chunks(sh_hist, [sh[int(j)].features for j in order], seeds=seeds)
            return [np.vstack([s.motion[s.chunk * T - context : s.chunk * T], c]) for s, c in zip(sh, chunks)]

        if len(sh) > encoder.cfg.latent_dim:
            real = encoder.features(np.stack([s.motion[s.chunk * T - context : s.chunk * T + T] for s in sh]))
            shuf = ecl.audio_shuffle_fgd(generate_clips, len(sh), real, encoder.features, seed=cfg.seed)
            res["normal_fgd"], res["shuffle_fgd"] = shuf.normal_fgd, shuf.shuffle_fgd
            details["eclipse"]["shuffle_fgd_delta"] = shuf.delta
            details["eclipse"]["shuffle_samples"] = len(sh)
        else:
            reason = f"{len(sh)} validation chunks, need more than the {encoder.cfg.latent_dim} FGD feature dims"
            res["normal_fgd"] = res["shuffle_fgd"] = unavailable(reason)
    else:
        res["normal_fgd"] = res["shuffle_fgd"] = unavailable(no_encoder)

    try:
        batches = [samples[i : i + cfg.grad_batch_size] for i in range(0, len(samples), cfg.grad_batch_size)]
        g = ecl.gradient_ratio(lambda b: backend.grad_norms(b, seed=cfg.seed), batches)
        res["grad_hist"] = g.grad_hist
        res["grad_audio"] = _num(g.grad_audio, "the generator has no audio input (Only-DiT)")
        details["eclipse"]["grad_ratio"] = g.ratio
    except (AttributeError, NotImplementedError) as exc:
        res["grad_hist"] = res["grad_audio"] = unavailable(f"the backend has no gradient diagnostic: {exc}")
    return {k: res.get(k, unavailable("not computed")) for k in ECLIPSE_KEYS}
