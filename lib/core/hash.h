// Content hashes (xxHash XXH3-64) for file checksums and input provenance.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace icheat {

std::uint64_t hash_bytes(std::span<const std::byte> bytes, std::uint64_t seed = 0);
std::uint64_t hash_bytes(const void* data, std::size_t size, std::uint64_t seed = 0);
// Hash of a whole file's content; throws InputError naming the file if it cannot be read.
std::uint64_t hash_file(const std::string& path);
namespace detail {
// hash_bytes' builds for AVX2 and AVX-512 (hash_xxh3_impl.h; without either it calls libxxhash, whose SSE2 build
// is as fast as an in-tree one); public for the test that they agree with libxxhash.
std::uint64_t xxh3_avx2(const void* data, std::size_t size, std::uint64_t seed);
std::uint64_t xxh3_avx512(const void* data, std::size_t size, std::uint64_t seed);
}  // namespace detail
// 16 lower-case hex digits.
std::string hex64(std::uint64_t value);

}  // namespace icheat
