// Content hashes (xxHash XXH3-64) for file checksums and input provenance.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace icheat {

// Inputs of kParallelHashBytes or more with seed 0 (every checksum and content hash) are hashed on all cores:
// the same value, from xxHash's own long-input loop split at its blocks (detail::Xxh3Parts).
inline constexpr std::size_t kParallelHashBytes = std::size_t{4} << 20;
std::uint64_t hash_bytes(std::span<const std::byte> bytes, std::uint64_t seed = 0);
std::uint64_t hash_bytes(const void* data, std::size_t size, std::uint64_t seed = 0);
// Hash of a whole file's content; throws InputError naming the file if it cannot be read.
std::uint64_t hash_file(const std::string& path);
namespace detail {
// hash_bytes' builds for AVX2 and AVX-512 (hash_xxh3_impl.h; without either it calls libxxhash, whose SSE2 build
// is as fast as an in-tree one); public for the test that they agree with libxxhash.
std::uint64_t xxh3_avx2(const void* data, std::size_t size, std::uint64_t seed);
std::uint64_t xxh3_avx512(const void* data, std::size_t size, std::uint64_t seed);

// XXH3-64 of a long input (seed 0) in parts. Its loop adds each 1024-byte block's accumulation to 8 accumulator
// lanes and then scrambles them; the addition does not depend on the lanes, so the blocks' sums can be computed
// anywhere, in any order, and folded in order afterwards. For `size` bytes (more than 240): acc starts at
// initial_acc; fold() the sums of blocks 0 .. (size - 1) / kXxh3BlockBytes - 1 in order; finish() hashes the
// last partial block and stripe and merges. The value is XXH3_64bits(data, size) bit for bit.
inline constexpr std::size_t kXxh3BlockBytes = 1024;
inline constexpr int kXxh3Lanes = 8;
struct Xxh3Parts {
  std::uint64_t initial_acc[kXxh3Lanes];
  // kXxh3Lanes sums per block of `count` whole blocks from `blocks`.
  void (*block_sums)(const std::byte* blocks, std::size_t count, std::uint64_t* sums);
  // acc += a block's sums, then scrambled; for `count` blocks in order.
  void (*fold)(std::uint64_t* acc, const std::uint64_t* sums, std::size_t count);
  // The hash of all `size` bytes of `data`, given acc with every whole block but the last partial one folded.
  std::uint64_t (*finish)(const std::uint64_t* acc, const std::byte* data, std::size_t size);
};
Xxh3Parts xxh3_parts_avx2();
Xxh3Parts xxh3_parts_avx512();
// hash_bytes' parallel path (seed 0, any size over 240 bytes); public for the test that it equals libxxhash.
std::uint64_t xxh3_parallel(const void* data, std::size_t size);
}  // namespace detail
// 16 lower-case hex digits.
std::string hex64(std::uint64_t value);

}  // namespace icheat
