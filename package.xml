<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>piperack</name>
  <version>0.1.0</version>
  <description>Pipe-rack inspection with a wheeled mobile manipulator: MPC stabilisation of a rover on a pipe,
    hybrid motion/force control of a 21-joint snake-like arm, offline E-E planning, a PyBullet plant,
    a Zenoh monitoring bridge and rosbag2 recording.</description>
  <maintainer email="maintainers@piperack.invalid">piperack developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <!-- From PyPI (no rosdep keys): pybullet, osqp, rosbags, eclipse-zenoh, casadi, distributed, pyarrow;
       setup.cfg install_requires and requirements.lock list them. -->
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
