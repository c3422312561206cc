"""robogesture render: a pose to PNG/MP4, or a motion (N x 41 .npy) to MP4 with optional audio.

robogesture render --pose rest --out rest.png
robogesture render --pose my_pose.npy --out pose.png --camera hands
robogesture render --motion motion.npy --fps 30 --out clip.mp4 [--audio speech.wav]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def add_parser(sub) -> None:
    p = sub.add_parser("render", help="render a pose or a motion of the G1 + BrainCo model (PNG / MP4)")
    src = p.add_argument_group("what to render (exactly one)")
    src.add_argument("--pose", help="rest | zero | FILE.npy with 41 joint angles (config order)")
    src.add_argument("--motion", type=Path, help="FILE.npy with an (N, 41) joint trajectory")
    src.add_argument(
        "--sample", metavar="DIR/ID", help="a corpus sample (CORPUS_DIR/UTTERANCE_ID), rendered with its audio"
    )
    p.add_argument("--out", type=Path, required=True, help="output .png (pose) or .mp4")
    p.add_argument("--fps", type=float, default=None, help="motion frame rate (default: robot.yaml motion.fps)")
    p.add_argument("--audio", type=Path, default=None, help="WAV/FLAC to mux into the mp4")
    p.add_argument("--camera", default="front34", help="MJCF camera: front34, front, side, hands")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT (default 640x480)")
    p.add_argument(
        "--quality",
        choices=("fast", "pretty"),
        default=None,
        help="fast: no shadows/MSAA (default for mp4); pretty: shadows, MSAA (default for png)",
    )
    p.add_argument("--label", default=None, help="text burned into the top-left corner")
    p.set_defaults(func=run)


def _fail(msg: str) -> int:
    print(f"robogesture render: {msg}", file=sys.stderr)
    return 2


def _load_array(path: Path, what: str) -> np.ndarray:
    try:
        arr = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise ValueError(f"cannot read {what} {path}: {exc}") from exc
    return np.asarray(arr, dtype=np.float64)


def run(args) -> int:
    from robogesture.robot import RobotConfig

    given = [a for a in (args.pose, args.motion, args.sample) if a is not None]
    if len(given) != 1:
        return _fail("give exactly one of --pose, --motion or --sample")
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        return _fail(f"--size must look like 640x480, got {args.size!r}")
    suffix = args.out.suffix.lower()
    if suffix not in (".png", ".mp4"):
        return _fail("--out must end in .png or .mp4")
    cfg = RobotConfig.load()
    sample_audio = None
    try:
        if args.sample is not None:
            from robogesture.data.corpus import load_sample_for_render

            try:
                Q, fps, sample_audio, label = load_sample_for_render(args.sample)
            except (FileNotFoundError, KeyError) as exc:
                return _fail(str(exc).strip("'\""))
            Q = np.asarray(Q, dtype=np.float64)
            args.fps = args.fps or fps
            args.label = args.label or label
        elif args.pose is not None:
            if args.pose == "rest":
                Q = cfg.rest[None].copy()
            elif args.pose == "zero":
                Q = np.zeros((1, cfg.dim))
            else:
                Q = _load_array(Path(args.pose), "pose").reshape(1, -1)
        else:
            Q = _load_array(args.motion, "motion")
            if Q.ndim != 2:
                return _fail(f"--motion must be an (N, {cfg.dim}) array, got shape {Q.shape}")
        if Q.shape[1] != cfg.dim:
            return _fail(f"expected {cfg.dim} joint values per frame, got {Q.shape[1]}")
        if len(Q) == 0:
            return _fail("the motion has no frames")
    except ValueError as exc:
        return _fail(str(exc))
    bad = ~np.all(np.isfinite(Q), axis=1)
    if bad.any():
        print(f"robogesture render: {int(bad.sum())} frame(s) with NaN/Inf shown at the rest pose", file=sys.stderr)
    clipped = cfg.clip(Q)
    if np.any(np.abs(clipped - np.nan_to_num(Q)) > 1e-9):
        print("robogesture render: some joint values were outside the limits and are shown clipped", file=sys.stderr)
    audio = sample_audio
    if args.audio is not None:
        if suffix != ".mp4":
            return _fail("--audio needs an .mp4 output")
        import soundfile as sf

        try:
            samples, sr = sf.read(str(args.audio), dtype="float32", always_2d=False)
        except (OSError, RuntimeError) as exc:
            return _fail(f"cannot read audio {args.audio}: {exc}")
        audio = (samples, sr)

    from robogesture.sim.render import Renderer, RenderError

    quality = args.quality or ("pretty" if suffix == ".png" else "fast")
    try:
        with Renderer(width, height, camera=args.camera, quality=quality, cfg=cfg) as r:
            if suffix == ".png":
                if len(clipped) > 1:
                    print("robogesture render: PNG output shows the first frame only", file=sys.stderr)
                r.save_png(clipped[0], args.out, label=args.label)
            else:
                fps = args.fps or cfg.fps
                if isinstance(args.label, (list, tuple)):  # per-frame labels (a corpus sample)
                    labels = list(args.label)
                else:
                    labels = [args.label] * len(clipped) if args.label else None
                r.render_trajectory(clipped, fps, args.out, audio=audio, labels=labels, progress=len(clipped) > 60)
    except (RenderError, ValueError) as exc:
        return _fail(str(exc))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
