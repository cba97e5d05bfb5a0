// XXH3-64 throughput of every build this machine can run, on one thread: Debian's libxxhash (its SSE2 build and its
// run-time dispatch, XXH3_64bits_withSeed_dispatch from xxh_x86dispatch.h), the project's own builds per instruction
// set (core/hash_xxh3_*.cpp) and hash_bytes, which picks one of them at run time, and which takes its parallel path
// (detail::xxh3_parallel, all cores, seed 0) for the 1 GiB buffer; that path is timed alone too. The buffer is 1 GiB (from memory)
// and 256 KiB (from cache, hashed until 1 GiB has passed). Rounds interleave the builds, so a busy neighbour slows
// all of them alike; the figure is the median of 5 rounds. Every build must give the same value, else exit 1.
#include <xxh_x86dispatch.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <vector>

#include "core/hash.h"

namespace {

using Xxh3 = std::uint64_t (*)(const void*, std::size_t, std::uint64_t);

struct Build {
  const char* name;
  Xxh3 hash;
  bool runs;
};

std::uint64_t library_plain(const void* data, std::size_t size, std::uint64_t seed) {
  // xxh_x86dispatch.h renames XXH3_64bits_withSeed to the dispatch; the parentheses keep the library's own symbol.
  return (XXH3_64bits_withSeed)(data, size, seed);
}
std::uint64_t library_dispatch(const void* data, std::size_t size, std::uint64_t seed) {
  return XXH3_64bits_withSeed_dispatch(data, size, seed);
}
std::uint64_t project_choice(const void* data, std::size_t size, std::uint64_t seed) {
  return icheat::hash_bytes(data, size, seed);
}
// The parallel path has no seed: seeded calls (the checks below, the cached column) go to libxxhash.
std::uint64_t project_parallel(const void* data, std::size_t size, std::uint64_t seed) {
  return seed == 0 && size > 240 ? icheat::detail::xxh3_parallel(data, size) : library_plain(data, size, seed);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main() {
  __builtin_cpu_init();
  const bool avx2 = __builtin_cpu_supports("avx2"), avx512 = __builtin_cpu_supports("avx512f");
  std::printf("cpu: avx2 %s, avx512f %s\n", avx2 ? "yes" : "no", avx512 ? "yes" : "no");
  std::vector<Build> builds = {
      {"libxxhash XXH3_64bits_withSeed (SSE2)", library_plain, true},
      {"libxxhash XXH3_64bits_withSeed_dispatch", library_dispatch, true},
      {"in-tree avx2", icheat::detail::xxh3_avx2, avx2},
      {"in-tree avx512", icheat::detail::xxh3_avx512, avx512},
      {"hash_bytes (run-time choice)", project_choice, true},
      {"xxh3_parallel (all cores)", project_parallel, avx2},
  };

  const std::size_t total = std::size_t{1} << 30;
  std::vector<unsigned char> buffer(total);
  std::uint64_t x = 0x9e3779b97f4a7c15ull;
  for (std::size_t i = 0; i < total; i += 8) {
    x ^= x << 13, x ^= x >> 7, x ^= x << 17;
    std::memcpy(&buffer[i], &x, 8);
  }

  int failures = 0;
  for (std::size_t size : {std::size_t{0}, std::size_t{1}, std::size_t{17}, std::size_t{129}, std::size_t{241},
                           std::size_t{1000}, std::size_t{65537}, total}) {
    for (std::uint64_t seed : {std::uint64_t{7}, std::uint64_t{0}}) {
      std::uint64_t want = library_plain(buffer.data(), size, seed);
      for (const auto& b : builds)
        if (b.runs && b.hash(buffer.data(), size, seed) != want) {
          std::printf("MISMATCH: %s differs from libxxhash at %zu bytes, seed %llu\n", b.name, size,
                      static_cast<unsigned long long>(seed));
          ++failures;
        }
    }
  }

  const std::size_t small = std::size_t{256} << 10;
  std::printf("%-42s %14s %14s\n", "GB/s, median of 5", "1 GiB buffer", "256 KiB buffer");
  std::vector<std::vector<double>> large(builds.size()), cached(builds.size());
  volatile std::uint64_t sink = 0;
  for (int round = -1; round < 5; ++round)  // round -1 warms pages, caches and clocks
    for (std::size_t k = 0; k < builds.size(); ++k) {
      if (!builds[k].runs) continue;
      auto t0 = std::chrono::steady_clock::now();
      sink = sink + builds[k].hash(buffer.data(), total, 0);
      auto t1 = std::chrono::steady_clock::now();
      for (std::size_t done = 0; done < total; done += small) sink = sink + builds[k].hash(buffer.data(), small, done);
      auto t2 = std::chrono::steady_clock::now();
      if (round < 0) continue;
      large[k].push_back(double(total) / std::chrono::duration<double>(t1 - t0).count() / 1e9);
      cached[k].push_back(double(total) / std::chrono::duration<double>(t2 - t1).count() / 1e9);
    }
  for (std::size_t k = 0; k < builds.size(); ++k)
    if (builds[k].runs)
      std::printf("%-42s %14.2f %14.2f\n", builds[k].name, median(large[k]), median(cached[k]));
    else
      std::printf("%-42s %14s %14s\n", builds[k].name, "-", "-");
  return failures ? 1 : 0;
}
