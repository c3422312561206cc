"""Reading the project's YAML config files with errors that name the file."""

from __future__ import annotations

import copy
from pathlib import Path

import yaml


def read_yaml(path: str | Path | None, default_name: str, error: type[Exception]) -> tuple[object, Path]:
    """Parse ``path`` (default: ``config/<default_name>``); OS and YAML errors become ``error``.

    Returns the parsed document and the path it came from.
    """
    if path is None:
        from robogesture import paths

        path = paths.config_path(default_name)
    path = Path(path)
    try:
        return yaml.safe_load(path.read_text()), path
    except OSError as exc:
        raise error(f"cannot read {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        raise error(f"{path} is not valid YAML: {exc}") from exc


def deep_merge(base: dict, over: dict) -> dict:
    """A copy of ``base`` with ``over`` merged in: nested mappings merge, anything else replaces."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out
