<?xml version="1.0"?>
<package format="2">
  <name>marvis_lighting</name>
  <version>0.1.0</version>
  <description>MARVIS lighting: environment maps, mirror-ball light probes and spherical-harmonics lighting estimation (light_probe_sh nodelet).</description>
  <maintainer email="dev@marvis.invalid">MARVIS developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>eigen</depend>  <!-- in its exported include path -->
  <depend>libopencv-dev</depend>
  <depend>roscpp</depend>
  <depend>nodelet</depend>
  <depend>sensor_msgs</depend>
  <depend>image_transport</depend>
  <depend>cv_bridge</depend>
  <depend>tf2_ros</depend>
  <depend>marvis_msgs</depend>
  <depend>diagnostic_updater</depend>  <!-- every nodelet on /diagnostics -->
  <depend>pluginlib</depend>
  <depend>camera_info_manager</depend>
  <test_depend>rosunit</test_depend>
  <test_depend>rostest</test_depend>
  <test_depend>rospy</test_depend>
  <test_depend>rosbag</test_depend>  <!-- replay.launch -->
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-opencv</test_depend>
  <test_depend>python3-yaml</test_depend>
  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
