# Standalone clang project for the libFuzzer target (ASan + UBSan): the container reader
# and inspect's summary code, compiled from the lib/ sources they need. The main build uses
# g++ and never builds this; fuzz/run.sh configures, builds and runs it.
cmake_minimum_required(VERSION 3.25)
project(icheat_fuzz LANGUAGES CXX)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "fuzz/ needs clang++ with libFuzzer: -DCMAKE_CXX_COMPILER=clang++ (fuzz/run.sh does this)")
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

find_package(nlohmann_json REQUIRED)
find_package(Imath REQUIRED)
find_package(TBB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)

set(lib ${CMAKE_CURRENT_SOURCE_DIR}/../lib)
add_executable(container_fuzzer container_fuzzer.cpp
  ${lib}/io/container.cpp ${lib}/io/inspect.cpp ${lib}/core/hash.cpp
  ${lib}/core/hash_xxh3_avx2.cpp ${lib}/core/hash_xxh3_avx512.cpp ${lib}/core/error.cpp ${lib}/core/atomic_file.cpp)
target_include_directories(container_fuzzer PRIVATE ${lib})
# As in lib/CMakeLists.txt: XXH3 per instruction set, chosen at run time.
set_source_files_properties(${lib}/core/hash_xxh3_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
set_source_files_properties(${lib}/core/hash_xxh3_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f")
# TBB: core/hash.cpp hashes inputs of 4 MiB or more on all cores (core/parallel.h).
target_link_libraries(container_fuzzer PRIVATE nlohmann_json::nlohmann_json Imath::Imath TBB::tbb PkgConfig::XXHASH PkgConfig::ZSTD)
# Any undefined behaviour is a crash, not a log line, so the fuzzer keeps a reproducer.
set(sanitize -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
target_compile_options(container_fuzzer PRIVATE ${sanitize} -g -O1 -fno-omit-frame-pointer)
target_link_options(container_fuzzer PRIVATE ${sanitize})
