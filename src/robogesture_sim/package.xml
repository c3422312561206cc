<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>robogesture_sim</name>
  <version>0.1.0</version>
  <description>MuJoCo stand-in for the Unitree G1 upper body with BrainCo hands: robot description (MJCF), sim node, offscreen rendering.</description>
  <maintainer email="dev@robogesture.org">RoboGesture developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS packages -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>robogesture_msgs</exec_depend>

  <!-- Python dependencies with a rosdep key (ros/rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-imageio</exec_depend>
  <exec_depend>python3-soundfile</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- Without a usable rosdep key, from requirements.txt (the source of truth for versions):
       mujoco==3.3.7 (python3-mujoco-pip would install an unpinned mujoco; the committed MJCF and
       the tests are checked against 3.3.7) and imageio-ffmpeg. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
