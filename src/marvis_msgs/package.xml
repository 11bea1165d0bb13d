<?xml version="1.0"?>
<package format="2">
  <name>marvis_msgs</name>
  <version>0.1.0</version>
  <description>Messages and services of MARVIS: spherical-harmonics lighting, tracking status, model services.</description>
  <maintainer email="dev@marvis.invalid">MARVIS developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>  <!-- camera_info.h -->
  <depend>libopencv-dev</depend>  <!-- depth_image.h -->
  <depend>diagnostic_updater</depend>  <!-- stage_diagnostics.h -->
  <depend>image_transport</depend>  <!-- lazy_inputs.h -->
  <depend>roscpp</depend>  <!-- node_params.h, lazy_inputs.h -->
  <depend>cv_bridge</depend>  <!-- image_msg.h -->
  <exec_depend>message_runtime</exec_depend>
</package>
