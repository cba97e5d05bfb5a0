// Sparse Haar rows rebuilt to sample-domain values in O(K + m): the matrix update's inverse transform.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace icheat {

// Sparse RGB rows in the Haar basis of haar.h rebuilt into m sample-domain values per channel. Each coefficient is a
// step function on its support (+c/√w on the left half, −c/√w on the right), so a difference array and one prefix
// sum over m rebuild all three channels in one pass: O(K + m) per row instead of a level-by-level inverse per
// channel. Equal to reconstruct() up to double rounding. Reusable, one per thread; discard it after an exception.
class SparseHaarSynthesizer {
 public:
  explicit SparseHaarSynthesizer(std::size_t m);
  // A sparse row: `count` coefficients (any order) with RGB values value[3k..3k+3).
  struct Row {
    const std::uint32_t* index = nullptr;
    const float* value = nullptr;
    std::size_t count = 0;
  };
  // Channel c of the row goes to out[c·m .. c·m + m).
  void synthesize(const std::uint32_t* index, const float* value, std::size_t count, double* out);
  // The matrix update's row E = D∘T + O per channel, all three rows rebuilt in one pass (nine independent running
  // sums: the prefix sums are latency-bound one by one).
  void synthesize_update(Row t, Row d, Row o, double* out);

 private:
  // Adds row `r`'s steps into slots [slot, slot + 3) of a `stride`-wide interleaved difference array; returns the
  // scaling coefficient's constant per channel.
  void scatter(Row r, std::size_t stride, std::size_t slot, double* constant);

  std::size_t m_, size_;
  int levels_;
  std::vector<double> inv_sqrt_width_;  // 1/√(M / 2^l) per level l, and 1/√M for the scaling coefficient
  std::vector<double> diff_;            // up to 9 × m steps, interleaved; all zero between calls
};

}  // namespace icheat
