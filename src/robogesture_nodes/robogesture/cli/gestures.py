"""robogesture gestures [--list] [--check] [--sheet FILE.png] [--render CLASS --out FILE.mp4]"""

from __future__ import annotations

import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("gestures", help="inspect the robot-space gesture library (list, check, contact sheet, render)")
    p.add_argument("--list", action="store_true", help="print the classes by category with their families")
    p.add_argument(
        "--check", action="store_true", help="solve and validate every class variant (IK, limits, collisions)"
    )
    p.add_argument("--sheet", type=Path, default=None, help="write a contact sheet PNG (one key pose per class)")
    p.add_argument("--render", metavar="CLASS", default=None, help="render one instance of CLASS (needs --out)")
    p.add_argument("--variant", default=None, help="handedness variant for --render (right, left, both)")
    p.add_argument("--out", type=Path, default=None, help="output mp4 for --render")
    p.add_argument("--seed", type=int, default=0, help="instance seed for --render")
    p.add_argument("--library", type=Path, default=None, help="gesture library folder (default config/gestures)")
    p.add_argument("--no-cache", action="store_true", help="do not read or write the key-pose IK cache")
    p.set_defaults(func=run)


def _generator(args, samples: int = 6):
    from robogesture.gestures.generator import GestureGenerator
    from robogesture.gestures.library import load_library
    from robogesture.paths import out_dir

    lib = load_library(args.library)
    cache = None if args.no_cache else out_dir() / "cache"
    return GestureGenerator(lib, samples_per_variant=samples, cache_dir=cache)


def run(args) -> int:
    from robogesture.gestures.generator import GestureError
    from robogesture.gestures.library import LibraryError

    if not (args.list or args.check or args.sheet or args.render):
        print(
            "robogesture gestures: give --list, --check, --sheet FILE.png or --render CLASS --out FILE.mp4",
            file=sys.stderr,
        )
        return 2
    if args.render and not args.out:
        print("robogesture gestures: --render needs --out FILE.mp4", file=sys.stderr)
        return 2
    try:
        gen = _generator(args)
    except (LibraryError, FileNotFoundError) as exc:
        print(f"robogesture gestures: {exc}", file=sys.stderr)
        return 2
    lib = gen.lib
    status = 0
    if args.list:
        for cat, names in lib.by_category().items():
            print(f"{cat} ({len(names)}):")
            for n in names:
                c = lib[n]
                print(f"  {c.id:3d} {n:22s} family={c.family:16s} hands={','.join(c.handedness):11s} {c.triggers[:3]}")
        print(f"{len(lib)} classes, {len(lib.families())} families")
    if args.check:
        failed = gen.build_all(progress=True)
        total = sum(len(c.handedness) for c in lib)
        for (name, variant), err in failed.items():
            print(f"FAIL {name}[{variant}]: {err}")
        n_samples = sum(len(gen.samples(c.name, v)) for c in lib for v in c.handedness if (c.name, v) not in failed)
        print(f"{total - len(failed)}/{total} class variants valid ({n_samples} IK parameter samples)")
        status = 1 if failed else status
    if args.sheet:
        from robogesture.gestures.sheet import render_sheet

        path, errors = render_sheet(gen, args.sheet, progress=True)
        for name, err in errors.items():
            print(f"FAIL {name}: {err}")
        print(f"wrote {path} ({len(lib)} classes)")
        status = 1 if errors else status
    if args.render:
        import numpy as np

        from robogesture.sim.render import Renderer

        try:
            inst = gen.instance(args.render, np.random.default_rng(args.seed), variant=args.variant)
        except (GestureError, KeyError) as exc:
            print(f"robogesture gestures: {exc}", file=sys.stderr)
            return 2
        pad = np.repeat(gen.cfg.rest[None, :], gen.fps // 3, axis=0)
        Q = np.concatenate([pad, inst.standalone(gen.cfg.rest), pad])
        label = f"{inst.class_id} {inst.name} [{inst.variant}]"
        from robogesture.gestures.sheet import SHEET_CAMERA

        camera = dict(SHEET_CAMERA, distance=1.6)  # the sheet's view, with room for raised hands
        with Renderer(480, 480, camera=camera, cfg=gen.cfg) as r:
            r.render_trajectory(Q, gen.fps, args.out, labels=[label] * len(Q))
        p = inst.params
        print(
            f"wrote {args.out}: {inst.name} [{inst.variant}] {inst.duration:.2f} s, amplitude {p['amplitude']:.2f}, "
            f"tempo {p['tempo']:.2f}, hold {p['hold']:.2f} s, repeat {p['repeat']}"
        )
    return status
