<?xml version="1.0"?>
<package format="2">
  <name>marvis_tracking</name>
  <version>0.1.0</version>
  <description>MARVIS tracking: RGB-D capture (OpenNI2), face segmentation, KinectFusion reference model and ICP head tracking.</description>
  <maintainer email="dev@marvis.invalid">MARVIS developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>roscpp</depend>
  <depend>nodelet</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>image_transport</depend>
  <depend>camera_info_manager</depend>
  <depend>cv_bridge</depend>
  <depend>rosbag</depend>  <!-- calibrate_depth_pattern reads a recording; replay.launch -->
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_eigen</depend>
  <depend>message_filters</depend>
  <depend>marvis_msgs</depend>
  <depend>std_srvs</depend>  <!-- ~reset, ~finish_reconstruction -->
  <depend>dynamic_reconfigure</depend>  <!-- cfg/*.cfg -->
  <depend>diagnostic_updater</depend>  <!-- every nodelet on /diagnostics -->
  <depend>visualization_msgs</depend>
  <depend>libopenni2-dev</depend>
  <depend>yaml-cpp</depend>  <!-- calibration files checked before camera_info_manager reads them -->
  <depend>eigen</depend>  <!-- in its exported include path -->
  <exec_depend>opencv-data</exec_depend>  <!-- the face detector's Haar cascade -->
  <depend>libopencv-dev</depend>
  <test_depend>camera_calibration_parsers</test_depend>  <!-- the calibration files' fuzz target -->
  <test_depend>rostest</test_depend>
  <test_depend>diagnostic_msgs</test_depend>  <!-- the rostests read /diagnostics -->
  <test_depend>rosunit</test_depend>
  <test_depend>rospy</test_depend>
  <test_depend>rosnode</test_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>python3-numpy</test_depend>
  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
