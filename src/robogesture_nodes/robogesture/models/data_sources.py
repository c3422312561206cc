"""Where training batches come from: the dataset mixture and the data adapters the CLI can build.

``train.data`` in config/train_stage*.yaml selects an adapter:

- ``kind: synthetic`` -- :mod:`.synthetic` (smoke runs and tests; no corpus needed);
- ``kind: loader`` with ``loader: "package.module:function"`` -- any function
  ``function(options: dict, model_cfg: ModelConfig, train_cfg: TrainConfig) -> DataBundle``
  (the corpus loader plugs in here; ``options`` is the YAML's ``data.options`` mapping).

:class:`SourceMixture` expresses the paper's mixture (semantic corpus + beat corpus upsampled 3x)
as weights over named sources: per epoch, source ``s`` contributes ``round(weight_s * len_s)``
batches (weight 3 = each of its batches three times, drawn from three passes over it), interleaved
in a seeded random order.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .batch import GestureBatch
from .config import ModelConfig, TrainConfig
from .joints import JointSpace
from .synthetic import SyntheticGestureData
from .train import DataBundle, DataSource, iterate_source


class SourceMixture:
    """Interleave several batch sources with per-source weights (callable: epoch -> batches)."""

    def __init__(self, sources: Mapping[str, DataSource], weights: Mapping[str, float], seed: int = 0) -> None:
        unknown = sorted(set(weights) - set(sources))
        if unknown:
            raise ValueError(f"SourceMixture: weights for unknown sources {unknown}; sources: {sorted(sources)}")
        self.sources = {k: v for k, v in sources.items() if weights.get(k, 0.0) > 0}
        if not self.sources:
            raise ValueError("SourceMixture: no source has a positive weight")
        self.weights = {k: float(weights[k]) for k in self.sources}
        self.sizes = {}
        for k, src in self.sources.items():
            try:
                self.sizes[k] = len(src)  # type: ignore[arg-type]
            except TypeError as exc:
                raise ValueError(f"SourceMixture: source {k!r} must have a length (batches per epoch)") from exc
        self.seed = seed

    def counts(self) -> dict[str, int]:
        return {k: int(round(self.weights[k] * self.sizes[k])) for k in self.sources}

    def __len__(self) -> int:
        return sum(self.counts().values())

    def _stream(self, name: str, epoch: int) -> Iterator[GestureBatch]:
        passes = 0
        while True:
            it = iterate_source(self.sources[name], epoch * 1000 + passes)
            got = False
            for batch in it:
                got = True
                yield batch
            if not got:
                raise ValueError(f"SourceMixture: source {name!r} yielded no batches")
            passes += 1

    def __call__(self, epoch: int) -> Iterator[GestureBatch]:
        rng = np.random.default_rng((self.seed, epoch))
        remaining = self.counts()
        streams = {k: self._stream(k, epoch) for k in self.sources}
        names = sorted(remaining)
        while any(remaining.values()):
            p = np.array([remaining[n] for n in names], dtype=float)
            name = names[int(rng.choice(len(names), p=p / p.sum()))]
            remaining[name] -= 1
            yield next(streams[name])


def default_joint_space(num_joints: int) -> JointSpace:
    """The robot config's joint space when it exists and fits, else a placeholder (17 body + 24 hand)."""
    try:
        joints = JointSpace.from_robot_config()
        if joints.dim == num_joints:
            return joints
    except (FileNotFoundError, ValueError):
        pass
    num_hand = 24 if num_joints == 41 else num_joints // 2
    return JointSpace.placeholder(num_joints - num_hand, num_hand)


def build_data(section: Mapping[str, Any] | None, model_cfg: ModelConfig, train_cfg: TrainConfig) -> DataBundle:
    section = dict(section or {})
    kind = section.get("kind", "synthetic")
    if kind == "synthetic":
        opts = dict(section.get("options") or {})
        joints = default_joint_space(model_cfg.generator.num_joints)
        common = {
            "seconds": float(opts.get("seconds", 6.0)),
            "batch_size": train_cfg.batch_size,
            "task_seed": int(opts.get("task_seed", 0)),
        }
        train = SyntheticGestureData(
            model_cfg.aligner, joints, utterances=int(opts.get("utterances", 64)), seed=train_cfg.seed, **common
        )
        val = SyntheticGestureData(
            model_cfg.aligner,
            joints,
            utterances=int(opts.get("val_utterances", 8)),
            seed=train_cfg.seed + 10_000,
            **common,
        )
        mean, std = train.motion_statistics()
        return DataBundle(
            train, joints, val, (mean, std, mean), {"kind": "synthetic", "train_windows": len(train.samples)}
        )
    if kind == "loader":
        target = section.get("loader")
        if not target or ":" not in str(target):
            raise ValueError("data.loader must be 'package.module:function'")
        module, func = str(target).split(":", 1)
        try:
            fn = getattr(importlib.import_module(module), func)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"data.loader {target!r} is not available: {exc}") from exc
        bundle = fn(dict(section.get("options") or {}), model_cfg, train_cfg)
        if not isinstance(bundle, DataBundle):
            raise ValueError(f"data.loader {target!r} must return a DataBundle, got {type(bundle).__name__}")
        return bundle
    raise ValueError(f"data.kind must be 'synthetic' or 'loader', got {kind!r}")


def resolve(path: str | Path, base: Path) -> Path:
    p = Path(path)
    return p if p.is_absolute() else base / p
