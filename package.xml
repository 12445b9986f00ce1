<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>predictive_ik</name>
  <version>0.1.0</version>
  <description>
    Online predictive inverse kinematics with task scaling for redundant manipulators
    (Faroni et al., IEEE T-RO 2019): a 1 kHz QP joint command stream, the local baseline,
    a MuJoCo simulation of the paper's 9-dof robot and an evaluation harness.
  </description>
  <maintainer email="predictive-ik@example.com">predictive_ik developers</maintainer>
  <license>BSD-3-Clause</license>

  <!-- ROS packages (requirements.txt: ros-jazzy-rclpy, ros-jazzy-common-interfaces) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rmw_fastrtps_cpp</exec_depend>
  <!-- Python libraries: system packages where rosdep has them, pip keys otherwise
       (test/test_ros_package_xml.py checks this list against requirements.txt) -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-osqp-pip</exec_depend>
  <exec_depend>python3-daqp-pip</exec_depend>
  <exec_depend>python3-numba-pip</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
