<?xml version="1.0"?>
<package format="2">
  <name>marvis_render</name>
  <version>0.1.0</version>
  <description>MARVIS rendering: medical volume loading, volume ray casting (iso-surface, DVR, ...), registration and focus+context compositing.</description>
  <maintainer email="dev@marvis.invalid">MARVIS developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>eigen</depend>  <!-- in its exported include path -->
  <depend>zlib</depend>
  <build_depend>nanoflann</build_depend>
  <depend>libopencv-dev</depend>
  <depend>libinsighttoolkit5-dev</depend>  <!-- volume reading (marvis_volume_io) -->
  <depend>libgdcm-dev</depend>
  <depend>libvtk9-dev</depend>  <!-- the VTK reference of bench_render and test_vtk_comparison -->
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
  <depend>diagnostic_updater</depend>  <!-- every nodelet on /diagnostics -->
  <depend>dynamic_reconfigure</depend>
  <depend>interactive_markers</depend>
  <depend>visualization_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>std_srvs</depend>
  <test_depend>rosunit</test_depend>
  <test_depend>rostest</test_depend>
  <test_depend>rospy</test_depend>
  <test_depend>rosbag</test_depend>  <!-- replay.launch -->
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-opencv</test_depend>
  <test_depend>xvfb</test_depend>  <!-- test_vtk_comparison's own display -->
  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
