"""Where the project's files are: config/, models/, out/ and the data folder outside the repository.

The project root is found in this order:
1. ``$ROBOGESTURE_ROOT`` (set by ``scripts/env.sh`` to the repository root);
2. a parent directory of this file that holds ``config/robot.yaml`` (running from the source tree
   or from the repository's own install/): the repository root, whose ``config`` and ``models`` are
   symlinks to the real folders inside the robogesture_nodes package; the package folder itself
   (it holds package.xml) only when no directory above it has a config/;
3. the installed share directory of robogesture_nodes (a colcon install on a normal ROS system).

Generated outputs go to ``$ROBOGESTURE_OUT`` (default ``<root>/out``); corpora, caches and
assembled runtime data to ``$ROBOGESTURE_DATA`` (default ``~/.cache/robogesture``).
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path


@lru_cache(maxsize=1)
def project_root() -> Path:
    env = os.environ.get("ROBOGESTURE_ROOT")
    if env:
        root = Path(env).expanduser().resolve()
        if not (root / "config" / "robot.yaml").is_file():
            raise FileNotFoundError(f"ROBOGESTURE_ROOT={env} has no config/robot.yaml")
        return root
    found = [p for p in Path(__file__).resolve().parents if (p / "config" / "robot.yaml").is_file()]
    roots = [p for p in found if not (p / "package.xml").is_file()]
    if roots or found:
        return (roots or found)[0]
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory("robogesture_nodes"))
        if (share / "config" / "robot.yaml").is_file():
            return share
    except (ImportError, LookupError, ValueError):
        pass
    raise FileNotFoundError(
        "cannot find the RoboGesture config/ directory: set ROBOGESTURE_ROOT to the repository root"
    )


def config_dir() -> Path:
    return project_root() / "config"


def config_path(name: str) -> Path:
    """Path of a file in config/, e.g. ``config_path("robot.yaml")``."""
    path = config_dir() / name
    if not path.is_file():
        raise FileNotFoundError(f"config file not found: {path}")
    return path


def models_dir() -> Path:
    return project_root() / "models"


def out_dir() -> Path:
    """Default folder for generated outputs (videos, reports, bags); not committed."""
    path = Path(os.environ.get("ROBOGESTURE_OUT", project_root() / "out"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def data_dir() -> Path:
    """``$ROBOGESTURE_DATA`` (default ``~/.cache/robogesture``): training corpora, their caches and
    assembled runtime data such as the whisper-base folder; not in the repository."""
    return Path(os.environ.get("ROBOGESTURE_DATA") or "~/.cache/robogesture").expanduser()


def resolve(path: str | Path) -> Path:
    """``path`` with ``$VARS`` and ``~`` expanded; a relative path is taken from the project root
    (how config files name ``models/...`` and ``out/...``)."""
    p = Path(os.path.expandvars(str(path))).expanduser()
    return p if p.is_absolute() else project_root() / p
