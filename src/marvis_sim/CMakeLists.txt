cmake_minimum_required(VERSION 3.10)
project(marvis_sim)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(catkin REQUIRED COMPONENTS marvis_render marvis_lighting marvis_tracking roscpp roslib rosbag
  rosbag_storage cv_bridge sensor_msgs geometry_msgs tf2_msgs tf2_ros tf2_eigen image_transport message_filters marvis_msgs
  nodelet pluginlib)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs objdetect videoio)
find_package(OpenMP REQUIRED)

get_filename_component(_pkg_real "${CMAKE_CURRENT_SOURCE_DIR}" REALPATH)
get_filename_component(MARVIS_ROOT "${_pkg_real}/../.." ABSOLUTE)
# The shared data (tools/catkin.sh passes where tools/data_dir.sh finds it).
if(NOT MARVIS_SHARED_DATA)
  set(MARVIS_SHARED_DATA "${MARVIS_ROOT}/../shared/data")
endif()

catkin_package(INCLUDE_DIRS include LIBRARIES marvis_sim marvis_sim_bag_frames
  CATKIN_DEPENDS marvis_render marvis_lighting marvis_tracking roscpp rosbag rosbag_storage cv_bridge sensor_msgs
  geometry_msgs tf2_msgs tf2_ros tf2_eigen image_transport message_filters marvis_msgs nodelet
  DEPENDS OpenCV)
include_directories(include ${catkin_INCLUDE_DIRS})

