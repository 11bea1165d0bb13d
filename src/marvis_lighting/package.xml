<?xml version="1.0"?>
<package format="2">
  <name>marvis_lighting</name>
  <version>0.1.0</version>
  <description>MARVIS lighting: environment maps, mirror-ball light probes and spherical-harmonics lighting estimation.</description>
  <maintainer email="dev@marvis.invalid">MARVIS developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>eigen</build_depend>
  <depend>libopencv-dev</depend>
  <test_depend>rosunit</test_depend>
</package>
