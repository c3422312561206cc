"""ament_python package: the MuJoCo sim node (the description, renderer and sim stage are in the
robogesture library of robogesture_nodes, which this package depends on)."""

from setuptools import find_packages, setup

PACKAGE = "robogesture_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="RoboGesture developers",
    maintainer_email="dev@robogesture.org",
    description="MuJoCo G1 + BrainCo sim node for RoboGesture",
    license="Apache-2.0",
    entry_points={"console_scripts": ["sim = robogesture_sim.sim_node:main"]},
)
