// Deterministic random numbers: PCG32 streams keyed by (seed, sample index), so every
// pixel or sample draws the same numbers whatever thread computes it.
#pragma once

#include <cstdint>

namespace icheat {

inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t stream) {
    state_ = 0;
    inc_ = (splitmix64(stream ^ 0x5851f42d4c957f2dull) << 1u) | 1u;
    next_u32();
    state_ += splitmix64(seed);
    next_u32();
  }
  std::uint32_t next_u32() {
    std::uint64_t old = state_;
    state_ = old * 6364136223846793005ull + inc_;
    auto xorshifted = static_cast<std::uint32_t>(((old >> 18u) ^ old) >> 27u);
    auto rot = static_cast<std::uint32_t>(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
  }
  // Uniform in [0, 1), never 1.
  float next_float() { return float(next_u32() >> 8) * 0x1p-24f; }
  double next_double() {
    std::uint64_t hi = next_u32(), lo = next_u32();
    return double(((hi << 32) | lo) >> 11) * 0x1p-53;
  }

 private:
  std::uint64_t state_, inc_;
};

}  // namespace icheat
