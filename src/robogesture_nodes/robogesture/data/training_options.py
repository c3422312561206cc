"""The options of the corpus training adapter (``data.options`` in config/train_stage*.yaml), checked.

``corpora`` {source: path} (null/missing: ``$ROBOGESTURE_DATA/corpus/<source>``, see
:func:`robogesture.paths.data_dir`; relative paths are taken from the repository root),
``split_train`` (train), ``split_val`` (val; null: no validation), ``cache_dir`` (default
``out/cache/training_data``), ``std_floor`` (rad, default 0.02), ``beat_percentile`` (95),
``speed_floor`` (0.1 rad/s), ``onset_floor`` (0.05), ``progress`` (true). Unknown keys are an error.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from robogesture import paths

DEFAULT_OPTIONS: dict[str, Any] = {
    "corpora": {},
    "split_train": "train",
    "split_val": "val",
    "cache_dir": None,
    "std_floor": 0.02,
    "beat_percentile": 95.0,
    "speed_floor": 0.1,
    "onset_floor": 0.05,
    "progress": True,
}


def training_options(options: Mapping[str, Any] | None) -> dict[str, Any]:
    """``options`` over :data:`DEFAULT_OPTIONS`; ValueError for an unknown key or a value out of range."""
    opts = dict(DEFAULT_OPTIONS)
    given = dict(options or {})
    unknown = sorted(set(given) - set(DEFAULT_OPTIONS))
    if unknown:
        raise ValueError(f"data.options: unknown key(s) {unknown}; known: {sorted(DEFAULT_OPTIONS)}")
    opts.update(given)
    if opts["corpora"] is None:
        opts["corpora"] = {}
    if not isinstance(opts["corpora"], Mapping):
        raise ValueError("data.options.corpora must be a mapping {source: corpus folder}")
    for key in ("std_floor", "speed_floor", "onset_floor"):
        if not (float(opts[key]) > 0 and math.isfinite(float(opts[key]))):
            raise ValueError(f"data.options.{key} must be a positive number, got {opts[key]!r}")
    if not 0 < float(opts["beat_percentile"]) <= 100:
        raise ValueError("data.options.beat_percentile must be in (0, 100]")
    return opts


def beat_settings(opts: Mapping[str, Any]) -> dict[str, float]:
    """The keyword arguments of :func:`robogesture.data.beat_target.beat_target` the options give."""
    return {
        "percentile": float(opts["beat_percentile"]),
        "speed_floor": float(opts["speed_floor"]),
        "onset_floor": float(opts["onset_floor"]),
    }


def corpus_path(opts: Mapping[str, Any], source: str) -> Path:
    """Where the corpus of ``source`` is: ``corpora[source]``, else ``$ROBOGESTURE_DATA/corpus/<source>``."""
    given = dict(opts["corpora"]).get(source)
    return paths.resolve(given) if given else paths.data_dir() / "corpus" / source


def cache_dir(opts: Mapping[str, Any]) -> Path:
    """Where the codes and beat targets are cached (``cache_dir``, default ``out/cache/training_data``)."""
    return paths.resolve(opts["cache_dir"]) if opts["cache_dir"] else paths.out_dir() / "cache" / "training_data"
