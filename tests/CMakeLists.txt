# Unit tests (tests/*_test.cpp, one GoogleTest binary) and command-line contract tests.
include(GoogleTest)
file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
# A developer's switch to leave test files out of the binary (e.g. one under edit).
set(ICHEAT_TEST_EXCLUDE "" CACHE STRING "regex of test sources to leave out")
if(ICHEAT_TEST_EXCLUDE)
  list(FILTER TEST_SOURCES EXCLUDE REGEX "${ICHEAT_TEST_EXCLUDE}")
endif()
add_executable(icheat_tests ${TEST_SOURCES} tool_runner.cpp)
target_link_libraries(icheat_tests PRIVATE icheat icheat_image OpenImageIO::OpenImageIO GTest::gtest GTest::gtest_main)

# Writes tests/fixtures/broken/; built, never run by the build (see the file's banner).
add_executable(make_broken_fixtures fixtures/make_broken_fixtures.cpp)
target_link_libraries(make_broken_fixtures PRIVATE icheat)

# The command-line tests run the built tools: build them first and pass "name=path,..."
# so the tests find each executable wherever CMake puts it.
set(tool_paths)
foreach(tool IN LISTS ICHEAT_TOOLS)
  list(APPEND tool_paths "${tool}=$<TARGET_FILE:${tool}>")
endforeach()
list(JOIN tool_paths "," tool_paths)
add_dependencies(icheat_tests ${ICHEAT_TOOLS} make_broken_fixtures)
target_compile_definitions(icheat_tests PRIVATE
  ICHEAT_TOOL_PATHS="${tool_paths}"
  ICHEAT_FIXTURE_GENERATOR="$<TARGET_FILE:make_broken_fixtures>")
target_compile_definitions(icheat_tests PRIVATE
  ICHEAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ICHEAT_BINARY_DIR="${PROJECT_BINARY_DIR}")
gtest_discover_tests(icheat_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# A bounded libFuzzer run of the container reader, when clang is installed. fuzz/ is its
# own small clang project (the main build uses g++); fuzz/run.sh builds and runs it.
find_program(ICHEAT_CLANGXX NAMES clang++ clang++-19 clang++-18 clang++-17 clang++-16 clang++-15 clang++-14)
if(ICHEAT_CLANGXX)
  add_test(NAME container_fuzzer_20s COMMAND ${PROJECT_SOURCE_DIR}/fuzz/run.sh 20)
  set_tests_properties(container_fuzzer_20s PROPERTIES
    LABELS fuzz TIMEOUT 900 SKIP_RETURN_CODE 77
    ENVIRONMENT "ICHEAT_FUZZ_BUILD_DIR=${PROJECT_BINARY_DIR}/fuzz;ICHEAT_FUZZ_CXX=${ICHEAT_CLANGXX}")
endif()

# lib/ modules include one another in one direction only (cmake/check_layering.cmake).
add_test(NAME layering COMMAND ${CMAKE_COMMAND} -DLIB_DIR=${PROJECT_SOURCE_DIR}/lib -P ${PROJECT_SOURCE_DIR}/cmake/check_layering.cmake)

# The render farm layer (mk/farm.mk) on a local one-node Slurm that the test starts
# (scripts/local-slurm.sh): the shot with and without FARM=slurm, and a cancelled shard.
# Needs root and slurm-wlm (scripts/install-deps.sh --farm, which `make -f Makefile.shots
# test` runs); skipped otherwise. One at a time: they share the local cluster.
foreach(mode compare cancel)
  add_test(NAME farm_${mode}
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/farm/farm_test.sh ${mode} $<TARGET_FILE_DIR:precompute-transport>
                   ${CMAKE_CURRENT_BINARY_DIR}/farm_${mode})
  set_tests_properties(farm_${mode} PROPERTIES LABELS farm TIMEOUT 600 SKIP_RETURN_CODE 77 RESOURCE_LOCK local_slurm)
endforeach()

# Makefile.shots rebuilds only what a key's spec change reaches (a dry run, no tool runs).
add_test(NAME shot_incremental COMMAND bash ${PROJECT_SOURCE_DIR}/tests/shots/incremental.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(shot_incremental PROPERTIES TIMEOUT 120)
# Frames of equal camera and geometry share one transport (state keys, the plan, and pixels).
add_test(NAME shot_reuse COMMAND bash ${PROJECT_SOURCE_DIR}/tests/shots/reuse.sh ${PROJECT_SOURCE_DIR}
                                 $<TARGET_FILE_DIR:precompute-transport>)
set_tests_properties(shot_reuse PROPERTIES TIMEOUT 300)
# The contact sheet and the MP4 of a real small shot (skipped without ffmpeg).
add_test(NAME shot_movie COMMAND bash ${PROJECT_SOURCE_DIR}/tests/shots/movie.sh ${PROJECT_SOURCE_DIR}
                                 $<TARGET_FILE_DIR:precompute-transport>)
set_tests_properties(shot_movie PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77)
