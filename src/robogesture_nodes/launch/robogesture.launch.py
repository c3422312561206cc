"""ros2 launch robogesture_nodes robogesture.launch.py profile:=sim

The node graph of config/graph.yaml for a normal ROS 2 Jazzy install, the launch_ros counterpart of
scripts/graph.sh: the same profiles (sim, robot, converse, bridge, safety), the same per-node params
files from config/ and the profile's NODE:PARAM:=VALUE overrides (robogesture.graph_profiles reads
them, so both starters share one definition).

Checked here for syntax only (python -m py_compile): launch and launch_ros are not installable in
the project's PyPI-wheel venv, so this file has not been run by the project's tests.

Differences from graph.sh, which stays the supervised way to run the graph (docs/GRAPH.md):
- start waves: graph.sh starts the next wave once every node of the previous one reports ready;
  here wave N starts ``wave_delay`` x N seconds after launch (the sim profiles' tokenizer also
  waits for its subscribers, so no audio flows before the stages downstream listen);
- restarts: a node that exits is respawned after ``respawn_delay`` s unless the profile lists it
  under no_restart; graph.sh's heartbeat and hearing checks (a hung or deaf node) are not here.
The sim, converse, bridge and safety profiles start robogesture_sim's sim node: that package depends
on this one (not the other way round), so build and install both (colcon build does).
"""

from __future__ import annotations

import yaml
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, TimerAction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from robogesture.graph_profiles import load_policy, load_profile


def _overrides_for(name: str, overrides: list[str]) -> dict:
    """The profile's ``NODE:PARAM:=VALUE`` overrides of one node as launch parameters (YAML-typed
    values, as ``ros2 run ... -p PARAM:=VALUE`` reads them)."""
    params = {}
    for item in overrides:
        node, _, rest = item.partition(":")
        if node != name:
            continue
        key, _, value = rest.partition(":=")
        params[key] = yaml.safe_load(value)
    return params


def _graph(context, *args, **kwargs):
    """The profile's nodes, each in a timer of its start wave."""
    profile = LaunchConfiguration("profile").perform(context)
    wave_delay = float(LaunchConfiguration("wave_delay").perform(context))
    respawn_delay = float(LaunchConfiguration("respawn_delay").perform(context))
    specs, overrides = load_profile(profile)
    policy = load_policy(profile)
    actions = []
    for spec in specs:
        node = Node(
            package=spec.package,
            executable=spec.executable,
            name=spec.name,
            parameters=[str(spec.params), _overrides_for(spec.name, overrides)],
            respawn=spec.name not in policy.no_restart,
            respawn_delay=respawn_delay,
            output="screen",
        )
        actions.append(TimerAction(period=wave_delay * spec.wave, actions=[node]) if spec.wave else node)
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "profile",
                default_value="sim",
                description="a profile of config/graph.yaml: sim | robot | converse | bridge | safety",
            ),
            DeclareLaunchArgument(
                "wave_delay",
                default_value="8.0",
                description="s between start waves (the model nodes load in the first)",
            ),
            DeclareLaunchArgument(
                "respawn_delay", default_value="2.0", description="s before a node that exited is started again"
            ),
            OpaqueFunction(function=_graph),
        ]
    )
