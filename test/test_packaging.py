"""Packaging: every import of a package is declared in its package.xml, and the dependencies run one way.

A ROS package a module imports must be an ``exec_depend`` (or ``depend``) of the package that holds
the module; a third-party Python package must be in requirements*.txt (the source of truth for
versions) and either declared by its rosdep key or named in the package.xml's comment on the
packages without a usable key. The packages depend one way: robogesture_sim -> robogesture_nodes ->
robogesture_msgs. The configs, models and the URDF install into robogesture_nodes' share/.
"""

from __future__ import annotations

import ast
import importlib.metadata as md
import os
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
OURS = {"robogesture", "robogesture_nodes", "robogesture_sim", "robogesture_msgs"}
OWNER = {"robogesture": "robogesture_nodes"}  # the library is part of robogesture_nodes
# launch / launch_ros: the launch file is written against them, but no wheel installs them here
NOT_INSTALLABLE_ROS = {"launch", "launch_ros"}
# rosdep key -> the distribution it installs, where the names differ
KEY_DISTRIBUTION = {"python3-pil": "pillow", "python3-yaml": "pyyaml"}
# what robogesture_nodes installs into its share/ (a sample of each tree)
INSTALLED = ("config/robot.yaml", "config/graph.yaml", "models/generator/config.json", "description/g1_brainco.urdf")


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _imports(package: str) -> dict[str, set[str]]:
    """Top-level module -> the files (relative) that import it, for every module of ``package``."""
    found: dict[str, set[str]] = {}
    root = SRC / package
    for f in sorted(root.rglob("*.py")):
        if f.name == "setup.py":  # build-time only (setuptools)
            continue
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for n in names:
                found.setdefault(n.split(".")[0], set()).add(str(f.relative_to(root)))
    return found


def _package_xml(package: str) -> tuple[set[str], str]:
    """(the names of its depend / exec_depend / build_depend entries, the text of its comments)."""
    text = (SRC / package / "package.xml").read_text()
    root = ET.fromstring(text)
    deps = {e.text.strip() for tag in ("depend", "exec_depend", "build_depend") for e in root.iter(tag)}
    comments = " ".join(re.findall(r"<!--(.*?)-->", text, flags=re.S))
    return deps, comments


def _ros_packages() -> set[str]:
    """The ROS packages of the underlay (the venv's ament index) and of our workspace."""
    names = set(NOT_INSTALLABLE_ROS | OURS - {"robogesture"})
    for prefix in os.environ.get("AMENT_PREFIX_PATH", str(REPO / ".venv")).split(os.pathsep):
        index = Path(prefix) / "share/ament_index/resource_index/packages"
        if index.is_dir():
            names |= {p.name for p in index.iterdir()}
    return names


def _requirements() -> set[str]:
    names = set()
    for f in ("requirements.txt", "requirements-nodeps.txt"):
        for line in (REPO / f).read_text().splitlines():
            m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)", line)
            if m and not line.lstrip().startswith("#"):
                names.add(_norm(m.group(1)))
    return names


@pytest.mark.parametrize("package", ["robogesture_nodes", "robogesture_sim", "robogesture_msgs"])
def test_every_import_is_declared(package):
    if not (REPO / ".venv/share/ament_index").is_dir() and "AMENT_PREFIX_PATH" not in os.environ:
        pytest.skip("no ROS underlay here (scripts/setup.sh makes the venv one)")
    deps, comments = _package_xml(package)
    ros = _ros_packages()
    requirements = _requirements()
    distributions = md.packages_distributions()
    key_names = {KEY_DISTRIBUTION.get(k, _norm(re.sub(r"^python3-|-pip$", "", k))) for k in deps}
    commented = _norm(comments)
    problems = []
    for module, files in sorted(_imports(package).items()):
        where = f"{module} (imported by {', '.join(sorted(files)[:3])})"
        owner = OWNER.get(module, module)
        if module in sys.stdlib_module_names or owner == package:
            continue
        if owner in ros:
            if owner not in deps:
                problems.append(f"ROS package {where}: no <exec_depend>{owner}</exec_depend>")
            continue
        dist = _norm((distributions.get(module) or [module])[0])
        if dist not in requirements:
            problems.append(f"Python package {where}: distribution {dist} not in requirements*.txt")
        if dist not in key_names and dist not in commented:
            problems.append(f"Python package {where}: neither a rosdep key for {dist} nor named in a comment")
    assert not problems, "\n".join(problems)


def test_the_packages_depend_one_way():
    order = ["robogesture_msgs", "robogesture_nodes", "robogesture_sim"]
    for i, package in enumerate(order):
        deps, _ = _package_xml(package)
        later = set(order[i + 1 :]) & deps
        assert not later, f"{package} depends on {later}, which depend on it"
        imported = {OWNER.get(m, m) for m in _imports(package)} & set(order[i + 1 :])
        assert not imported, f"{package} imports {imported}"


def test_configs_models_and_the_urdf_install_from_inside_the_package():
    share = REPO / "install/robogesture_nodes/share/robogesture_nodes"
    if not share.is_dir():
        pytest.skip("not built here: scripts/setup.sh (colcon build) installs it")
    for rel in INSTALLED:
        assert (share / rel).is_file(), f"{rel} is not installed into {share}"
    # the top-level names are links into the package folder, so nothing installs from outside it
    for name in ("config", "models"):
        top = REPO / name
        assert top.is_symlink() and top.resolve() == (SRC / "robogesture_nodes" / name).resolve(), top
