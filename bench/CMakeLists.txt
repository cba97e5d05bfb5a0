# Standalone micro-benchmarks: built with the project, never run by ctest (they time the machine, not correctness).
add_executable(wavelet_bench wavelet_bench.cpp)
target_link_libraries(wavelet_bench PRIVATE icheat)

# The error measure of the benchmark scripts (bench/*.sh).
add_executable(image-error image_error.cpp)
target_link_libraries(image-error PRIVATE icheat_image)
set_target_properties(image-error PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})

# The memory-bandwidth baseline of bench/relight.sh, measured in the same run.
add_executable(stream_triad stream_triad.cpp)
target_compile_options(stream_triad PRIVATE -O3)
target_link_libraries(stream_triad PRIVATE Threads::Threads)

# XXH3 throughput: Debian's libxxhash (plain and run-time dispatch) against core/hash_xxh3_*.cpp.
add_executable(xxh3_bench xxh3_bench.cpp)
target_link_libraries(xxh3_bench PRIVATE icheat)

# The edit's matrix update, sparse against the dense reference (bench/relight.sh).
add_executable(edit_update_bench edit_update_bench.cpp)
target_link_libraries(edit_update_bench PRIVATE icheat)
# The visibility limit of bench/transport_skip.sh: Embree's 16-wide tile rays per second, measured in the same run.
add_executable(ray-limit ray_limit.cpp)
target_link_libraries(ray-limit PRIVATE icheat)
set_target_properties(ray-limit PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# A transport's load against reading its bytes once (bench/relight.sh), measured in the same run.
add_executable(transport_load transport_load.cpp)
target_link_libraries(transport_load PRIVATE icheat)
# The packed-row product T·W(B) of bench/relight.sh, timed and checked against the double reference.
add_executable(product_bench product_bench.cpp)
target_link_libraries(product_bench PRIVATE icheat)
