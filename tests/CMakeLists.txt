# Unit tests (tests/*_test.cpp, one GoogleTest binary) and command-line contract tests.
include(GoogleTest)
file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(icheat_tests ${TEST_SOURCES})
target_link_libraries(icheat_tests PRIVATE icheat GTest::gtest GTest::gtest_main)
target_compile_definitions(icheat_tests PRIVATE
  ICHEAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  ICHEAT_BINARY_DIR="${PROJECT_BINARY_DIR}"
  ICHEAT_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
gtest_discover_tests(icheat_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
