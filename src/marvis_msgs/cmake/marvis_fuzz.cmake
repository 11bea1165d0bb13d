# marvis_add_fuzz_target(<name> <source> [LIBRARIES lib...] [SEEDS file-or-dir...])
#
# One fuzz target (marvis_msgs/fuzz_target.h). Its corpus is the package's
# test/fuzz/corpus/<name>/ (committed seeds and every crash once found), plus SEEDS (files
# or directories, e.g. from the shared data).
#  - Normal builds with testing: a GoogleTest <name> that replays the corpus and the seeds
#    (make test).
#  - MARVIS_FUZZ=ON (tools/fuzz.sh builds the workspace so, with clang, libFuzzer, ASan and
#    UBSan): a libFuzzer binary in devel/lib/fuzz/, a manifest of its inputs beside it, and
#    the target <project>_fuzz_targets that builds all of a package's.
function(marvis_add_fuzz_target name source)
  cmake_parse_arguments(F "" "" "LIBRARIES;SEEDS" ${ARGN})
  set(inputs "${CMAKE_CURRENT_SOURCE_DIR}/test/fuzz/corpus/${name}" ${F_SEEDS})
  if(MARVIS_FUZZ)
    add_executable(${name} ${source})
    target_link_libraries(${name} ${F_LIBRARIES} -fsanitize=fuzzer)
    if(catkin_EXPORTED_TARGETS)
      add_dependencies(${name} ${catkin_EXPORTED_TARGETS})  # generated message headers
    endif()
    set(dir "${CATKIN_DEVEL_PREFIX}/lib/fuzz")
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${dir}")
    string(REPLACE ";" "\n" lines "${inputs}")
    file(WRITE "${dir}/${name}.inputs" "${lines}\n")
    if(NOT TARGET ${PROJECT_NAME}_fuzz_targets)
      add_custom_target(${PROJECT_NAME}_fuzz_targets)
    endif()
    add_dependencies(${PROJECT_NAME}_fuzz_targets ${name})
  elseif(CATKIN_ENABLE_TESTING)
    catkin_add_gtest(${name} ${source})
    if(TARGET ${name})
      string(REPLACE ";" "|" inputs_arg "${inputs}")
      target_compile_definitions(${name} PRIVATE MARVIS_FUZZ_REPLAY "MARVIS_FUZZ_INPUTS=\"${inputs_arg}\"")
      target_link_libraries(${name} ${F_LIBRARIES} gtest_main)
      if(catkin_EXPORTED_TARGETS)
        add_dependencies(${name} ${catkin_EXPORTED_TARGETS})
      endif()
    endif()
  endif()
endfunction()
