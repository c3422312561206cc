"""The G1 bridge stage (ROS-free): joint commands in, per-joint PD targets out.

- :mod:`.interpolation`: stamped command frames -> target at control time ``t``;
- :mod:`.limiter`: position limits and the gesture caps (velocity, acceleration) at the control rate;
- :mod:`.watchdog`: ACTIVE / HOLD / RAMP_TO_REST / REST / ESTOP state machine;
- :mod:`.estop_latch`: the e-stop remembered on disk (a restarted bridge starts stopped);
- :mod:`.bridge`: :class:`G1Bridge`, the stage combining them (``command``, ``tick``);
- :mod:`.unitree`: the real robot's backend (LowCmd_ on ``rt/arm_sdk``, BrainCo hands), CRC;
- :mod:`.runner`: :class:`~.runner.BridgeRunner`, the node's logic around the stage (backend, measured
  pose, e-stop latch and re-arm, the unitree arms, diagnostics); imported on its own (it reads the
  node's parameter class).

The ROS adapter is ``robogesture_nodes.g1_bridge_node``; docs/BRIDGE.md describes the whole.
"""

from robogesture.bridge.bridge import BridgeConfig, G1Bridge, GravityCompensation, MotorTargets, move_duration
from robogesture.bridge.estop_latch import EStopLatch
from robogesture.bridge.interpolation import CommandBuffer
from robogesture.bridge.limiter import Limiter
from robogesture.bridge.watchdog import State, Watchdog

__all__ = [
    "BridgeConfig",
    "CommandBuffer",
    "EStopLatch",
    "G1Bridge",
    "GravityCompensation",
    "Limiter",
    "MotorTargets",
    "State",
    "Watchdog",
    "move_duration",
]
