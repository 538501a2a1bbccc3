<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>catapult_twin</name>
  <version>0.1.0</version>
  <description>Digital twin of a pneumatic UAV catapult (Khrulev 2023): real-time simulation node, MAVLink link, MCAP launch logs and replay.</description>
  <maintainer email="catapult-twin@example.com">catapult_twin developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-pymavlink</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <exec_depend>python3-mcap-ros2-support</exec_depend>
  <exec_depend>python3-lz4</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <!-- Optional (the studies' --dask, --sobol and Parquet output; setup.py extras "studies"):
       dask, distributed, SALib, pyarrow. ROS's rosdep base (rosdep/python.yaml) has no key for any
       of them, so none is declared here (an unknown key breaks `rosdep install`); install them with
       `pip install 'catapult_twin[studies]'` (requirements.txt pins them for make test). Debian has
       python3-dask and python3-distributed, should keys be added upstream. -->

  <test_depend>python3-pytest</test_depend>
  <!-- Test only: mavsdk (the native MAVSDK binding, pinned in requirements.txt; the ground-station
       end-to-end test). rosdep has no key for it, so it is not declared; pip install mavsdk. -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
