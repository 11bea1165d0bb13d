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
  <depend>marvis_lighting</depend>
  <exec_depend>zlib</exec_depend>
  <test_depend>rosunit</test_depend>
</package>
