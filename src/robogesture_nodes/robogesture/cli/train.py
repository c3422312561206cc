"""robogesture train --stage 1|2 [--config FILE] [--model-config FILE] [--out DIR] [--resume]
[--max-steps N] [--synthetic] [--set key=value ...]

Stage 1 trains the aligner, stage 2 the generator with the stage-1 aligner. Configs default to
config/train_stage<N>.yaml (which names the model config, usually config/model.yaml).
``--set`` overrides any key of the training YAML with a dotted path, e.g.
``--set train.lr=1e-4 --set train.ablations.no_film=true --set data.kind=synthetic``.
"""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path
from typing import Any


def add_parser(sub) -> None:
    p = sub.add_parser("train", help="train the aligner (stage 1) or the generator (stage 2)")
    p.add_argument("--stage", type=int, choices=(1, 2), required=True)
    p.add_argument("--config", type=Path, default=None, help="training YAML (default: config/train_stage<N>.yaml)")
    p.add_argument(
        "--model-config", type=Path, default=None, help="model YAML (default: the one the training YAML names)"
    )
    p.add_argument("--out", type=Path, default=None, help="run directory (default: the YAML's out_dir)")
    p.add_argument("--resume", action="store_true", help="continue from the run directory's latest checkpoint")
    p.add_argument("--max-steps", type=int, default=None)
    p.add_argument("--synthetic", action="store_true", help="train on the built-in synthetic task (smoke run)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument(
        "--tokenizer-config",
        type=Path,
        default=None,
        metavar="YAML",
        help="tokenizer selector to train on instead of the model config's (e.g. config/tokenizer_rvq_mel.yaml)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _apply_override(data: dict[str, Any], item: str) -> None:
    import yaml

    if "=" not in item:
        raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
    key, raw = item.split("=", 1)
    parts = key.strip().split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ValueError(f"--set {key}: {part!r} is not a mapping")
    value = yaml.safe_load(raw)
    if isinstance(value, str):
        try:  # YAML 1.1 reads "8e-4" (no dot) as a string; on the command line it means the number
            value = float(value)
        except ValueError:
            pass
    node[parts[-1]] = value


def _default_config(stage: int) -> Path:
    from robogesture import paths

    return paths.config_path(f"train_stage{stage}.yaml")


def run(args) -> int:
    from robogesture.models.config import TrainConfig, from_dict, load_model_config, load_yaml
    from robogesture.models.data_sources import build_data, resolve
    from robogesture.models.train import train

    try:
        cfg_path = (args.config or _default_config(args.stage)).resolve()
        data = load_yaml(cfg_path)
        model_over: dict[str, Any] = {}
        for item in args.overrides:  # model.* keys go to config/model.yaml, the rest to the stage config
            if item.strip().startswith("model."):
                _apply_override(model_over, item.strip()[len("model.") :])
            else:
                _apply_override(data, item)
        unknown = sorted(set(data) - {"stage", "model_config", "out_dir", "data", "train"})
        if unknown:
            raise ValueError(f"{cfg_path}: unknown top-level key(s) {unknown}")
        if int(data.get("stage", args.stage)) != args.stage:
            raise ValueError(f"{cfg_path} is a stage-{data.get('stage')} config, but --stage {args.stage} was given")
        base = cfg_path.parent
        model_path = args.model_config or resolve(data.get("model_config", "model.yaml"), base)
        root = base.parent  # repository root: relative paths in the configs are taken from there
        tok_path = None
        if args.tokenizer_config is not None:
            if not args.tokenizer_config.is_file():
                raise FileNotFoundError(f"--tokenizer-config {args.tokenizer_config}: no such file")
            tok_path = args.tokenizer_config.resolve()
        model_cfg = load_model_config(model_path, root=root, tokenizer_config=tok_path, overrides=model_over)
        train_section = dict(data.get("train") or {})
        train_section["stage"] = args.stage
        if args.max_steps is not None:
            train_section["max_steps"] = args.max_steps
        train_cfg = from_dict(TrainConfig, train_section)
        if train_cfg.init_aligner:
            train_cfg.init_aligner = str(resolve(train_cfg.init_aligner, root))
        data_section = dict(data.get("data") or {})
        if args.synthetic:
            data_section = {"kind": "synthetic", "options": data_section.get("synthetic_options", {})}
        if data_section.get("kind") == "loader":
            load_model_config(
                model_path, root=root, require_tokenizer=True, tokenizer_config=tok_path, overrides=model_over
            )  # a real corpus needs the real tokenizer
        if args.no_progress and data_section.get("kind") == "loader":  # nor the code cache's progress bar
            data_section["options"] = {**(data_section.get("options") or {}), "progress": False}
        bundle = build_data(data_section, model_cfg, train_cfg)
        out_dir = args.out or resolve(data.get("out_dir", f"out/train/stage{args.stage}"), root)
    except (ValueError, TypeError, FileNotFoundError) as exc:
        print(f"robogesture train: {exc}", file=sys.stderr)
        return 2
    command = shlex.join(["robogesture", *getattr(args, "argv", sys.argv[1:])])
    bundle.info["command"] = command  # recorded in train_log.json and the exported configs' meta
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    with open(Path(out_dir) / "commands.txt", "a") as f:  # every invocation of this run directory
        f.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')}  {command}\n")
    result = train(
        model_cfg,
        train_cfg,
        bundle,
        out_dir,
        resume=args.resume,
        progress=not args.no_progress,
    )
    print(
        f"stage {args.stage}: {result.step} steps, {result.samples_per_s:.1f} samples/s; "
        f"last validation {result.last_val}; wrote {', '.join(str(p) for p in result.exported)}",
        file=sys.stderr,
    )
    return 0
