cmake_minimum_required(VERSION 3.10)
project(marvis_bringup)
find_package(catkin REQUIRED)
catkin_package()

# launch/ and rviz/ are links to the repository's top-level folders (the layout keeps them
# there); the launch files find each other and the rviz file by $(find marvis_bringup), so
# they work from the source, devel and install spaces alike.
# (Installed file by file: install(DIRECTORY) would copy the links themselves.)
file(GLOB launch_files CONFIGURE_DEPENDS launch/*.launch)
file(GLOB rviz_files CONFIGURE_DEPENDS rviz/*.rviz)
install(FILES ${launch_files} DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/launch)
install(FILES ${rviz_files} DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/rviz)
