<?xml version="1.0"?>
<package format="2">
  <name>marvis_sim</name>
  <version>0.1.0</version>
  <description>MARVIS simulated sensor: ground-truth RGB-D and light-probe recordings of real CT/MRI heads (Kinect v1 noise model), written as rosbags, and the tools to check and export them.</description>
  <maintainer email="dev@marvis.invalid">MARVIS developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>marvis_render</depend>
  <depend>marvis_lighting</depend>
  <depend>marvis_tracking</depend>
  <depend>roscpp</depend>
  <depend>rosbag</depend>
  <depend>rosbag_storage</depend>
  <depend>cv_bridge</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>tf2_msgs</depend>
  <depend>tf2_ros</depend>
  <depend>image_transport</depend>
  <depend>message_filters</depend>
  <depend>marvis_msgs</depend>
  <depend>libopencv-dev</depend>
  <depend>roslib</depend>
  <depend>tf2_eigen</depend>
  <depend>nodelet</depend>
  <depend>pluginlib</depend>
  <build_depend>libopencv-contrib-dev</build_depend>  <!-- FastICPOdometry (opencv_rgbd), a peer in bench_tracking and bench_tracking_peers -->
  <build_depend>libopen3d-dev</build_depend>  <!-- Open3D, a peer in bench_tracking_peers -->
  <test_depend>rostest</test_depend>
  <test_depend>diagnostic_msgs</test_depend>  <!-- the rostests read /diagnostics -->
  <test_depend>rosgraph_msgs</test_depend>  <!-- bad_parameters reads /rosout -->
  <test_depend>roslaunch</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>rospy</test_depend>
  <test_depend>rosgraph</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-opencv</test_depend>
  <test_depend>libgdcm-dev</test_depend>  <!-- make_identified_series (the privacy test) -->
  <export>
    <nodelet plugin="${prefix}/nodelet_plugins.xml"/>
  </export>
</package>
