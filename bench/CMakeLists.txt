# Standalone micro-benchmarks: built with the project, never run by ctest (they time the machine, not correctness).
add_executable(wavelet_bench wavelet_bench.cpp)
target_link_libraries(wavelet_bench PRIVATE icheat)
