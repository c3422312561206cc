"""Checkpoints: safetensors weights with a config.json beside them.

A model directory holds ``model.safetensors`` and ``config.json`` (``{"kind": ..., "format_version":
1, ...configs...}``). Shipped models (models/aligner, models/generator) and the model part of a
training checkpoint use the same layout; a training checkpoint adds ``trainer_state.pt``
(optimizer, scheduler, step, RNG states), which only holds tensors and plain values and is read
with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file
from torch import nn

from .aligner import Aligner
from .config import AlignerConfig, GeneratorConfig, InferenceConfig, from_dict, to_dict
from .dit import Generator
from .joints import JointSpace
from .model import GestureModel

FORMAT_VERSION = 1
WEIGHTS = "model.safetensors"
CONFIG = "config.json"


TRAIN_HINT = (
    "produce it with `robogesture train --stage 1` then `robogesture train --stage 2` (writes "
    "out/train/stage2/aligner and out/train/stage2/generator) and pass -p checkpoint:=<that directory> "
    "or copy both to models/"
)


def resolve_checkpoint(value: str, kind: str) -> Path:
    """The checkpoint directory named by a node parameter, or ValueError saying what is missing.

    A relative path is taken from the project root (the folder holding config/ and models/, see
    :func:`robogesture.paths.resolve`), so the default ``models/<kind>`` is the shipped model.
    """
    from robogesture import paths

    path = paths.resolve(value)
    for name in (CONFIG, WEIGHTS):
        if not (path / name).is_file():
            raise ValueError(f"parameter checkpoint: no {kind} checkpoint at {path} ({name} missing); {TRAIN_HINT}")
    return path


def _state_for_saving(module: nn.Module) -> dict[str, torch.Tensor]:
    # safetensors refuses shared or non-contiguous storage: store independent contiguous copies
    return {k: v.detach().contiguous().clone() for k, v in module.state_dict().items()}


def save_weights(directory: str | Path, module: nn.Module, config: dict[str, Any], name: str = WEIGHTS) -> Path:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    save_file(_state_for_saving(module), str(directory / name), metadata={"kind": str(config.get("kind", ""))})
    (directory / name).chmod(0o644)  # safetensors writes 0600; shipped files must be readable by all
    (directory / CONFIG).write_text(json.dumps({**config, "format_version": FORMAT_VERSION}, indent=2) + "\n")
    return directory


def read_config(directory: str | Path, kind: str | None = None) -> dict[str, Any]:
    path = Path(directory) / CONFIG
    if not path.is_file():
        raise FileNotFoundError(f"no {CONFIG} in {directory}")
    data = json.loads(path.read_text())
    if data.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"{path}: unsupported format_version {data.get('format_version')!r}")
    if kind is not None and data.get("kind") != kind:
        raise ValueError(f"{path}: expected a {kind!r} checkpoint, found {data.get('kind')!r}")
    return data


def load_weights(directory: str | Path, module: nn.Module, name: str = WEIGHTS) -> None:
    path = Path(directory) / name
    if not path.is_file():
        raise FileNotFoundError(f"no {name} in {directory}")
    state = load_file(str(path))
    missing, unexpected = module.load_state_dict(state, strict=False)
    if missing or unexpected:
        raise ValueError(f"{path}: weights do not fit the model (missing {missing[:5]}, unexpected {unexpected[:5]})")


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


# ----- aligner ------------------------------------------------------------------------------
def save_aligner(directory: str | Path, aligner: Aligner, meta: dict[str, Any] | None = None) -> Path:
    return save_weights(directory, aligner, {"kind": "aligner", "aligner": to_dict(aligner.cfg), "meta": meta or {}})


def load_aligner(directory: str | Path) -> Aligner:
    data = read_config(directory, "aligner")
    model = Aligner(from_dict(AlignerConfig, data["aligner"]))
    load_weights(directory, model)
    return model.eval()


# ----- generator ----------------------------------------------------------------------------
def save_generator(
    directory: str | Path,
    generator: Generator,
    joints: JointSpace,
    inference: InferenceConfig | None = None,
    aligner_sha256: str | None = None,
    meta: dict[str, Any] | None = None,
) -> Path:
    if joints.dim != generator.cfg.num_joints:
        raise ValueError("joint space and generator disagree on the number of joints")
    return save_weights(
        directory,
        generator,
        {
            "kind": "generator",
            "generator": to_dict(generator.cfg),
            "joints": joints.to_dict(),
            "inference": to_dict(inference or InferenceConfig()),
            "aligner_sha256": aligner_sha256,
            "meta": meta or {},
        },
    )


def load_generator(directory: str | Path) -> tuple[Generator, JointSpace, InferenceConfig]:
    data = read_config(directory, "generator")
    model = Generator(from_dict(GeneratorConfig, data["generator"]))
    load_weights(directory, model)
    return model.eval(), JointSpace.from_dict(data["joints"]), from_dict(InferenceConfig, data.get("inference") or {})


# ----- both (training runs) -----------------------------------------------------------------
def save_gesture_model(
    directory: str | Path, model: GestureModel, name: str = WEIGHTS, meta: dict[str, Any] | None = None
) -> Path:
    return save_weights(
        directory,
        model,
        {
            "kind": "gesture_model",
            "aligner": to_dict(model.aligner.cfg),
            "generator": to_dict(model.generator.cfg),
            "joints": model.joints.to_dict(),
            "meta": meta or {},
        },
        name=name,
    )


def load_gesture_model(directory: str | Path, name: str = WEIGHTS) -> GestureModel:
    data = read_config(directory, "gesture_model")
    model = GestureModel(
        from_dict(AlignerConfig, data["aligner"]),
        from_dict(GeneratorConfig, data["generator"]),
        JointSpace.from_dict(data["joints"]),
    )
    load_weights(directory, model, name)
    return model


def export_stages(
    model: GestureModel,
    out_dir: str | Path,
    inference: InferenceConfig | None = None,
    meta: dict[str, Any] | None = None,
) -> tuple[Path, Path]:
    """Write ``out_dir/aligner`` and ``out_dir/generator`` (the shipped layout) from a trained model."""
    out_dir = Path(out_dir)
    a_dir = save_aligner(out_dir / "aligner", model.aligner, meta)
    sha = file_sha256(a_dir / WEIGHTS)
    g_dir = save_generator(out_dir / "generator", model.generator, model.joints, inference, sha, meta)
    return a_dir, g_dir
