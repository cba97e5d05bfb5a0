# The libraries the tools link, from lib/<module>/ sources included as "module/file.h":
#   icheat        every module but image/ and inspect/: no image I/O, so the tools that
#                 write no images never load OpenImageIO and its few hundred libraries;
#   icheat_image  image/: EXR and PNG through OpenImageIO, for the tools that read or
#                 write images;
#   icheat_inspect inspect/: the inspect tool's logic (views of every file kind).
configure_file(core/version.h.in ${CMAKE_CURRENT_BINARY_DIR}/generated/core/version.h @ONLY)

file(GLOB ICHEAT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/*.cpp)
list(FILTER ICHEAT_SOURCES EXCLUDE REGEX "_test\\.cpp$")
list(FILTER ICHEAT_SOURCES EXCLUDE REGEX "/lib/(image|inspect)/")
add_library(icheat SHARED ${ICHEAT_SOURCES})
target_include_directories(icheat PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(icheat PUBLIC
  embree TBB::tbb Imath::Imath TinyGLTF::TinyGLTF glm::glm
  CLI11::CLI11 nlohmann_json::nlohmann_json nanoflann::nanoflann PkgConfig::XXHASH PkgConfig::ZSTD Threads::Threads)
target_compile_definitions(icheat PUBLIC GLM_FORCE_XYZW_ONLY GLM_ENABLE_EXPERIMENTAL)
# Every symbol a library uses must resolve when it is linked, not first when a tool is.
target_link_options(icheat PRIVATE -Wl,--no-undefined)
# `#pragma omp simd` marks the loops written to vectorise across lanes (the transport
# kernel); only the SIMD directives, no OpenMP runtime. -fno-math-errno lets sqrt be one
# instruction (nothing here reads errno) and -fno-trapping-math lets a select guard a
# division (nothing here reads the floating-point exception flags); without either, GCC
# reports "control flow in loop" and the kernel stays scalar. -ffp-contract=off (above)
# still holds, so every lane rounds exactly as the scalar code would.
target_compile_options(icheat PRIVATE -fopenmp-simd -fno-math-errno -fno-trapping-math)
# XXH3 built per instruction set, chosen at run time (core/hash_xxh3_impl.h says why).
set_source_files_properties(core/hash_xxh3_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
# GCC 12's own avx512fintrin.h trips -Wmaybe-uninitialized and -Wuninitialized (its _mm512_undefined idiom), not this code.
set_source_files_properties(core/hash_xxh3_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f;-Wno-maybe-uninitialized;-Wno-uninitialized")

file(GLOB ICHEAT_IMAGE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/image/*.cpp)
add_library(icheat_image SHARED ${ICHEAT_IMAGE_SOURCES})
target_link_libraries(icheat_image PUBLIC icheat PRIVATE OpenImageIO::OpenImageIO)
target_link_options(icheat_image PRIVATE -Wl,--no-undefined)

file(GLOB ICHEAT_INSPECT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/inspect/*.cpp)
add_library(icheat_inspect STATIC ${ICHEAT_INSPECT_SOURCES})
target_link_libraries(icheat_inspect PUBLIC icheat icheat_image)
