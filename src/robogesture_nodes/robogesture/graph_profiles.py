"""Node graph profiles (config/graph.yaml) for the bash supervisor.

``python -m robogesture.graph_profiles PROFILE`` prints the profile's parameter overrides, one
``set NODE:PARAM:=VALUE`` line each, then one line per node, in start order:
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


def load_profile(profile: str, path: Path | None = None) -> tuple[list[NodeSpec], list[str]]:
    """The profile's nodes in start order and its ``NODE:PARAM:=VALUE`` overrides."""
    raw = yaml.safe_load((path or config_path("graph.yaml")).read_text())
    profiles = raw.get("profiles", {})
    if profile not in profiles:
        raise KeyError(f"unknown profile {profile!r}; known: {', '.join(sorted(profiles))}")
    entry = profiles[profile]
    names = entry.get("nodes", []) if isinstance(entry, dict) else entry
    overrides = [str(o) for o in (entry.get("set", []) if isinstance(entry, dict) else [])]
    for o in overrides:
        node, _, rest = o.partition(":")
        if node not in names or ":=" not in rest:
            raise KeyError(f"profile {profile!r}: override {o!r} must be NODE:PARAM:=VALUE for one of its nodes")
    specs = []
    for name in names:
        node = raw["nodes"].get(name)
        if node is None:
            raise KeyError(f"profile {profile!r} names node {name!r}, which config/graph.yaml does not define")
        specs.append(NodeSpec(name, node["package"], node["executable"], config_dir() / node["params"]))
    return specs, overrides


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m robogesture.graph_profiles PROFILE", file=sys.stderr)
        return 2
    try:
        specs, overrides = load_profile(argv[0])
    except (KeyError, FileNotFoundError) as exc:
        print(f"graph: {exc}", file=sys.stderr)
        return 2
    for o in overrides:
        print("set", o)
    for s in specs:
        print(s.name, s.package, s.executable, s.params)
    return 0


if __name__ == "__main__":
    sys.exit(main())
