"""Reading the project's YAML config files (everything in config/) with errors that name the file.

Every reader of a file in config/ goes through here: :func:`read_yaml` for any document,
:func:`read_mapping` for the usual top-level mapping, :func:`ros_parameters` for a node's
``ros__parameters`` section, and :func:`deep_merge` where a file overrides defaults; so do the
data files a parameter names (:func:`read_document`: a ``.json`` file as JSON, any other as YAML). ``error`` is
the exception type the caller's users expect (``RobotConfigError``, ``FilterConfigError`` ...):
an unreadable file, invalid YAML or a document of the wrong shape all raise it.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import yaml


def parse_yaml(text: str, source: str | Path, error: type[Exception] = ValueError) -> object:
    """The YAML document in ``text`` (read from ``source``, named in the error)."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{source} is not valid YAML: {exc}") from exc


def read_yaml(
    path: str | Path | None, default_name: str | None = None, error: type[Exception] = ValueError
) -> tuple[object, Path]:
    """Parse ``path`` (default: ``config/<default_name>``); OS and YAML errors become ``error``.

    Returns the parsed document and the path it came from.
    """
    if path is None:
        if default_name is None:
            raise TypeError("read_yaml: give a path or a default_name in config/")
        from robogesture import paths

        path = paths.config_path(default_name)
    path = Path(path)
    return parse_yaml(_read_text(path, error), path, error), path


def read_document(path: str | Path, error: type[Exception] = ValueError) -> tuple[object, Path]:
    """Parse the file at ``path`` (``~`` expanded): JSON when it ends in ``.json``, YAML otherwise;
    OS and parse errors become ``error``. Returns the document and the path it came from."""
    path = Path(path).expanduser()
    text = _read_text(path, error)
    if path.suffix != ".json":
        return parse_yaml(text, path, error), path
    try:
        return json.loads(text), path
    except json.JSONDecodeError as exc:
        raise error(f"{path} is not valid JSON: {exc}") from exc


def _read_text(path: Path, error: type[Exception]) -> str:
    try:
        return path.read_text()
    except OSError as exc:
        raise error(f"cannot read {path}: {exc}") from exc


def read_mapping(
    path: str | Path | None, default_name: str | None = None, error: type[Exception] = ValueError
) -> tuple[dict, Path]:
    """Like :func:`read_yaml` for a document that must be a mapping (an empty file is ``{}``)."""
    doc, path = read_yaml(path, default_name, error)
    if doc is None:
        return {}, path
    if not isinstance(doc, dict):
        raise error(f"{path}: expected a mapping at the top level, got {type(doc).__name__}")
    return doc, path


def ros_parameters(node: str, path: str | Path | None = None, error: type[Exception] = ValueError) -> tuple[dict, Path]:
    """The ``<node>: ros__parameters:`` mapping of a ROS params file (default ``config/<node>.yaml``)."""
    raw, source = read_mapping(path, f"{node}.yaml", error)
    entry = raw.get(node)
    section = entry.get("ros__parameters") if isinstance(entry, dict) else None
    if not isinstance(section, dict):
        raise error(f"{source}: no '{node}: ros__parameters:' mapping")
    return section, source


def deep_merge(base: dict, over: dict) -> dict:
    """A copy of ``base`` with ``over`` merged in: nested mappings merge, anything else replaces."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out
