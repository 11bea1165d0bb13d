cmake_minimum_required(VERSION 3.10)
project(marvis_render)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(catkin REQUIRED COMPONENTS roscpp roslib nodelet pluginlib sensor_msgs image_transport cv_bridge
  tf2_ros tf2_eigen marvis_msgs marvis_lighting dynamic_reconfigure interactive_markers visualization_msgs geometry_msgs
  std_srvs diagnostic_updater)
find_package(Eigen3 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel RenderingCore RenderingVolume RenderingVolumeOpenGL2 RenderingOpenGL2)
find_package(ITK REQUIRED COMPONENTS ITKIOImageBase ITKIOGDCM ITKIONIFTI ITKIONRRD ITKIOMeta)
find_package(GDCM REQUIRED)
find_package(OpenMP REQUIRED)

get_filename_component(_pkg_real "${CMAKE_CURRENT_SOURCE_DIR}" REALPATH)
get_filename_component(MARVIS_ROOT "${_pkg_real}/../.." ABSOLUTE)
# The shared data (tools/catkin.sh passes where tools/data_dir.sh finds it).
if(NOT MARVIS_SHARED_DATA)
  set(MARVIS_SHARED_DATA "${MARVIS_ROOT}/../shared/data")
endif()

generate_dynamic_reconfigure_options(cfg/VolumeRenderer.cfg cfg/Compositor.cfg)
# The libraries are static and listed users first, so that a package linking all of them
# resolves each one's symbols (marvis_render, the volume, last); the extras add what they
# link themselves (ITK, GDCM, zlib, OpenMP).
catkin_package(INCLUDE_DIRS include ${EIGEN3_INCLUDE_DIR}
  LIBRARIES marvis_volume_io marvis_raycast marvis_registration marvis_compositing marvis_render
  CATKIN_DEPENDS roscpp nodelet sensor_msgs image_transport cv_bridge tf2_ros marvis_msgs marvis_lighting
  dynamic_reconfigure interactive_markers visualization_msgs geometry_msgs std_srvs
  DEPENDS OpenCV
  CFG_EXTRAS marvis_render-extras.cmake)
# catkin's include paths for every target (marvis_lighting's headers, which the ray caster's include).
include_directories(include ${catkin_INCLUDE_DIRS})

