cmake_minimum_required(VERSION 3.10)
project(marvis_render)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(catkin REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(ZLIB REQUIRED)

get_filename_component(_pkg_real "${CMAKE_CURRENT_SOURCE_DIR}" REALPATH)
get_filename_component(MARVIS_ROOT "${_pkg_real}/../.." ABSOLUTE)
set(MARVIS_SHARED_DATA "${MARVIS_ROOT}/../shared/data")

catkin_package(INCLUDE_DIRS include ${EIGEN3_INCLUDE_DIR} LIBRARIES marvis_render)

# --- ROS-free library: volumes and ray casting ------------------------------------------
add_library(marvis_render STATIC
  src/lib/volume.cpp
  src/lib/volume_io.cpp
  src/lib/iso_surface.cpp
)
set_target_properties(marvis_render PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(marvis_render PUBLIC include ${EIGEN3_INCLUDE_DIR})
target_link_libraries(marvis_render ${ZLIB_LIBRARIES})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_volume_io test/test_volume_io.cpp)
  target_compile_definitions(test_volume_io PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}")
  target_link_libraries(test_volume_io marvis_render gtest_main)
  catkin_add_gtest(test_iso_surface test/test_iso_surface.cpp)
  target_link_libraries(test_iso_surface marvis_render gtest_main)
endif()

install(TARGETS marvis_render
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/ DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION})