# --- ROS-free library: head model, Kinect noise, motion scripts, scene rendering --------
add_library(marvis_sim STATIC
  src/lib/kinect_noise.cpp
  src/lib/head_model.cpp
  src/lib/motion.cpp
  src/lib/scene.cpp
  src/lib/recording.cpp
  src/lib/trajectory_metrics.cpp
  src/lib/ar_metrics.cpp
)
set_target_properties(marvis_sim PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(marvis_sim PUBLIC include)
target_link_libraries(marvis_sim ${catkin_LIBRARIES} ${OpenCV_LIBS} OpenMP::OpenMP_CXX)

# --- recordings as plain frames (rosbag inside, no ROS types in the header) ---------------
add_library(marvis_sim_bag_frames STATIC src/lib/bag_frames.cpp)
set_target_properties(marvis_sim_bag_frames PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(marvis_sim_bag_frames PUBLIC include)
target_link_libraries(marvis_sim_bag_frames ${catkin_LIBRARIES} ${OpenCV_LIBS})

# --- tools (thin ROS adapters) -----------------------------------------------------------
add_executable(generate_recording src/tools/generate_recording.cpp)
target_link_libraries(generate_recording marvis_sim ${catkin_LIBRARIES} ${CMAKE_DL_LIBS})

# Fuzz target (marvis_msgs/fuzz_target.h): a regression test in make test, libFuzzer in make fuzz.
marvis_add_fuzz_target(fuzz_trajectory test/fuzz/fuzz_trajectory.cpp LIBRARIES marvis_sim ${catkin_LIBRARIES})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_kinect_noise test/test_kinect_noise.cpp)
  target_link_libraries(test_kinect_noise marvis_sim gtest_main)
  catkin_add_gtest(test_head_surface test/test_head_surface.cpp)
  target_compile_definitions(test_head_surface PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}")
  target_link_libraries(test_head_surface marvis_sim gtest_main)
  catkin_add_gtest(test_recording test/test_recording.cpp)
  target_compile_definitions(test_recording PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}")
  target_link_libraries(test_recording marvis_sim gtest_main)
  catkin_add_gtest(test_trajectory_metrics test/test_trajectory_metrics.cpp)
  target_compile_definitions(test_trajectory_metrics PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}")
  target_link_libraries(test_trajectory_metrics marvis_sim gtest_main)
  catkin_add_gtest(test_bag_frames test/test_bag_frames.cpp)
  target_compile_definitions(test_bag_frames PRIVATE MARVIS_ROOT="${MARVIS_ROOT}")
  target_link_libraries(test_bag_frames marvis_sim_bag_frames gtest_main)
  catkin_add_gtest(test_ar_metrics test/test_ar_metrics.cpp)
  target_link_libraries(test_ar_metrics marvis_sim gtest_main)
  catkin_add_gtest(test_realism test/test_realism.cpp)
  target_compile_definitions(test_realism PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}")
  target_link_libraries(test_realism marvis_sim opencv_calib3d gtest_main)
  catkin_add_gtest(test_setup test/test_setup.cpp)
  target_compile_definitions(test_setup PRIVATE MARVIS_ROOT="${MARVIS_ROOT}")
  target_link_libraries(test_setup gtest_main)
endif()


# The live AR benchmark (make bench-ar): a sensor replaying recordings at 30 Hz of wall time and
# a scorer, as a nodelet in the chain's manager.
add_library(marvis_sim_nodelets src/nodelets/ar_bench_nodelet.cpp)
target_link_libraries(marvis_sim_nodelets marvis_sim ${catkin_LIBRARIES})
add_dependencies(marvis_sim_nodelets ${catkin_EXPORTED_TARGETS})
install(TARGETS marvis_sim_nodelets LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

add_executable(demo_exporter src/tools/demo_exporter.cpp)
target_link_libraries(demo_exporter marvis_sim ${catkin_LIBRARIES})
add_dependencies(demo_exporter ${catkin_EXPORTED_TARGETS})

add_executable(bench_recordings src/tools/bench_recordings.cpp)
target_link_libraries(bench_recordings marvis_sim marvis_sim_bag_frames ${catkin_LIBRARIES})
add_executable(bench_face_lighting src/tools/bench_face_lighting.cpp)
target_link_libraries(bench_face_lighting marvis_sim marvis_sim_bag_frames ${catkin_LIBRARIES})
add_executable(bench_head_pose src/tools/bench_head_pose.cpp)
target_link_libraries(bench_head_pose marvis_sim ${catkin_LIBRARIES})

# The tracking benchmark (issue 3): our tracker on the recordings against the ground truth.
add_executable(bench_tracking src/tools/bench_tracking.cpp)
# opencv_rgbd (libopencv-contrib-dev): FastICPOdometry, timed beside ours on the same frames.
target_link_libraries(bench_tracking marvis_sim marvis_sim_bag_frames opencv_rgbd ${catkin_LIBRARIES})
# Issue 14: does reconstruction start under every lighting environment (face, depth blob)?
add_executable(bench_tracking_start src/tools/bench_tracking_start.cpp)
target_link_libraries(bench_tracking_start marvis_sim marvis_sim_bag_frames ${catkin_LIBRARIES})

# Peers of the tracking benchmark: Open3D's VoxelBlockGrid (libopen3d-dev) and OpenCV's FastICPOdometry.
find_package(Open3D QUIET)
if(Open3D_FOUND)
  add_executable(bench_tracking_peers src/tools/bench_tracking_peers.cpp)
  target_link_libraries(bench_tracking_peers marvis_sim marvis_sim_bag_frames opencv_rgbd Open3D::Open3D)
  install(TARGETS bench_tracking_peers RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
else()
  message(WARNING "Open3D not found (Debian package libopen3d-dev): bench_tracking_peers is not built")
endif()

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  catkin_install_python(PROGRAMS test/check_recording.py test/check_ar_chain.py test/check_occlusion_chain.py test/check_launch_files.py test/check_bad_parameters.py test/check_privacy.py test/check_faults.py test/check_soak.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  add_rostest(test/replay_headsq.test ARGS root:=${MARVIS_ROOT})
  add_rostest(test/replay_chris_t1.test ARGS root:=${MARVIS_ROOT})
  add_rostest(test/ar_chain.test ARGS root:=${MARVIS_ROOT} data:=${MARVIS_SHARED_DATA})
  add_rostest(test/face_lighting_chain.test ARGS root:=${MARVIS_ROOT} data:=${MARVIS_SHARED_DATA})
  add_rostest(test/occlusion_chain.test ARGS root:=${MARVIS_ROOT} data:=${MARVIS_SHARED_DATA})
  add_rostest(test/faults_chain.test ARGS root:=${MARVIS_ROOT} data:=${MARVIS_SHARED_DATA})
  # The short soak: a minute of warm-up, then a minute in which rate, latency and the log hold
  # and memory grows by less than a leak of 33 kB a frame (make soak holds it to 5 MB over the hour).
  add_rostest(test/soak_chain.test ARGS root:=${MARVIS_ROOT} data:=${MARVIS_SHARED_DATA} minutes:=2 sample_s:=5 max_rss_growth_mb:=60)
  # Every launch file a user runs loads with its required arguments and names programs that exist.
  add_rostest(test/launch_files.test ARGS root:=${MARVIS_ROOT})
  add_rostest(test/bad_parameters.test)
  # Privacy (issue 16): the chain on the shared DICOM series with patient identifiers written
  # into a copy of it (at build time, into the devel space); none may appear in any output.
  find_package(GDCM REQUIRED)
  add_executable(make_identified_series test/make_identified_series.cpp)
  target_include_directories(make_identified_series PRIVATE ${GDCM_INCLUDE_DIRS})
  target_link_libraries(make_identified_series gdcmMSFF gdcmDSED gdcmCommon)
  install(TARGETS make_identified_series RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  set(_identified ${CATKIN_DEVEL_PREFIX}/share/marvis_sim/test_data/identified_series)
  add_custom_command(OUTPUT ${_identified}.stamp
    COMMAND ${CMAKE_COMMAND} -E remove_directory ${_identified}
    COMMAND make_identified_series ${MARVIS_SHARED_DATA}/volumes/dicom_mr_brain ${_identified} ZZPRIVACY^QXJONES MRV-PRIV-0042
    COMMAND ${CMAKE_COMMAND} -E touch ${_identified}.stamp
    DEPENDS make_identified_series VERBATIM)
  add_custom_target(marvis_sim_identified_series ALL DEPENDS ${_identified}.stamp)
  add_rostest(test/privacy_chain.test ARGS root:=${MARVIS_ROOT} series:=${_identified})
endif()

install(TARGETS generate_recording demo_exporter bench_recordings bench_face_lighting bench_head_pose bench_tracking
  bench_tracking_start RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS marvis_sim marvis_sim_bag_frames ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/ DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION})
catkin_install_python(PROGRAMS scripts/merge_ar_bench.py scripts/merge_compositing_bench.py
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
