"""ament_python package: MuJoCo G1 + BrainCo description, sim node and renderer."""

from setuptools import find_packages, setup

PACKAGE = "robogesture_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["description/*.xml", "description/*.urdf"]},
    include_package_data=True,
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        # the URDF where ROS tools look for a description (robot_state_publisher, RViz launch files)
        (f"share/{PACKAGE}/description", [f"{PACKAGE}/description/g1_brainco.urdf"]),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="RoboGesture developers",
    maintainer_email="dev@robogesture.org",
    description="MuJoCo G1 + BrainCo stand-in for RoboGesture",
    license="Apache-2.0",
    entry_points={"console_scripts": ["sim = robogesture_sim.sim_node:main"]},
)
