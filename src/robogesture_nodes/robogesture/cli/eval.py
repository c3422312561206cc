"""robogesture eval: the evaluation report, and training of the two evaluation models.

    robogesture eval --corpus DIR --out reports/eval.json          # eval.json + eval.md + PNG plots
    robogesture eval --train-fgd-encoder --corpus DIR --out models/fgd_encoder
    robogesture eval --train-classifier --out models/gesture_classifier
    robogesture eval --baseline retrieval --corpus DIR --out reports/ablations/retrieval.json
    robogesture eval --compare A.json B.json ... --out reports/ablations.md

The report uses the trained gesture model in ``--models`` (default models/: aligner/ + generator/),
the FGD encoder in ``--fgd-encoder`` (default models/fgd_encoder) and the motion classifier in
``--classifier`` (default models/gesture_classifier); whatever is missing is reported as
"unavailable: <reason>" (docs/EVAL.md).
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="evaluate the gesture model (FGD, BC, DIV, MSE, Col, semantic, eclipse)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--train-fgd-encoder", action="store_true", help="train the FGD motion autoencoder on --corpus")
    mode.add_argument("--train-classifier", action="store_true", help="train the gesture motion classifier")
    mode.add_argument(
        "--compare",
        nargs="+",
        type=Path,
        default=None,
        metavar="REPORT_JSON",
        help="table of several eval reports -> --out (default reports/ablations.md) + .json beside it",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="report JSON (default reports/eval.json) or, when training, the model folder",
    )
    p.add_argument("--corpus", type=Path, default=None, help="corpus folder (test/val splits; train split to train)")
    p.add_argument("--models", type=Path, default=None, help="folder with the trained aligner/ and generator/")
    p.add_argument("--fgd-encoder", type=Path, default=None, help="FGD encoder folder (default models/fgd_encoder)")
    p.add_argument(
        "--classifier", type=Path, default=None, help="classifier folder (default models/gesture_classifier)"
    )
    p.add_argument("--split", default="test")
    p.add_argument(
        "--baseline",
        choices=("retrieval",),
        default=None,
        help="score a baseline instead of --models: retrieval = motion matching on audio features",
    )
    p.add_argument(
        "--retrieval-corpus",
        type=Path,
        action="append",
        default=None,
        help="corpus whose train split the retrieval index is built from (repeatable; default --corpus)",
    )
    p.add_argument(
        "--retrieval-max-utterances",
        type=int,
        default=2000,
        help="retrieval index: at most this many training utterances (seeded subset)",
    )
    p.add_argument("--max-utterances", type=int, default=None, help="evaluate a random subset (fixed seed)")
    p.add_argument("--eclipse-samples", type=int, default=64, help="validation chunks for the swap/gradient probes")
    p.add_argument("--shuffle-samples", type=int, default=512, help="validation chunks for the audio-shuffle FGD")
    p.add_argument("--no-filter", action="store_true", help="skip the safety filter (col_filtered unavailable)")
    p.add_argument(
        "--fixed-noise",
        action="store_true",
        help="v1's protocol: every utterance replays the same noise (default: a seed per utterance)",
    )
    p.add_argument(
        "--no-oracle", action="store_true", help="skip semantic_hit_rate_oracle (a second pass over the split)"
    )
    p.add_argument(
        "--energy-utterances",
        type=int,
        default=60,
        help="utterances also generated from ground-truth history (energy diagnostics)",
    )
    p.add_argument(
        "--div-condition-utterances",
        type=int,
        default=20,
        help="utterances generated with several seeds (DIV within one condition)",
    )
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2, help="torch threads")
    p.add_argument("--no-progress", action="store_true")
    t = p.add_argument_group("training the evaluation models")
    t.add_argument("--steps", type=int, default=None, help="training steps (encoder 3000, classifier 2000)")
    t.add_argument("--batch-size", type=int, default=64)
    t.add_argument("--lr", type=float, default=1e-3)
    t.add_argument("--max-clips", type=int, default=20000, help="FGD encoder: at most this many training clips")
    t.add_argument("--clip-frames", type=int, default=120, help="FGD encoder clip length (frames)")
    t.add_argument("--per-class", type=int, default=60, help="classifier: training instances per class")
    t.add_argument(
        "--none-windows", type=int, default=None, help="classifier: beat-only windows (default 10 x --per-class)"
    )
    t.add_argument("--library", type=Path, default=None, help="classifier: gesture library (default config/gestures)")
    p.set_defaults(func=run, _parser=p)


def _command(args) -> str:
    """The command line that reproduces this run (options that differ from their defaults)."""
    parts = ["robogesture", "eval"]
    for action in args._parser._actions:
        if not action.option_strings or action.dest in ("help", "func", "_parser"):
            continue
        value = getattr(args, action.dest, action.default)
        if value == action.default:
            continue
        flag = action.option_strings[-1]
        if isinstance(value, list):  # append (flag per item) or nargs="+" (flag, then the items)
            items = [shlex.quote(str(v)) for v in value]
            parts += [x for v in items for x in (flag, v)] if action.nargs is None else [flag, *items]
        else:
            parts += [flag] if value is True else [flag, shlex.quote(str(value))]
    return " ".join(parts)


def run(args) -> int:
    import torch

    torch.set_num_threads(max(1, args.threads))
    try:
        if args.train_fgd_encoder:
            return _train_encoder(args)
        if args.train_classifier:
            return _train_classifier(args)
        if args.compare:
            return _compare(args)
        return _evaluate(args)
    except (FileNotFoundError, ValueError) as exc:
        print(f"robogesture eval: {exc}", file=sys.stderr)
        return 2


def _evaluate(args) -> int:
    from robogesture import paths
    from robogesture.evaluation.harness import EvalConfig, evaluate
    from robogesture.evaluation.report import write_report

    if args.corpus is None:  # the standard corpus' held-out utterances, made and cached when missing
        from robogesture.data.eval_corpus import ensure_eval_corpus

        args.corpus = ensure_eval_corpus(progress=not args.no_progress)
    models = args.models or paths.models_dir()
    cfg = EvalConfig(
        split=args.split,
        max_utterances=args.max_utterances,
        eclipse_samples=args.eclipse_samples,
        shuffle_samples=args.shuffle_samples,
        use_filter=not args.no_filter,
        seed=args.seed,
        num_threads=max(1, args.threads),
        seed_per_utterance=not args.fixed_noise,
        oracle=not args.no_oracle,
        energy_utterances=args.energy_utterances,
        div_condition_utterances=args.div_condition_utterances,
    )
    command = _command(args)
    backend = _baseline(args) if args.baseline else None
    report = evaluate(
        corpus=args.corpus,
        model_dir=None if backend is not None else models,
        fgd_encoder=args.fgd_encoder or paths.models_dir() / "fgd_encoder",
        classifier=args.classifier or paths.models_dir() / "gesture_classifier",
        config=cfg,
        backend=backend,
        progress=not args.no_progress,
        command=command,
    )
    if backend is not None:
        report["meta"]["baseline"] = args.baseline
        report["details"]["retrieval"] = backend.info
    out = args.out or paths.project_root() / "reports" / "eval.json"
    for p in write_report(report, out, [command], plots=not args.no_plots):
        print(f"wrote {p}", file=sys.stderr)
    return 0


def _baseline(args):
    """The baseline backend named by --baseline, built from the training split."""
    from robogesture.evaluation.retrieval import RetrievalBackend

    sources = args.retrieval_corpus or ([args.corpus] if args.corpus is not None else [])
    if not sources:
        raise ValueError("--baseline retrieval needs --corpus DIR (or --retrieval-corpus DIR)")
    if args.retrieval_max_utterances < 1:
        raise ValueError("--retrieval-max-utterances must be positive")
    backend = RetrievalBackend.build(
        sources, max_utterances=args.retrieval_max_utterances, seed=args.seed, progress=not args.no_progress
    )
    i = backend.info
    print(f"retrieval index: {i['chunks']} chunks of {i['utterances']} utterances in {i['build_s']} s", file=sys.stderr)
    return backend


def _compare(args) -> int:
    from robogesture import paths
    from robogesture.evaluation.compare import write_comparison

    out = args.out or paths.project_root() / "reports" / "ablations.md"
    for p in write_comparison(args.compare, out):
        print(f"wrote {p}", file=sys.stderr)
    return 0


def _train_encoder(args) -> int:
    from robogesture.data.corpus import Corpus
    from robogesture.evaluation.motion_encoder import (
        MotionEncoderConfig,
        corpus_clips,
        save_motion_encoder,
        train_autoencoder,
    )
    from robogesture.evaluation.training import FitConfig
    from robogesture.models.card import write_model_card

    if args.corpus is None or args.out is None:
        raise ValueError("--train-fgd-encoder needs --corpus DIR and --out DIR")
    corpus = Corpus(args.corpus)
    cfg = MotionEncoderConfig(clip_frames=args.clip_frames, fps=corpus.fps, num_joints=len(corpus.meta["joint_names"]))
    train = corpus_clips(corpus, "train", cfg.clip_frames, stride=15, max_clips=args.max_clips, seed=args.seed)
    try:
        val = corpus_clips(corpus, "val", cfg.clip_frames, stride=cfg.clip_frames, max_clips=2000, seed=args.seed)
    except ValueError:
        val = None
    fc = FitConfig(steps=args.steps or 3000, batch_size=args.batch_size, lr=args.lr, seed=args.seed)
    print(f"training the FGD encoder on {len(train)} clips of {cfg.clip_frames} frames", file=sys.stderr)
    run = train_autoencoder(train, cfg, fc, val_windows=val, progress=not args.no_progress)
    meta = {
        "command": _command(args),
        "corpus": str(args.corpus),
        "corpus_command": corpus.meta.get("command"),
        "train_clips": int(len(train)),
        "val_clips": int(0 if val is None else len(val)),
        "fit": vars(fc),
        "log": run.log.as_dict(),
    }
    save_motion_encoder(args.out, run.model, meta)
    write_model_card(
        args.out,
        "FGD motion encoder",
        [
            (
                "What it is",
                "The feature extractor of the FGD metric: a temporal convolutional autoencoder over "
                f"{cfg.clip_frames}-frame clips x {cfg.num_joints} joints (radians, normalized per joint); the "
                f"{cfg.latent_dim}-d pooled latent is the FGD feature. Code: robogesture/evaluation/motion_encoder.py.",
            ),
            (
                "Training data",
                f"{len(train)} clips (stride 15 frames) from the train split of {args.corpus} "
                f"(corpus made by: `{corpus.meta.get('command')}`); validation: {meta['val_clips']} val-split clips.",
            ),
            ("Reproduce", f"`{meta['command']}`"),
            (
                "Result",
                f"{run.log.steps} steps in {run.log.wall_s:.0f} s; loss {run.log.as_dict()['loss_first']:.4f} -> "
                f"{run.log.as_dict()['loss_last']:.4f}; validation: {run.log.val[-1] if run.log.val else 'none'}",
            ),
            ("Use", "Frozen. FGD values are only comparable between runs that use this same encoder."),
        ],
    )
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _train_classifier(args) -> int:
    import numpy as np

    from robogesture.evaluation.motion_classifier import (
        ClassifierConfig,
        library_training_set,
        save_classifier,
        train_classifier,
    )
    from robogesture.evaluation.training import FitConfig
    from robogesture.gestures.generator import GestureGenerator
    from robogesture.gestures.library import load_library
    from robogesture.models.card import write_model_card
    from robogesture.paths import out_dir

    if args.out is None:
        raise ValueError("--train-classifier needs --out DIR")
    lib = load_library(args.library)
    gen = GestureGenerator(lib, samples_per_variant=6, cache_dir=out_dir() / "cache")
    none = 10 * args.per_class if args.none_windows is None else args.none_windows
    X, y, summary = library_training_set(
        gen, num_per_class=args.per_class, none_windows=none, seed=args.seed, progress=not args.no_progress
    )
    n_val = max(4, args.per_class // 5)
    Xv, yv, _ = library_training_set(
        gen, num_per_class=n_val, none_windows=10 * n_val, seed=args.seed + 1, progress=not args.no_progress
    )
    meta_lib = lib.meta()
    cfg = ClassifierConfig(
        num_outputs=len(lib) + 1,
        window_frames=X.shape[1],
        fps=gen.fps,
        names=list(meta_lib["names"]),
        family_ids=list(meta_lib["family_ids"]),
    )
    fc = FitConfig(steps=args.steps or 2000, batch_size=args.batch_size, lr=args.lr, seed=args.seed)
    print(f"training the motion classifier on {len(X)} windows, {cfg.num_outputs} outputs", file=sys.stderr)
    run = train_classifier(X, y, cfg, fc, val=(Xv, yv), progress=not args.no_progress)
    acc = float(np.mean(run.model.predict_proba(Xv).argmax(axis=1) == yv))
    meta = {
        "command": _command(args),
        "library_digest": lib.digest,
        "data": summary,
        "fit": vars(fc),
        "log": run.log.as_dict(),
        "val_accuracy": acc,
    }
    save_classifier(args.out, run.model, meta)
    write_model_card(
        args.out,
        "Gesture motion classifier",
        [
            (
                "What it is",
                "The judge of the semantic gesture hit rate: motion window "
                f"({cfg.window_frames} frames x {cfg.num_joints} joints) -> "
                f"one of {cfg.num_outputs - 1} gesture classes "
                "or none. Temporal conv + BiGRU. Code: robogesture/evaluation/motion_classifier.py. "
                "It never sees audio.",
            ),
            (
                "Training data",
                f"{summary['windows']} windows: {args.per_class} instances per class of the gesture "
                f"library (digest {lib.digest}) blended onto procedural beat motion, plus {summary['none_windows']} "
                f"beat-only 'none' windows; skipped classes: {summary['skipped'] or 'none'}.",
            ),
            ("Reproduce", f"`{meta['command']}`"),
            (
                "Result",
                f"{run.log.steps} steps in {run.log.wall_s:.0f} s; held-out accuracy (fresh instances, other "
                f"seed) {acc:.3f}.",
            ),
        ],
    )
    print(f"wrote {args.out} (held-out accuracy {acc:.3f})", file=sys.stderr)
    return 0
