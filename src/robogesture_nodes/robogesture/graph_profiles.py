"""Node graph profiles (config/graph.yaml) for the bash supervisor.

``python -m robogesture.graph_profiles PROFILE`` prints one line per node, in start order:
``name package executable params_file``. Unknown profiles or missing files exit 2 with a message.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

from robogesture.paths import config_dir, config_path


@dataclass(frozen=True)
class NodeSpec:
    name: str
    package: str
    executable: str
    params: Path


def load_profile(profile: str, path: Path | None = None) -> list[NodeSpec]:
    raw = yaml.safe_load((path or config_path("graph.yaml")).read_text())
    profiles = raw.get("profiles", {})
    if profile not in profiles:
        raise KeyError(f"unknown profile {profile!r}; known: {', '.join(sorted(profiles))}")
    specs = []
    for name in profiles[profile]:
        node = raw["nodes"].get(name)
        if node is None:
            raise KeyError(f"profile {profile!r} names node {name!r}, which config/graph.yaml does not define")
        specs.append(NodeSpec(name, node["package"], node["executable"], config_dir() / node["params"]))
    return specs


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m robogesture.graph_profiles PROFILE", file=sys.stderr)
        return 2
    try:
        specs = load_profile(argv[0])
    except (KeyError, FileNotFoundError) as exc:
        print(f"graph: {exc}", file=sys.stderr)
        return 2
    for s in specs:
        print(s.name, s.package, s.executable, s.params)
    return 0


if __name__ == "__main__":
    sys.exit(main())
