cmake_minimum_required(VERSION 3.10)
project(marvis_tracking)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(catkin REQUIRED COMPONENTS roscpp nodelet sensor_msgs geometry_msgs image_transport
  camera_info_manager camera_calibration_parsers cv_bridge rosbag tf2 tf2_ros tf2_eigen message_filters marvis_msgs visualization_msgs diagnostic_updater std_srvs dynamic_reconfigure)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs objdetect calib3d)
find_package(OpenMP REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(yaml-cpp REQUIRED)  # calibration files checked before camera_info_manager reads them
find_package(PkgConfig REQUIRED)
pkg_check_modules(OPENNI2 REQUIRED libopenni2)

# The shared test data lies beside the project's root (../shared/data).
get_filename_component(_pkg_real "${CMAKE_CURRENT_SOURCE_DIR}" REALPATH)
get_filename_component(MARVIS_ROOT "${_pkg_real}/../.." ABSOLUTE)
# The shared data (tools/catkin.sh passes where tools/data_dir.sh finds it).
if(NOT MARVIS_SHARED_DATA)
  set(MARVIS_SHARED_DATA "${MARVIS_ROOT}/../shared/data")
endif()

generate_dynamic_reconfigure_options(cfg/FaceSegmentation.cfg cfg/KinfuTracker.cfg)

# The library is static: its users also link OpenCV (DEPENDS), OpenNI2 and OpenMP (the extras).
catkin_package(
  INCLUDE_DIRS include ${EIGEN3_INCLUDE_DIR}
  LIBRARIES marvis_tracking
  CATKIN_DEPENDS roscpp nodelet sensor_msgs geometry_msgs image_transport camera_info_manager
                 cv_bridge tf2 tf2_ros tf2_eigen message_filters marvis_msgs visualization_msgs std_srvs
                 dynamic_reconfigure
  DEPENDS OpenCV
  CFG_EXTRAS marvis_tracking-extras.cmake)

# --- ROS-free algorithm library ---------------------------------------------------------
# Static, so that a tool links only the parts it uses (the recording generator's cache key
# hashes its binary: unrelated tracking code must not invalidate the recordings).
# catkin's include paths for every target: the library's headers use marvis_msgs' ROS-free
# camera model (marvis_msgs/pinhole_camera.h); the nodelets and message tests use ROS.
include_directories(SYSTEM ${catkin_INCLUDE_DIRS})

add_library(marvis_tracking STATIC
  src/lib/face_detector.cpp
  src/lib/depth_preprocessing.cpp
  src/lib/tsdf_volume.cpp
  src/lib/marching_cubes.cpp
  src/lib/surface_splatting.cpp
  src/lib/icp.cpp
  src/lib/kinfu_tracker.cpp
  src/lib/face_segmentation.cpp
  src/lib/head_pose_estimator.cpp
  src/lib/capture_config.cpp
  src/lib/device_id.cpp
  src/lib/camera_intrinsics.cpp
  src/lib/rectification.cpp
  src/lib/depth_pattern.cpp
  src/lib/camera_tf_layout.cpp
  src/lib/frame_pairer.cpp
  src/lib/frame_conversion.cpp
  src/lib/openni2_device.cpp
)
target_include_directories(marvis_tracking PUBLIC include ${EIGEN3_INCLUDE_DIR})
# OpenNI2 stays private: openni2_device.hpp hides it, so users need not see its headers.
target_include_directories(marvis_tracking PRIVATE ${OPENNI2_INCLUDE_DIRS})
set_target_properties(marvis_tracking PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Math without errno: sqrt stays one instruction, and loops that take it can be vectorised.
target_compile_options(marvis_tracking PRIVATE -fno-math-errno)
# The per-pixel filters select with comparisons (a missing neighbour counts 0); without FP
# traps GCC may turn those selects into SIMD blends, and without errno (which nothing here
# reads) a square root is one instruction instead of a branch to libm. Only this file: the
# recording generator links other objects of the library, and its cache key hashes its binary.
set_source_files_properties(src/lib/depth_preprocessing.cpp PROPERTIES COMPILE_OPTIONS
                            "-fno-trapping-math;-fno-math-errno")
target_link_libraries(marvis_tracking ${OpenCV_LIBS} ${OPENNI2_LINK_LIBRARIES} OpenMP::OpenMP_CXX yaml-cpp)

# --- nodelets: adapt ROS topics, parameters and tf to the library -----------------------
add_library(marvis_tracking_nodelets
  src/nodelets/depth_capture_nodelet.cpp
  src/nodelets/face_segmentation_nodelet.cpp
  src/nodelets/rectify_nodelet.cpp
)
target_link_libraries(marvis_tracking_nodelets marvis_tracking ${catkin_LIBRARIES})
add_dependencies(marvis_tracking_nodelets ${catkin_EXPORTED_TARGETS} ${PROJECT_NAME}_gencfg)
# The tracker alone, with only the libraries it calls (--as-needed): respawned in its own
# process it must track again within 1 s, and cv_bridge's imgcodecs (GDAL and a hundred more
# libraries) took 0.1-0.3 s of that to load.
add_library(marvis_kinfu_tracker_nodelet src/nodelets/kinfu_tracker_nodelet.cpp)
set_property(TARGET marvis_kinfu_tracker_nodelet APPEND_STRING PROPERTY LINK_FLAGS " -Wl,--as-needed")
target_link_libraries(marvis_kinfu_tracker_nodelet marvis_tracking ${catkin_LIBRARIES})
add_dependencies(marvis_kinfu_tracker_nodelet ${catkin_EXPORTED_TARGETS} ${PROJECT_NAME}_gencfg)

# --- tools ------------------------------------------------------------------------------
# The depth sensor's fixed pattern from a recording of a flat wall (depth_pattern.hpp).
add_executable(calibrate_depth_pattern src/tools/calibrate_depth_pattern.cpp)
target_link_libraries(calibrate_depth_pattern marvis_tracking ${catkin_LIBRARIES})

# --- unit tests (GoogleTest, no ROS) ----------------------------------------------------
# Fuzz targets (marvis_msgs/fuzz_target.h): regression tests in make test, libFuzzer in make fuzz.
marvis_add_fuzz_target(fuzz_image_msg test/fuzz/fuzz_image_msg.cpp LIBRARIES ${catkin_LIBRARIES} ${OpenCV_LIBS})
marvis_add_fuzz_target(fuzz_camera_info test/fuzz/fuzz_camera_info.cpp LIBRARIES marvis_tracking ${catkin_LIBRARIES})
marvis_add_fuzz_target(fuzz_calibration_yaml test/fuzz/fuzz_calibration_yaml.cpp
  LIBRARIES marvis_tracking ${catkin_LIBRARIES})
marvis_add_fuzz_target(fuzz_tsdf_model test/fuzz/fuzz_tsdf_model.cpp LIBRARIES marvis_tracking)
marvis_add_fuzz_target(fuzz_depth_pattern test/fuzz/fuzz_depth_pattern.cpp LIBRARIES marvis_tracking)

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_depth_preprocessing test/test_depth_preprocessing.cpp)
  target_link_libraries(test_depth_preprocessing marvis_tracking gtest_main)
  catkin_add_gtest(test_depth_pattern test/test_depth_pattern.cpp)
  target_link_libraries(test_depth_pattern marvis_tracking gtest_main)
  catkin_add_gtest(test_fusion test/test_fusion.cpp)
  target_link_libraries(test_fusion marvis_tracking gtest_main)
  catkin_add_gtest(test_kinfu_tracker test/test_kinfu_tracker.cpp)
  target_link_libraries(test_kinfu_tracker marvis_tracking gtest_main)
  catkin_add_gtest(test_head_pose_estimator test/test_head_pose_estimator.cpp)
  target_link_libraries(test_head_pose_estimator marvis_tracking gtest_main)
  catkin_add_gtest(test_face_detector test/test_face_detector.cpp)
  target_compile_definitions(test_face_detector PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}")
  target_link_libraries(test_face_detector marvis_tracking gtest_main)
  catkin_add_gtest(test_face_segmentation test/test_face_segmentation.cpp)
  target_link_libraries(test_face_segmentation marvis_tracking gtest_main)

  catkin_add_gtest(test_capture_logic
    test/test_capture_config.cpp
    test/test_device_id.cpp
    test/test_camera_intrinsics.cpp
    test/test_rectification.cpp
    test/test_camera_tf_layout.cpp
    test/test_frame_pairer.cpp
    test/test_frame_conversion.cpp)
  target_link_libraries(test_capture_logic marvis_tracking gtest_main)

  # The depth conversions of every nodelet at the topic boundary (REP 118).
  catkin_add_gtest(test_depth_image test/test_depth_image.cpp)
  target_link_libraries(test_depth_image ${catkin_LIBRARIES} ${OpenCV_LIBS} gtest_main)
  # Saved files survive a failed save (marvis_msgs/atomic_file.h).
  catkin_add_gtest(test_atomic_file test/test_atomic_file.cpp)
  target_link_libraries(test_atomic_file gtest_main)
  # camera_info -> the one camera model (marvis_msgs/camera_info.h, pinhole_camera.h).
  catkin_add_gtest(test_camera_info test/test_camera_info.cpp)
  target_link_libraries(test_camera_info ${catkin_LIBRARIES} gtest_main)

  # The real OpenNI2 runtime without hardware: the error paths of a machine with no camera.
  catkin_add_gtest(test_openni2_device test/test_openni2_device.cpp)
  target_include_directories(test_openni2_device PRIVATE ${OPENNI2_INCLUDE_DIRS})
  target_link_libraries(test_openni2_device marvis_tracking ${OPENNI2_LINK_LIBRARIES} gtest_main)

  # The nodelet in a manager, no camera attached (python3 test script, see the .test file).
  find_package(rostest REQUIRED)
  add_rostest(test/depth_capture_no_device.test DEPENDENCIES marvis_tracking_nodelets marvis_kinfu_tracker_nodelet)
  add_rostest(test/tracking_bad_input.test ARGS root:=${MARVIS_ROOT} DEPENDENCIES marvis_tracking_nodelets marvis_kinfu_tracker_nodelet)
  add_rostest(test/tracking_replay.test ARGS root:=${MARVIS_ROOT} DEPENDENCIES marvis_tracking_nodelets marvis_kinfu_tracker_nodelet)
endif()

install(TARGETS calibrate_depth_pattern RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS marvis_tracking marvis_tracking_nodelets marvis_kinfu_tracker_nodelet
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/ DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION})
install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
