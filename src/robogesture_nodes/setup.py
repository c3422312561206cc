"""ament_python package: the RoboGesture library (robogesture), its nodes and CLI."""

import os
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "robogesture_nodes"
HERE = Path(__file__).resolve().parent


def tree(src: Path, dest: str) -> list[tuple[str, list[str]]]:
    """data_files entries that install every file under src into share/<pkg>/<dest>/..."""
    out = []
    if not src.is_dir():
        return out
    for d in sorted(p for p in [src, *src.rglob("*")] if p.is_dir()):
        files = [os.path.relpath(f, HERE) for f in sorted(d.iterdir()) if f.is_file()]
        if files:
            out.append((f"share/{PACKAGE}/{dest}/{d.relative_to(src)}".rstrip("/."), files))
    return out


# one executable per node module: robogesture_nodes/<name>_node.py -> lib/robogesture_nodes/<name>
NODES = sorted(p.stem[: -len("_node")] for p in (Path(__file__).parent / PACKAGE).glob("*_node.py"))

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    # the committed robot description (robogesture.sim.description / .urdf generate it from robot.yaml)
    package_data={"robogesture.sim": ["description/*.xml", "description/*.urdf"]},
    include_package_data=True,
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        # the URDF where ROS tools look for a description (robot_state_publisher, RViz launch files)
        (f"share/{PACKAGE}/description", ["robogesture/sim/description/g1_brainco.urdf"]),
        # ros2 launch robogesture_nodes robogesture.launch.py profile:=sim (the profiles of config/graph.yaml)
        (f"share/{PACKAGE}/launch", ["launch/robogesture.launch.py"]),
        # only from inside this package: the repository's top-level config/ and models/ are
        # symlinks to these two folders
        *tree(HERE / "config", "config"),
        *tree(HERE / "models", "models"),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="RoboGesture developers",
    maintainer_email="dev@robogesture.org",
    description="RoboGesture pipeline stages, nodes and CLI",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "robogesture = robogesture.cli:main",
            *[f"{n} = robogesture_nodes.{n}_node:main" for n in NODES],
        ],
    },
)
