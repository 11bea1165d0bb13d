# marvis_lighting's library is static: a package that links it also links OpenMP, which it uses.
find_package(OpenMP REQUIRED)
list(APPEND marvis_lighting_LIBRARIES OpenMP::OpenMP_CXX)
