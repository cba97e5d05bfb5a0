# iCheat toolchain: one shared library (lib/) and thin command-line tools over it.
cmake_minimum_required(VERSION 3.25)
project(icheat VERSION 0.1.0 LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# -ffp-contract=off: the same bytes whatever the compiler decides to fuse; the
# toolchain promises byte-identical output across thread counts and rebuilds.
add_compile_options(-Wall -Wextra -Wno-unused-parameter -ffp-contract=off)

include(cmake/Dependencies.cmake)

enable_testing()
add_subdirectory(lib)

# add_tool(NAME [LIBRARIES...]): tools/NAME/main.cpp becomes executable NAME linked to
# the library and to the further LIBRARIES it needs (icheat_image for image I/O).
function(add_tool name)
  add_executable(${name} tools/${name}/main.cpp)
  target_link_libraries(${name} PRIVATE icheat ${ARGN})
  list(APPEND ICHEAT_TOOLS ${name})
  set(ICHEAT_TOOLS ${ICHEAT_TOOLS} PARENT_SCOPE)
endfunction()

# An empty value, not set(ICHEAT_TOOLS): unsetting would expose the cached list of the
# previous configure and every re-configure would append the tools again.
set(ICHEAT_TOOLS "")
add_tool(inspect icheat_inspect)
add_tool(render-final icheat_image)
add_tool(precompute-transport)
add_tool(apply-edit icheat_image)
add_tool(compress-edits)
add_tool(relight icheat_image)
add_tool(interp-keys)
set(ICHEAT_TOOLS ${ICHEAT_TOOLS} CACHE INTERNAL "all tools")

add_subdirectory(tests)
add_subdirectory(bench)
