// The orthonormal Haar basis over the gather index: transforms and sparse rows (see haar.h; DESIGN §5).
#include "wavelet/haar.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <string>

#include "core/error.h"
#include "wavelet/haar_kernels.h"

namespace icheat {

using namespace haar_kernels;

std::size_t haar_size(std::size_t m) { return m <= 1 ? 1 : std::bit_ceil(m); }

void haar_forward(std::span<double> v, std::span<double> scratch) {
  std::size_t size = v.size();
  require(is_power_of_two(size), "haar_forward: the length must be a power of two");
  require(scratch.size() >= size, "haar_forward: scratch is shorter than the row");
  if (size == 1) return;
  std::size_t half = size / 2;
  // The first level cannot write its details into v's upper half while that half is still input, so they pass
  // through the scratch's upper half; later levels read only the averages.
  analyze_level(v.data(), half, scratch.data(), scratch.data() + half);
  std::memcpy(v.data() + half, scratch.data() + half, half * sizeof(double));
  analyze_rest(scratch.data(), scratch.data() + half, half, v.data());
}

void haar_inverse(std::span<double> v, std::span<double> scratch) {
  std::size_t size = v.size();
  require(is_power_of_two(size), "haar_inverse: the length must be a power of two");
  require(scratch.size() >= size, "haar_inverse: scratch is shorter than the row");
  if (size == 1) return;
  std::size_t half = size / 2;
  // The last level writes all of v, so its details are first copied to the scratch half the averages are not in.
  double* average = synthesize_to_last(v.data(), size, scratch.data(), scratch.data() + half);
  std::memcpy(scratch.data() + half, v.data() + half, half * sizeof(double));
  synthesize_level(average, scratch.data() + half, half, v.data());
}

void haar_forward(std::span<double> v) { haar_forward(v, thread_scratch(v.size())); }
void haar_inverse(std::span<double> v) { haar_inverse(v, thread_scratch(v.size())); }

void haar_forward_padded(std::span<const double> samples, std::span<double> coefficients, std::span<double> scratch) {
  std::size_t m = samples.size(), size = coefficients.size();
  require(size == haar_size(m), "haar_forward_padded: coefficients.size() must be haar_size(samples.size())");
  require(scratch.size() >= size, "haar_forward_padded: scratch is shorter than the padded row");
  std::size_t tile = std::min(size, kTile), tiles = size / tile;
  if (tiles == 1) {
    coefficients[0] = forward_tile(samples.data(), m, size, 0, tile, coefficients.data(), scratch.data());
    return;
  }
  double* average = scratch.data() + tile;  // fits: tile + 1.5·tiles <= size once there are two tiles or more
  for (std::size_t t = 0; t < tiles; ++t)
    average[t] = forward_tile(samples.data(), m, size, t * tile, tile, coefficients.data(), scratch.data());
  analyze_rest(average, average + tiles, tiles, coefficients.data());
}

void haar_inverse_truncated(std::span<const double> coefficients, std::span<double> samples,
                            std::span<double> scratch) {
  std::size_t size = coefficients.size(), m = samples.size();
  require(is_power_of_two(size), "haar_inverse_truncated: the coefficient count must be a power of two");
  require(m <= size, "haar_inverse_truncated: more samples than coefficients");
  require(scratch.size() >= size, "haar_inverse_truncated: scratch is shorter than the padded row");
  if (m == 0) return;
  if (size == 1) {
    samples[0] = coefficients[0];
    return;
  }
  std::size_t half = size / 2;
  const double* average = synthesize_to_last(coefficients.data(), size, scratch.data(), scratch.data() + half);
  const double* detail = coefficients.data() + half;
  std::size_t pairs = m / 2;
  synthesize_level(average, detail, pairs, samples.data());
  if (m % 2) samples[m - 1] = (average[pairs] + detail[pairs]) * kInvSqrt2;
}

double sparse_dot(const CulledRow& row, int channels, int c, std::span<const double> dense_coefficients) {
  require(channels >= 1 && channels <= 3 && c >= 0 && c < channels, "sparse_dot: bad channel");
  require(row.value.size() == row.index.size() * static_cast<std::size_t>(channels),
          "sparse_dot: value count does not match index count × channels");
  require(row.index.empty() || row.index.back() < dense_coefficients.size(),  // indices ascend
          "sparse_dot: coefficient index beyond the dense vector");
  double sum = 0;
  for (std::size_t i = 0; i < row.index.size(); ++i)
    sum += static_cast<double>(row.value[i * channels + c]) * dense_coefficients[row.index[i]];
  return sum;
}

void reconstruct(const CulledRow& row, int channels, int c, std::size_t m, std::span<double> out) {
  require(channels >= 1 && channels <= 3 && c >= 0 && c < channels, "reconstruct: bad channel");
  require(row.value.size() == row.index.size() * static_cast<std::size_t>(channels),
          "reconstruct: value count does not match index count × channels");
  require(out.size() >= m, "reconstruct: output shorter than m");
  std::size_t size = haar_size(m);
  std::vector<double>& buffer = thread_scratch(2 * size);
  std::span<double> dense(buffer.data(), size), scratch(buffer.data() + size, size);
  std::fill(dense.begin(), dense.end(), 0.0);
  for (std::size_t i = 0; i < row.index.size(); ++i) {
    require(row.index[i] < size, "reconstruct: coefficient index beyond haar_size(m)");
    dense[row.index[i]] = row.value[i * channels + c];
  }
  haar_inverse_truncated(dense, out.first(m), scratch);
}

}  // namespace icheat