# --- ROS-free library: volumes and ray casting ------------------------------------------
add_library(marvis_render STATIC
  src/lib/volume.cpp
  src/lib/iso_surface.cpp
)
set_target_properties(marvis_render PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(marvis_render PUBLIC include ${EIGEN3_INCLUDE_DIR})


# The volume reader, ITK's (DICOM series, NIfTI, NRRD, MetaImage); ITK stays in these two .cpp.
add_library(marvis_volume_io STATIC src/lib/volume_io.cpp src/lib/itk_reader.cpp src/lib/volume_stream.cpp)
# Where isolated reads find the reader program: this build's devel space, then its install space.
set_source_files_properties(src/lib/volume_io.cpp PROPERTIES COMPILE_DEFINITIONS
  "MARVIS_VOLUME_READER_DEVEL=\"${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION}/marvis_volume_reader\";MARVIS_VOLUME_READER_INSTALL=\"${CMAKE_INSTALL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION}/marvis_volume_reader\"")
set_target_properties(marvis_volume_io PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(marvis_volume_io PRIVATE ${ITK_INCLUDE_DIRS} ${GDCM_INCLUDE_DIRS})
target_link_libraries(marvis_volume_io marvis_render ${ITK_LIBRARIES} gdcmMSFF gdcmDSED gdcmCommon ${ZLIB_LIBRARIES})
if(MARVIS_FUZZ AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  # make fuzz builds with clang, but Debian's ITK headers know only GCC: copies of their
  # compiler detection that take clang for GCC 12 (whose C++17 features clang has) are
  # included first, and the originals' include guard keeps them out.
  find_file(_itk_detection itk_compiler_detection.h PATHS ${ITK_INCLUDE_DIRS} NO_DEFAULT_PATH REQUIRED)
  get_filename_component(_itk_dir "${_itk_detection}" DIRECTORY)
  set(_shim "${CMAKE_CURRENT_BINARY_DIR}/itk_clang")
  file(READ "${_itk_dir}/compilers/ITK_COMPILER_INFO_GNU_CXX.h" _gnu_info)
  string(REPLACE "(__GNUC__ * 100 + __GNUC_MINOR__)" "1200" _gnu_info "${_gnu_info}")
  file(WRITE "${_shim}/ITK_COMPILER_INFO_GNU_CXX.h" "${_gnu_info}")
  file(READ "${_itk_detection}" _detection)
  string(REPLACE "#  if ITK_COMPILER_IS_GNU\n" "#  if ITK_COMPILER_IS_GNU || ITK_COMPILER_IS_Clang\n" _detection "${_detection}")
  string(REPLACE "compilers/ITK_COMPILER_INFO_GNU_CXX.h" "${_shim}/ITK_COMPILER_INFO_GNU_CXX.h" _detection "${_detection}")
  file(WRITE "${_shim}/itk_compiler_detection.h" "${_detection}")
  target_compile_options(marvis_volume_io PRIVATE -include "${_shim}/itk_compiler_detection.h")
endif()

# CPU ray caster: transfer functions, every rendering mode, SH lighting.
add_library(marvis_raycast STATIC src/lib/transfer_function.cpp
  src/lib/ray_caster/scene_setup.cpp src/lib/ray_caster/visibility.cpp src/lib/ray_caster/lighting.cpp
  src/lib/ray_caster/render_cpu.cpp src/lib/ray_caster/output.cpp
  src/lib/sh_light.cpp src/lib/display.cpp src/lib/render_setup.cpp)
set_target_properties(marvis_raycast PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(marvis_raycast PRIVATE -O3 -ffp-contract=fast)
target_include_directories(marvis_raycast PUBLIC include ${EIGEN3_INCLUDE_DIR})
target_link_libraries(marvis_raycast marvis_render ${marvis_lighting_LIBRARIES} ${OpenCV_LIBS} OpenMP::OpenMP_CXX)

# Registration of the volume to the patient's reference model: its skin, coarse and fine.
add_library(marvis_registration STATIC src/lib/skin_surface.cpp src/lib/registration.cpp src/lib/registration_file.cpp)
set_target_properties(marvis_registration PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(marvis_registration PUBLIC include ${EIGEN3_INCLUDE_DIR})
target_link_libraries(marvis_registration marvis_render OpenMP::OpenMP_CXX)

# Focus + context compositing of the render over the camera image, and occlusion.
add_library(marvis_compositing STATIC src/lib/compositing.cpp)
set_target_properties(marvis_compositing PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(marvis_compositing PRIVATE -O3)
target_include_directories(marvis_compositing PUBLIC include ${EIGEN3_INCLUDE_DIR})
target_link_libraries(marvis_compositing ${OpenCV_LIBS})

# The VTK reference (vtkFixedPointVolumeRayCastMapper) for the comparison test and the benchmark.
add_library(marvis_vtk_reference STATIC src/lib/vtk_reference.cpp)
target_link_libraries(marvis_vtk_reference marvis_raycast ${VTK_LIBRARIES})
vtk_module_autoinit(TARGETS marvis_vtk_reference MODULES ${VTK_LIBRARIES})

# --- nodelet: adapts topics, parameters and tf to the library --------------------------
add_library(marvis_render_nodelets src/nodelets/volume_renderer_nodelet.cpp)
target_link_libraries(marvis_render_nodelets marvis_raycast marvis_volume_io ${catkin_LIBRARIES})
add_dependencies(marvis_render_nodelets ${catkin_EXPORTED_TARGETS} ${PROJECT_NAME}_gencfg)
add_library(marvis_compositor_nodelet src/nodelets/compositor_nodelet.cpp src/nodelets/background_capture_nodelet.cpp)
target_link_libraries(marvis_compositor_nodelet marvis_compositing ${catkin_LIBRARIES})
add_dependencies(marvis_compositor_nodelet ${catkin_EXPORTED_TARGETS} ${PROJECT_NAME}_gencfg)
install(TARGETS marvis_compositor_nodelet LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
add_library(marvis_registration_nodelet src/nodelets/registration_nodelet.cpp)
target_link_libraries(marvis_registration_nodelet marvis_registration marvis_raycast marvis_volume_io ${catkin_LIBRARIES})
add_dependencies(marvis_registration_nodelet ${catkin_EXPORTED_TARGETS})
install(TARGETS marvis_registration_nodelet LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(TARGETS marvis_render_nodelets LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
add_dependencies(marvis_render_nodelets marvis_volume_reader)
add_dependencies(marvis_registration_nodelet marvis_volume_reader)
install(FILES nodelet_plugins.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
install(DIRECTORY transfer_functions DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

# The child process of isolated volume reads (volume_io.hpp); whatever reads volumes needs it.
add_executable(marvis_volume_reader src/tools/volume_reader.cpp)
target_link_libraries(marvis_volume_reader marvis_volume_io)

# Offline tool: volume + mode + preset + pose + size -> PNG.
add_executable(marvis_render_volume src/tools/render_volume.cpp)
target_compile_definitions(marvis_render_volume PRIVATE MARVIS_RENDER_PRESETS="${CMAKE_CURRENT_SOURCE_DIR}/transfer_functions")
target_link_libraries(marvis_render_volume marvis_raycast marvis_volume_io)

# Benchmark (make bench-render).
add_executable(bench_render src/tools/bench_render.cpp)
target_compile_definitions(bench_render PRIVATE MARVIS_RENDER_PRESETS="${CMAKE_CURRENT_SOURCE_DIR}/transfer_functions")
target_link_libraries(bench_render marvis_vtk_reference marvis_volume_io)

# Fuzz targets (marvis_msgs/fuzz_target.h): regression tests in make test, libFuzzer in make fuzz.
set(_volumes ${MARVIS_SHARED_DATA}/volumes)
marvis_add_fuzz_target(fuzz_volume_nifti test/fuzz/fuzz_volume_nifti.cpp LIBRARIES marvis_volume_io
  SEEDS ${_volumes}/chris_t1.nii.gz)
marvis_add_fuzz_target(fuzz_volume_metaimage test/fuzz/fuzz_volume_metaimage.cpp LIBRARIES marvis_volume_io
  SEEDS ${_volumes}/HeadMRVolume.mha ${_volumes}/headsq_64x64x93_u16le.mhd)
marvis_add_fuzz_target(fuzz_volume_nrrd test/fuzz/fuzz_volume_nrrd.cpp LIBRARIES marvis_volume_io)
marvis_add_fuzz_target(fuzz_volume_dicom test/fuzz/fuzz_volume_dicom.cpp LIBRARIES marvis_volume_io
  SEEDS ${_volumes}/dicom_mr_brain/brain_002.dcm ${_volumes}/dicom_mr_brain/brain_020.dcm)
marvis_add_fuzz_target(fuzz_transfer_function test/fuzz/fuzz_transfer_function.cpp LIBRARIES marvis_raycast
  SEEDS ${CMAKE_CURRENT_SOURCE_DIR}/transfer_functions)
marvis_add_fuzz_target(fuzz_registration_file test/fuzz/fuzz_registration_file.cpp LIBRARIES marvis_registration)

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_volume_io test/test_volume_io.cpp)
  target_compile_definitions(test_volume_io PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}"
    MARVIS_FUZZ_CORPUS="${CMAKE_CURRENT_SOURCE_DIR}/test/fuzz/corpus")
  target_link_libraries(test_volume_io marvis_volume_io gtest_main)
  add_dependencies(test_volume_io marvis_volume_reader)
  catkin_add_gtest(test_iso_surface test/test_iso_surface.cpp)
  target_link_libraries(test_iso_surface marvis_render gtest_main)
  catkin_add_gtest(test_ray_caster test/test_ray_caster.cpp)
  target_compile_definitions(test_ray_caster PRIVATE MARVIS_RENDER_PRESETS="${CMAKE_CURRENT_SOURCE_DIR}/transfer_functions")
  target_link_libraries(test_ray_caster marvis_raycast gtest_main)
  catkin_add_gtest(test_vtk_comparison test/test_vtk_comparison.cpp)
  target_compile_definitions(test_vtk_comparison PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}"
    MARVIS_RENDER_PRESETS="${CMAKE_CURRENT_SOURCE_DIR}/transfer_functions")
  target_link_libraries(test_vtk_comparison marvis_vtk_reference marvis_volume_io gtest)
  catkin_add_gtest(test_registration test/test_registration.cpp)
  target_compile_definitions(test_registration PRIVATE MARVIS_SHARED_DATA="${MARVIS_SHARED_DATA}"
    MARVIS_RENDER_PRESETS="${CMAKE_CURRENT_SOURCE_DIR}/transfer_functions")
  target_link_libraries(test_registration marvis_registration marvis_raycast marvis_volume_io gtest_main)
  catkin_add_gtest(test_display test/test_display.cpp)
  target_link_libraries(test_display marvis_raycast gtest_main)
  catkin_add_gtest(test_compositing test/test_compositing.cpp)
  target_link_libraries(test_compositing marvis_compositing gtest_main)
  catkin_add_gtest(test_virtual_display test/test_virtual_display.cpp)
  target_link_libraries(test_virtual_display gtest_main)
  find_package(rostest REQUIRED)
  add_rostest(test/volume_renderer_replay.test ARGS root:=${MARVIS_ROOT} data:=${MARVIS_SHARED_DATA})
  add_rostest(test/registration_bad_input.test ARGS root:=${MARVIS_ROOT} data:=${MARVIS_SHARED_DATA})
  add_rostest(test/distorted_overlay.test)
endif()

install(TARGETS marvis_render marvis_volume_io marvis_raycast marvis_registration marvis_compositing marvis_render_volume
  bench_render marvis_volume_reader
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/ DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION})
install(PROGRAMS scripts/render_gallery.sh DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
