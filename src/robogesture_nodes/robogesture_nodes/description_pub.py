"""/robot_description: the URDF of the model we drive, latched, for robot_state_publisher and RViz.

The sim node and the g1 bridge each call :func:`publish_robot_description` once in their
constructor: the URDF text (``robogesture/sim/description/g1_brainco.urdf``, generated from
robot.yaml by ``python -m robogesture.sim.urdf --write``) goes out as one ``std_msgs/String``, and
the node keeps the returned publisher so that late subscribers still get it. Its joint names are
``<config name>_joint``, those of /joint_states plus the ``_joint`` suffix (Unitree's convention).

QoS (``common.QOS_ROBOT_DESCRIPTION``): reliable, keep_last 1, transient_local, as robot_state_publisher
publishes and reads it. Fast DDS does not always hand a transient_local sample to a late-joining
reader (eProsima/Fast-DDS#3822: a few per cent of joins), so the text is also
published again whenever a new subscriber matches: a reader may get it twice, never not at all.
"""

from __future__ import annotations

from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.publisher import Publisher
from std_msgs.msg import String

from robogesture.sim.urdf import urdf_path
from robogesture_nodes.common import QOS_ROBOT_DESCRIPTION

TOPIC = "/robot_description"
URDF_NAME = "g1_brainco.urdf"


def robot_description_path() -> Path:
    """The installed share/robogesture_nodes/description URDF (where ROS tools look for it), else
    the committed one next to its generator (robogesture.sim.urdf, running from the source tree)."""
    try:
        path = Path(get_package_share_directory("robogesture_nodes")) / "description" / URDF_NAME
        if path.is_file():
            return path
    except (PackageNotFoundError, ValueError):
        pass
    return urdf_path()


def publish_robot_description(node: Node) -> Publisher:
    """Publish the URDF latched on /robot_description (and again on each new match); keep the
    returned publisher alive.

    A missing or unreadable URDF is logged as an error and nothing is published: the topic is for
    tools, never a reason for the sim or the bridge not to start.
    """
    path = robot_description_path()
    try:
        msg = String(data=path.read_text())
    except OSError as exc:
        node.get_logger().error(f"{TOPIC}: cannot read {path} ({exc}); not published")
        return node.create_publisher(String, TOPIC, QOS_ROBOT_DESCRIPTION)

    def on_matched(status) -> None:  # a new reader: send it again (transient_local's history can miss it)
        if status.current_count_change > 0:
            pub.publish(msg)

    pub = node.create_publisher(
        String, TOPIC, QOS_ROBOT_DESCRIPTION, event_callbacks=PublisherEventCallbacks(matched=on_matched)
    )
    pub.publish(msg)
    node.get_logger().info(f"{TOPIC}: {path} ({len(msg.data)} bytes, latched, and again to each new reader)")
    return pub
