"""Node graph profiles (config/graph.yaml) for the bash supervisor.

``python -m robogesture.graph_profiles PROFILE [--with NODE ...]`` prints the supervisor's settings
(``heartbeat SECONDS``, one ``norestart NODE`` line per node the profile does not restart, one
``nice NODE N`` line per node it starts at a lower CPU priority), the
profile's parameter overrides, one ``set NODE:PARAM:=VALUE`` line each, then one line per node, in
start order: ``name package executable params_file wave``. Unknown profiles or missing files exit 2
with a message.

Start waves: a profile's ``nodes`` list holds node names and lists of names; each element is one
wave. The nodes of a wave start together (the model nodes load in parallel), and the next wave
starts once all of them report ready: sources such as the tokenizer come last, so no audio flows
before every stage downstream listens.

A profile's ``nice`` mapping (node: niceness 0-19) starts those nodes below the rest in CPU
priority: on a busy CPU the stand-in robot and the logger (sim, recorder) then give way to the
model nodes, whose first chunk of a reply is on the critical path (reports/latency.md).

``--with NODE`` adds a node of config/graph.yaml's ``nodes`` that the profile does not list to its
first wave (``graph.sh up --foxglove``: the live view, up before any audio flows).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from robogesture.config_files import read_mapping
from robogesture.paths import config_dir

DEFAULT_HEARTBEAT_TIMEOUT = 10.0  # s without a heartbeat before the supervisor treats a node as hung
DEFAULT_HEARING_TIMEOUT = 6.0  # s a node may hear none of the running peers before it leaves (robogesture.hearing)


@dataclass(frozen=True)
class Policy:
    """How the supervisor treats a profile's nodes."""

    heartbeat_timeout: float = DEFAULT_HEARTBEAT_TIMEOUT  # s; a node silent longer is killed (then restarted or not)
    no_restart: tuple[str, ...] = ()  # nodes that come back only on `graph.sh restart NODE`
    hearing_timeout: float = DEFAULT_HEARING_TIMEOUT  # s; a node that cannot hear the graph that long leaves it
    nice: tuple[tuple[str, int], ...] = ()  # (node, niceness 0-19): started below the others in CPU priority


@dataclass(frozen=True)
class NodeSpec:
    name: str
    package: str
    executable: str
    params: Path
    wave: int = 0  # start wave (0 first)


def load_profile(
    profile: str, path: Path | None = None, extra: tuple[str, ...] = ()
) -> tuple[list[NodeSpec], list[str]]:
    """The profile's nodes in start order and its ``NODE:PARAM:=VALUE`` overrides; ``extra`` nodes
    (not in the profile already) join its first wave."""
    raw, _ = read_mapping(path, "graph.yaml")
    profiles = raw.get("profiles", {})
    if profile not in profiles:
        raise KeyError(f"unknown profile {profile!r}; known: {', '.join(sorted(profiles))}")
    entry = profiles[profile]
    waves = entry.get("nodes", []) if isinstance(entry, dict) else entry
    wave_of: dict[str, int] = {}
    for w, item in enumerate(waves):
        for name in [item] if isinstance(item, str) else list(item):
            if name in wave_of:
                raise KeyError(f"profile {profile!r} names node {name!r} twice")
            wave_of[str(name)] = w
    for name in extra:
        wave_of.setdefault(str(name), 0)
    names = sorted(wave_of, key=wave_of.__getitem__)  # stable: a wave's nodes in the order given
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
        specs.append(NodeSpec(name, node["package"], node["executable"], config_dir() / node["params"], wave_of[name]))
    return specs, overrides


def load_policy(profile: str, path: Path | None = None) -> Policy:
    """The supervisor's policy for a profile: config/graph.yaml ``supervisor`` + the profile's
    ``no_restart`` and ``nice``."""
    raw, _ = read_mapping(path, "graph.yaml")
    specs, _ = load_profile(profile, path)
    sup = raw.get("supervisor", {}) or {}
    timeout = float(sup.get("heartbeat_timeout", DEFAULT_HEARTBEAT_TIMEOUT))
    hearing = float(sup.get("hearing_timeout", DEFAULT_HEARING_TIMEOUT))
    for key, value in (("heartbeat_timeout", timeout), ("hearing_timeout", hearing)):
        if not value > 0:
            raise KeyError(f"supervisor.{key} must be positive, got {value}")
    entry = raw["profiles"][profile]
    started = {s.name for s in specs}
    no_restart = tuple(str(n) for n in (entry.get("no_restart", []) if isinstance(entry, dict) else []))
    unknown = sorted(set(no_restart) - started)
    if unknown:
        raise KeyError(f"profile {profile!r}: no_restart names {unknown}, which it does not start")
    raw_nice = (entry.get("nice") if isinstance(entry, dict) else None) or {}
    if not isinstance(raw_nice, dict):
        raise KeyError(f"profile {profile!r}: nice must map node names to a niceness 0-19, got {raw_nice!r}")
    nice = []
    for name, value in raw_nice.items():
        if str(name) not in started:
            raise KeyError(f"profile {profile!r}: nice names {name!r}, which it does not start")
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 19:
            raise KeyError(f"profile {profile!r}: nice {name}: {value!r} is not an integer 0-19")
        nice.append((str(name), value))
    return Policy(timeout, no_restart, hearing, tuple(nice))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    extra = tuple(argv[i + 1] for i in range(1, len(argv) - 1, 2) if argv[i] == "--with")
    if not argv or len(argv) != 1 + 2 * len(extra):
        print("usage: python -m robogesture.graph_profiles PROFILE [--with NODE ...]", file=sys.stderr)
        return 2
    try:
        specs, overrides = load_profile(argv[0], extra=extra)
        policy = load_policy(argv[0])
    except (KeyError, FileNotFoundError, ValueError) as exc:
        print(f"graph: {exc}", file=sys.stderr)
        return 2
    print("heartbeat", f"{policy.heartbeat_timeout:g}")
    print("hearing", f"{policy.hearing_timeout:g}")
    for name in policy.no_restart:
        print("norestart", name)
    for name, value in policy.nice:
        print("nice", name, value)
    for o in overrides:
        print("set", o)
    for s in specs:
        print(s.name, s.package, s.executable, s.params, s.wave)
    return 0


if __name__ == "__main__":
    sys.exit(main())
