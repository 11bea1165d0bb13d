cmake_minimum_required(VERSION 3.10)
project(marvis_lighting)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(catkin REQUIRED COMPONENTS roscpp nodelet pluginlib sensor_msgs image_transport cv_bridge tf2_ros marvis_msgs
  camera_info_manager diagnostic_updater)
find_package(Eigen3 REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio photo)
find_package(OpenMP REQUIRED)

get_filename_component(_pkg_real "${CMAKE_CURRENT_SOURCE_DIR}" REALPATH)
get_filename_component(MARVIS_ROOT "${_pkg_real}/../.." ABSOLUTE)
# The shared data (tools/catkin.sh passes where tools/data_dir.sh finds it).
if(NOT MARVIS_SHARED_DATA)
  set(MARVIS_SHARED_DATA "${MARVIS_ROOT}/../shared/data")
endif()

# The library is static: its users also link what it links (OpenCV by DEPENDS, OpenMP by the extras).
catkin_package(INCLUDE_DIRS include ${EIGEN3_INCLUDE_DIR} LIBRARIES marvis_lighting
  CATKIN_DEPENDS roscpp nodelet sensor_msgs image_transport cv_bridge tf2_ros marvis_msgs camera_info_manager
  DEPENDS OpenCV
  CFG_EXTRAS marvis_lighting-extras.cmake)

# catkin's include paths for every target: the library's headers use marvis_msgs' ROS-free
# camera model (marvis_msgs/pinhole_camera.h); the nodelets use ROS.
include_directories(${catkin_INCLUDE_DIRS})

# --- ROS-free library: SH basis, environment maps, mirror-ball probes -------------------
add_library(marvis_lighting STATIC
  src/lib/spherical_harmonics.cpp
  src/lib/environment_map.cpp
  src/lib/mirror_ball.cpp
  src/lib/light_probe.cpp
  src/lib/ball_detector.cpp
  src/lib/probe_estimator.cpp
  src/lib/perspective_probe.cpp
  src/lib/video_source.cpp
  src/lib/hdr_bracket.cpp
  src/lib/face_lighting.cpp
)
set_target_properties(marvis_lighting PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(marvis_lighting PUBLIC include ${EIGEN3_INCLUDE_DIR})
target_link_libraries(marvis_lighting ${OpenCV_LIBS} OpenMP::OpenMP_CXX)

# Fuzz targets (marvis_msgs/fuzz_target.h): regression tests in make test, libFuzzer in make fuzz.
marvis_add_fuzz_target(fuzz_environment_map test/fuzz/fuzz_environment_map.cpp LIBRARIES marvis_lighting
  SEEDS ${MARVIS_SHARED_DATA}/probes)
marvis_add_fuzz_target(fuzz_response_curve test/fuzz/fuzz_response_curve.cpp LIBRARIES marvis_lighting)
marvis_add_fuzz_target(fuzz_sh_msg test/fuzz/fuzz_sh_msg.cpp LIBRARIES marvis_lighting ${catkin_LIBRARIES})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_spherical_harmonics test/test_spherical_harmonics.cpp)
  target_compile_definitions(test_spherical_harmonics PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}")
  target_link_libraries(test_spherical_harmonics marvis_lighting gtest_main)
  catkin_add_gtest(test_light_probe test/test_light_probe.cpp)
  target_compile_definitions(test_light_probe PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}")
  target_link_libraries(test_light_probe marvis_lighting gtest_main)
  catkin_add_gtest(test_probe_raytracer test/test_probe_raytracer.cpp)
  target_link_libraries(test_probe_raytracer marvis_lighting marvis_lighting_probe_rt gtest_main)
  catkin_add_gtest(test_hdr_bracket test/test_hdr_bracket.cpp)
  target_link_libraries(test_hdr_bracket marvis_lighting gtest_main)
  catkin_add_gtest(test_face_lighting test/test_face_lighting.cpp)
  target_link_libraries(test_face_lighting marvis_lighting gtest_main)
  catkin_add_gtest(test_video_source test/test_video_source.cpp)
  target_link_libraries(test_video_source marvis_lighting gtest_main)
  # The message conversions of the ROS side (sh_conversions.h).
  catkin_add_gtest(test_sh_conversions test/test_sh_conversions.cpp)
  add_dependencies(test_sh_conversions ${catkin_EXPORTED_TARGETS})
  target_link_libraries(test_sh_conversions marvis_lighting ${catkin_LIBRARIES} gtest_main)
  find_package(rostest REQUIRED)
  add_rostest(test/light_probe_sh_bad_input.test)
  add_rostest(test/probe_camera_file.test)
  add_rostest(test/probe_camera_bracket.test)
  add_rostest(test/light_probe_sh_replay.test ARGS root:=${MARVIS_ROOT})
  add_rostest(test/light_probe_sh_bracket.test ARGS root:=${MARVIS_ROOT})
endif()

install(TARGETS marvis_lighting
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/ DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION})

# --- nodelet: adapts topics, parameters and tf to the library --------------------------
add_library(marvis_lighting_nodelets src/nodelets/light_probe_sh_nodelet.cpp src/nodelets/probe_camera_nodelet.cpp
  src/nodelets/face_lighting_nodelet.cpp)
target_link_libraries(marvis_lighting_nodelets marvis_lighting ${catkin_LIBRARIES})
add_dependencies(marvis_lighting_nodelets ${catkin_EXPORTED_TARGETS})
install(TARGETS marvis_lighting_nodelets LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

# --- benchmark (make bench-lighting) ----------------------------------------------------
# The independent probe renderer and reference SH: for the bench and the tests only, so that
# the estimator's library cannot depend on them.
add_library(marvis_lighting_probe_rt STATIC src/tools/probe_raytracer.cpp src/tools/reference_sh.cpp)
target_include_directories(marvis_lighting_probe_rt PUBLIC src/tools ${EIGEN3_INCLUDE_DIR})
target_link_libraries(marvis_lighting_probe_rt ${OpenCV_LIBS} OpenMP::OpenMP_CXX)
add_executable(bench_lighting src/tools/bench_lighting.cpp)
target_link_libraries(bench_lighting marvis_lighting marvis_lighting_probe_rt)
install(TARGETS bench_lighting RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
