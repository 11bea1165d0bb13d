<?xml version="1.0"?>
<package format="2">
  <name>marvis_render</name>
  <version>0.1.0</version>
  <description>MARVIS rendering: medical volume loading, volume ray casting (iso-surface, DVR, ...), registration and focus+context compositing.</description>
  <maintainer email="dev@marvis.invalid">MARVIS developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>eigen</build_depend>
  <build_depend>zlib</build_depend>
  <build_depend>nanoflann</build_depend>
  <depend>marvis_lighting</depend>
  <depend>roscpp</depend>
  <depend>roslib</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <depend>sensor_msgs</depend>
  <depend>image_transport</depend>
  <depend>cv_bridge</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_eigen</depend>
  <depend>marvis_msgs</depend>
  <depend>dynamic_reconfigure</depend>
  <depend>interactive_markers</depend>
  <depend>visualization_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>std_srvs</depend>
  <exec_depend>zlib</exec_depend>
  <test_depend>rosunit</test_depend>
  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
