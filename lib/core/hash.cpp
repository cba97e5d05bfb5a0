// xxHash wrappers.
#include "core/hash.h"

#include <xxhash.h>

#include <cstdio>
#include <fstream>
#include <vector>

#include "core/error.h"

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
}  // namespace

std::uint64_t hash_bytes(const void* data, std::size_t size, std::uint64_t seed) {
  static const Xxh3 xxh3 = widest_xxh3();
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
