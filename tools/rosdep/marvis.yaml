# rosdep keys of the system libraries and tools that MARVIS's package.xml files name, for
# Debian (the keys of ROS packages come from Debian's own /usr/share/python3-rosdep2/debian.yaml).
# Where ROS's base.yaml has a key for the library, it is the same key here.
eigen:
  debian: [libeigen3-dev]
zlib:
  debian: [zlib1g-dev]
libopencv-dev:
  debian: [libopencv-dev]
libopencv-contrib-dev:
  debian: [libopencv-contrib-dev]
opencv-data:
  debian: [opencv-data]
libopenni2-dev:
  debian: [libopenni2-dev]
yaml-cpp:
  debian: [libyaml-cpp-dev]
nanoflann:
  debian: [libnanoflann-dev]
libinsighttoolkit5-dev:
  debian: [libinsighttoolkit5-dev]
libgdcm-dev:
  debian: [libgdcm-dev]
libvtk9-dev:
  debian: [libvtk9-dev]
libopen3d-dev:
  debian: [libopen3d-dev]
gtest:
  debian: [googletest, libgtest-dev]
python3-numpy:
  debian: [python3-numpy]
python3-opencv:
  debian: [python3-opencv]
python3-yaml:
  debian: [python3-yaml]
xvfb:
  debian: [xvfb, xauth]
# Overrides of Debian's rules (tools/check_packaging.py reads ours last): MARVIS runs the rviz
# program and builds no rviz plugin, so it needs rviz, not librviz-dev (Qt and OGRE headers).
rviz:
  debian: [rviz]
