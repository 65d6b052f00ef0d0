<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hydroelastic_ros</name>
  <version>0.1.0</version>
  <description>Real-time structural state of a slender axisymmetric underwater body: wet modal bases
    (Euler/Timoshenko beam FE coupled to axisymmetric potential-flow added mass), a coupled
    rigid-elastic stepper behind a ROS 2 node, and rosbag2-compatible MCAP recording and replay.</description>
  <maintainer email="maintainers@hydroelastic-ros.invalid">hydroelastic_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the compiled block stepper (plain C99, loaded with ctypes) -->
  <build_depend>python3-dev</build_depend>
  <!-- the live node's native loop (ros/_native_loop.c): compiled against the rcl, rcutils
       and rmw headers and linked to those libraries -->
  <build_depend>rcl</build_depend>
  <build_depend>rcutils</build_depend>
  <build_depend>rmw</build_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl</exec_depend>
  <exec_depend>rcutils</exec_depend>
  <exec_depend>rmw</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
