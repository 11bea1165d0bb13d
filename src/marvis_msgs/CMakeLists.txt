cmake_minimum_required(VERSION 3.10)
project(marvis_msgs)
find_package(catkin REQUIRED COMPONENTS message_generation std_msgs geometry_msgs sensor_msgs diagnostic_updater image_transport roscpp)
find_package(OpenCV REQUIRED COMPONENTS core)  # include/marvis_msgs/depth_image.h
add_message_files(FILES SphericalHarmonics.msg TrackingStatus.msg StageTiming.msg RegistrationStatus.msg ExposureBracket.msg)
add_service_files(FILES SaveModel.srv LoadModel.srv SetRegistration.srv GetRegistration.srv Register.srv)
generate_messages(DEPENDENCIES std_msgs geometry_msgs sensor_msgs)
catkin_package(INCLUDE_DIRS include CATKIN_DEPENDS message_runtime std_msgs geometry_msgs sensor_msgs diagnostic_updater image_transport roscpp
  DEPENDS OpenCV)
install(DIRECTORY include/ DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION})
