"""RoboGesture: real-time semantic-aligned co-speech gestures for the Unitree G1 + BrainCo hands.

The ``robogesture`` package is the ROS-free library: every pipeline stage is a plain Python class
(numpy / torch / mujoco / osqp). The ``robogesture_nodes`` package holds the thin rclpy adapters.
"""

__version__ = "0.1.0"
