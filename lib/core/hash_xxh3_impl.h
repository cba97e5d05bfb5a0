// XXH3-64 compiled for one instruction set: included by hash_xxh3_{avx2,avx512}.cpp,
// each built with its own -m flags (lib/CMakeLists.txt). xxHash picks its vector code from
// those flags at compile time. Debian's libxxhash has its SSE2 build behind the plain entry
// points and a run-time dispatch (XXH3_64bits_withSeed_dispatch); on gigabyte buffers both
// are slower than these builds (README "Hashing", bench/xxh3_bench.cpp), so checksums of
// large sections are hashed here; a CPU without AVX2 uses the library's SSE2 build.
// The value does not depend on the instruction set: XXH3 is defined bit for bit.
// XXH_SECRET_LASTACC_START and XXH_SECRET_MERGEACCS_START are defined inside xxhash.h's functions, and
// XXH3_kSecret, XXH3_accumulate, XXH3_accumulate_512, XXH3_scrambleAcc and XXH3_mergeAccs are its inline
// internals (xxHash 0.8): the parts below are its long-input loop, so a version that renames them fails to build
// here, and one that changed them would fail the test that the parts' hash equals libxxhash's.
#define XXH_INLINE_ALL
#define XXH_STATIC_LINKING_ONLY
#include <xxhash.h>

#include <cstddef>
#include <cstdint>

#include "core/hash.h"

#if !defined(ICHEAT_XXH3_NAME) || !defined(ICHEAT_XXH3_PARTS_NAME)
#error "define ICHEAT_XXH3_NAME and ICHEAT_XXH3_PARTS_NAME before including hash_xxh3_impl.h"
#endif

namespace icheat::detail {
std::uint64_t ICHEAT_XXH3_NAME(const void* data, std::size_t size, std::uint64_t seed) {
  return XXH3_64bits_withSeed(data, size, seed);
}

// XXH3_hashLong_64b_internal's loop (xxhash.h) with the default secret, taken apart at its blocks (Xxh3Parts).
namespace {
static_assert(kXxh3BlockBytes == XXH_STRIPE_LEN * ((XXH_SECRET_DEFAULT_SIZE - XXH_STRIPE_LEN) / XXH_SECRET_CONSUME_RATE));
constexpr std::size_t kStripesPerBlock = kXxh3BlockBytes / XXH_STRIPE_LEN;

void block_sums(const std::byte* blocks, std::size_t count, std::uint64_t* sums) {
  for (std::size_t b = 0; b < count; ++b) {
    XXH_ALIGN(XXH_ACC_ALIGN) xxh_u64 acc[XXH_ACC_NB] = {};
    XXH3_accumulate(acc, reinterpret_cast<const xxh_u8*>(blocks) + b * kXxh3BlockBytes, XXH3_kSecret,
                    kStripesPerBlock, XXH3_accumulate_512);
    for (std::size_t lane = 0; lane < XXH_ACC_NB; ++lane) sums[b * XXH_ACC_NB + lane] = acc[lane];
  }
}

void fold(std::uint64_t* acc, const std::uint64_t* sums, std::size_t count) {
  XXH_ALIGN(XXH_ACC_ALIGN) xxh_u64 a[XXH_ACC_NB];
  for (std::size_t lane = 0; lane < XXH_ACC_NB; ++lane) a[lane] = acc[lane];
  for (std::size_t b = 0; b < count; ++b) {
    for (std::size_t lane = 0; lane < XXH_ACC_NB; ++lane) a[lane] += sums[b * XXH_ACC_NB + lane];
    XXH3_scrambleAcc(a, XXH3_kSecret + XXH_SECRET_DEFAULT_SIZE - XXH_STRIPE_LEN);
  }
  for (std::size_t lane = 0; lane < XXH_ACC_NB; ++lane) acc[lane] = a[lane];
}

std::uint64_t finish(const std::uint64_t* acc, const std::byte* data, std::size_t size) {
  XXH_ALIGN(XXH_ACC_ALIGN) xxh_u64 a[XXH_ACC_NB];
  for (std::size_t lane = 0; lane < XXH_ACC_NB; ++lane) a[lane] = acc[lane];
  const auto* input = reinterpret_cast<const xxh_u8*>(data);
  std::size_t blocks = (size - 1) / kXxh3BlockBytes;
  std::size_t stripes = ((size - 1) - kXxh3BlockBytes * blocks) / XXH_STRIPE_LEN;
  XXH3_accumulate(a, input + blocks * kXxh3BlockBytes, XXH3_kSecret, stripes, XXH3_accumulate_512);
  XXH3_accumulate_512(a, input + size - XXH_STRIPE_LEN,
                      XXH3_kSecret + XXH_SECRET_DEFAULT_SIZE - XXH_STRIPE_LEN - XXH_SECRET_LASTACC_START);
  return XXH3_mergeAccs(a, XXH3_kSecret + XXH_SECRET_MERGEACCS_START, static_cast<xxh_u64>(size) * XXH_PRIME64_1);
}
}  // namespace

Xxh3Parts ICHEAT_XXH3_PARTS_NAME() {
  static_assert(XXH_ACC_NB == kXxh3Lanes);
  return {XXH3_INIT_ACC, block_sums, fold, finish};
}
}  // namespace icheat::detail
