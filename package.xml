<?xml version="1.0"?>
<package format="3">
  <name>ncs_testbed</name>
  <version>0.1.0</version>
  <description>
    Testbed for networked control with time delay: a simulated DC motor, a PI speed controller
    and delay relays as separate rclpy nodes, with the exact analytic delay margin to compare.
  </description>
  <maintainer email="maintainers@ncs-testbed.invalid">ncs_testbed maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rosidl_parser</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <!-- The MCAP readers and writers have no rosdep key in rosdistro (mcap_vendor is the C++
       library): install them from PyPI, as requirements.txt pins them.
       no rosdep key: mcap (PyPI mcap)
       no rosdep key: mcap_ros2 (PyPI mcap-ros2-support) -->
  <!-- Sweeps on a cluster import dask.distributed, pinned in requirements.txt with dask: the
       cluster's workers must all run the same version, which a system package does not fix.
       no rosdep key: distributed (PyPI distributed, with dask) -->
  <!-- python-control converts transfer functions to and from its own objects (imported only
       when asked) and is the benchmark's comparison; rosdistro has no key for it.
       no rosdep key: control (PyPI control) -->

  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
