"""Where the project's config/ and models/ directories are.

Resolution order:
1. ``$ROBOGESTURE_ROOT`` (set by ``scripts/env.sh`` to the repository root);
2. a parent directory of this file that holds ``config/robot.yaml`` (running from the source tree);
3. the installed share directory of robogesture_nodes (a colcon install on a normal ROS system).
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
    for parent in Path(__file__).resolve().parents:
        if (parent / "config" / "robot.yaml").is_file():
            return parent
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
