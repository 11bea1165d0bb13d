# marvis_tracking's library is static: a package that links it also links what it uses.
find_package(PkgConfig REQUIRED)
pkg_check_modules(MARVIS_OPENNI2 REQUIRED libopenni2)
find_package(OpenMP REQUIRED)
find_package(yaml-cpp REQUIRED)
list(APPEND marvis_tracking_LIBRARIES ${MARVIS_OPENNI2_LINK_LIBRARIES} OpenMP::OpenMP_CXX yaml-cpp)
