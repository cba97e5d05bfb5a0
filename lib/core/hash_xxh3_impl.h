// XXH3-64 compiled for one instruction set: included by hash_xxh3_{avx2,avx512}.cpp,
// each built with its own -m flags (lib/CMakeLists.txt). xxHash picks its vector code from
// those flags at compile time. Debian's libxxhash has its SSE2 build behind the plain entry
// points and a run-time dispatch (XXH3_64bits_withSeed_dispatch); on gigabyte buffers both
// are slower than these builds (README "Hashing", bench/xxh3_bench.cpp), so checksums of
// large sections are hashed here; a CPU without AVX2 uses the library's SSE2 build.
// The value does not depend on the instruction set: XXH3 is defined bit for bit.
#define XXH_INLINE_ALL
#define XXH_STATIC_LINKING_ONLY
#include <xxhash.h>

#include <cstddef>
#include <cstdint>

#ifndef ICHEAT_XXH3_NAME
#error "define ICHEAT_XXH3_NAME before including hash_xxh3_impl.h"
#endif

namespace icheat::detail {
std::uint64_t ICHEAT_XXH3_NAME(const void* data, std::size_t size, std::uint64_t seed) {
  return XXH3_64bits_withSeed(data, size, seed);
}
}  // namespace icheat::detail
