"""The sim node's parameters (config/sim.yaml), one dataclass as for the nodes of robogesture.node_params.

Here rather than in robogesture.node_params: the sim node lives in this package, and its physics
limits are those of the library's sim stage (robogesture.sim.stage). Every parameter is read once at
start.
"""

from __future__ import annotations

from dataclasses import dataclass

from robogesture.params import param
from robogesture.sim.stage import DEFAULT_TIMESTEP

__all__ = ["SimParams"]


@dataclass(frozen=True)
class SimParams:
    """sim (config/sim.yaml; docs/BRIDGE.md)."""

    timestep: float = param(
        DEFAULT_TIMESTEP,
        f"s of physics per step (at most {DEFAULT_TIMESTEP:g}: >= 500 Hz)",
        lo=0.0,
        hi=DEFAULT_TIMESTEP,
        lo_open=True,
    )
    publish_every: int = param(2, "physics steps per /joint_states message (2 x 2 ms = 250 Hz)", lo=1)
    max_catchup: float = param(
        0.05, "s of physics one timer callback may run to catch up with the ROS clock", lo=0.0, lo_open=True
    )
    contact_rate: float = param(30.0, "Hz of self-contact checks (robogesture.collision); 0 = off", lo=0.0)
    video_path: str = param("", "non-empty: record the run and write this mp4 on shutdown")
    video_fps: float = param(30.0, "frames per second of the video", lo=0.0, lo_open=True)
    video_size: str = param("640x480", "WIDTHxHEIGHT of the video in pixels")
    video_camera: str = param("front34", "a camera of the MJCF: front34 | front | side | hands")
    robot_config: str = param("", "path of robot.yaml; '' = the project's config/robot.yaml")
    diagnostics_period: float = param(1.0, "s between /diagnostics reports", lo=0.0, lo_open=True)
