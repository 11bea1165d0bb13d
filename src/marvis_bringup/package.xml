<?xml version="1.0"?>
<package format="2">
  <name>marvis_bringup</name>
  <version>0.1.0</version>
  <description>MARVIS launch files and rviz configuration (kept in the repository's top-level launch/ and rviz/),
    installed so that `roslaunch marvis_bringup demo.launch` works from any workspace.</description>
  <maintainer email="dev@marvis.invalid">MARVIS developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <!-- What the launch files start -->
  <exec_depend>marvis_tracking</exec_depend>
  <exec_depend>marvis_render</exec_depend>
  <exec_depend>marvis_lighting</exec_depend>
  <exec_depend>marvis_sim</exec_depend>
  <exec_depend>nodelet</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>rviz</exec_depend>
</package>
