<?xml version="1.0"?>
<package format="2">
  <name>marvis_downstream</name>
  <version>0.0.1</version>
  <description>A lab's own package built against an installed MARVIS (make check-install): it uses
    marvis_msgs' messages and marvis_render's volume reader, and starts MARVIS's demo.launch.</description>
  <maintainer email="dev@marvis.invalid">MARVIS developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <depend>roscpp</depend>
  <depend>marvis_msgs</depend>
  <depend>marvis_render</depend>
  <exec_depend>marvis_bringup</exec_depend>
</package>
