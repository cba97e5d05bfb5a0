// xxHash wrappers.
#include "core/hash.h"

#include <xxhash.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <vector>

#include "core/error.h"
#include "core/parallel.h"

namespace icheat {

namespace {
using Xxh3 = std::uint64_t (*)(const void*, std::size_t, std::uint64_t);
std::uint64_t library_xxh3(const void* data, std::size_t size, std::uint64_t seed) {
  return XXH3_64bits_withSeed(data, size, seed);
}
// The widest build this CPU runs; every one gives the same value.
Xxh3 widest_xxh3() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512f")) return detail::xxh3_avx512;
  if (__builtin_cpu_supports("avx2")) return detail::xxh3_avx2;
  return library_xxh3;
}
bool has_avx2() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2");
}
}  // namespace

std::uint64_t detail::xxh3_parallel(const void* data, std::size_t size) {
  static const Xxh3Parts parts = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") ? xxh3_parts_avx512() : xxh3_parts_avx2();
  }();
  const auto* bytes = static_cast<const std::byte*>(data);
  std::uint64_t acc[kXxh3Lanes];
  std::copy(std::begin(parts.initial_acc), std::end(parts.initial_acc), acc);
  // Windows of blocks: their sums on all cores (1 MiB per task, each task touching its own pages of a fresh
  // mapping), then folded in order on this thread. A window's sums are 1/16 of its bytes.
  constexpr std::size_t kTaskBlocks = 1024, kWindowBlocks = 32 * kTaskBlocks;
  std::size_t blocks = (size - 1) / kXxh3BlockBytes;
  std::vector<std::uint64_t> sums(std::min(blocks, kWindowBlocks) * kXxh3Lanes);
  for (std::size_t first = 0; first < blocks; first += kWindowBlocks) {
    std::size_t count = std::min(kWindowBlocks, blocks - first);
    parallel_chunks(count, kTaskBlocks, [&](std::size_t b0, std::size_t b1) {
      parts.block_sums(bytes + (first + b0) * kXxh3BlockBytes, b1 - b0, sums.data() + b0 * kXxh3Lanes);
    });
    parts.fold(acc, sums.data(), count);
  }
  return parts.finish(acc, bytes, size);
}

std::uint64_t hash_bytes(const void* data, std::size_t size, std::uint64_t seed) {
  static const Xxh3 xxh3 = widest_xxh3();
  static const bool parallel = has_avx2();
  if (parallel && seed == 0 && size >= kParallelHashBytes) return detail::xxh3_parallel(data, size);
  return xxh3(data, size, seed);
}

std::uint64_t hash_bytes(std::span<const std::byte> bytes, std::uint64_t seed) {
  return hash_bytes(bytes.data(), bytes.size(), seed);
}

std::uint64_t hash_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot be opened for reading");
  XXH3_state_t* state = XXH3_createState();
  XXH3_64bits_reset(state);
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), std::streamsize(buffer.size()));
    XXH3_64bits_update(state, buffer.data(), std::size_t(in.gcount()));
  }
  std::uint64_t h = XXH3_64bits_digest(state);
  XXH3_freeState(state);
  return h;
}

std::string hex64(std::uint64_t value) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(value));
  return text;
}

}  // namespace icheat
