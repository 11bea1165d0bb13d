cmake_minimum_required(VERSION 3.10)
project(marvis_msgs)
find_package(catkin REQUIRED COMPONENTS message_generation std_msgs geometry_msgs sensor_msgs diagnostic_updater image_transport roscpp
  cv_bridge)  # include/marvis_msgs/image_msg.h
find_package(OpenCV REQUIRED COMPONENTS core)  # include/marvis_msgs/depth_image.h
add_message_files(FILES SphericalHarmonics.msg TrackingStatus.msg StageTiming.msg RegistrationStatus.msg ExposureBracket.msg)
add_service_files(FILES SaveModel.srv LoadModel.srv SetRegistration.srv GetRegistration.srv Register.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs sensor_msgs)
# cmake/marvis_fuzz.cmake: marvis_add_fuzz_target() for every package (issue 16's fuzzing).
catkin_package(INCLUDE_DIRS include CATKIN_DEPENDS message_runtime std_msgs geometry_msgs sensor_msgs diagnostic_updater image_transport roscpp cv_bridge
  DEPENDS OpenCV
  CFG_EXTRAS marvis_fuzz.cmake)
install(DIRECTORY include/ DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION})
