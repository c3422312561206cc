"""ROS-free MuJoCo side of the library: the robot description generated from config/robot.yaml
(MJCF ``description``, URDF ``urdf``, both committed under ``description/``), the offscreen
``render``-er and the sim ``stage``. The sim node (package robogesture_sim) is a thin adapter
around :class:`robogesture.sim.stage.SimStage`; the library never imports robogesture_sim.
"""
