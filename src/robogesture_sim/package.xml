<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>robogesture_sim</name>
  <version>0.1.0</version>
  <description>MuJoCo stand-in for the Unitree G1 upper body with BrainCo hands: the sim node (the MJCF description, sim stage and offscreen rendering are in the robogesture library of robogesture_nodes).</description>
  <maintainer email="dev@robogesture.org">RoboGesture developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS packages -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>robogesture_msgs</exec_depend>
  <exec_depend>robogesture_nodes</exec_depend>

  <!-- The sim node is a thin adapter around robogesture.sim.stage (library of robogesture_nodes):
       the MuJoCo, numpy and rendering dependencies are declared there. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
