<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>catapult_twin</name>
  <version>0.1.0</version>
  <description>Digital twin of a pneumatic UAV catapult (Khrulev 2023): real-time simulation node, MAVLink link, MCAP launch logs and replay.</description>
  <maintainer email="catapult-twin@example.com">catapult_twin developers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS packages (Jazzy): the ones the code imports -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosidl_parser</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- rosdep keys (rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-pymavlink-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <!-- No key of their own: mcap, lz4 and zstandard. The mcap-ros2-support key installs it with
       pip, and pip brings mcap with it and mcap's compressors lz4 and zstandard (Debian also has
       python3-lz4 and python3-zstandard).
       Optional (the studies' Dask clusters, Sobol indices and Parquet output; setup.py extras "studies"):
       dask, distributed, SALib, pyarrow. ROS's rosdep base (rosdep/python.yaml) has no key for any
       of them, so none is declared here (an unknown key breaks `rosdep install`); install them with
       `pip install 'catapult_twin[studies]'` (requirements.txt pins them for make test). Debian has
       python3-dask and python3-distributed, should keys be added upstream.
       A double hyphen is not allowed inside an XML comment: write option names without it. -->

  <test_depend>python3-pytest</test_depend>
  <!-- Test-only, pinned in requirements.txt: pytest-timeout (the per-test timeout of pytest.ini),
       pytest-xdist (the suite on both cores), mavsdk (the ground-station flow tests). No rosdep
       key is declared for them here: none was confirmed in rosdep/python.yaml, and an unknown key
       breaks `rosdep install`; Debian packages python3-pytest-timeout and python3-pytest-xdist. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
