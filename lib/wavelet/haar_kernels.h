// The kernels shared by the Haar transforms (haar.cpp) and the row compressor
// (row_compressor.cpp): analysis and synthesis levels, the cache-blocked tile transform,
// energy passes and the one coefficient ranking. Internal to wavelet/.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "core/error.h"

namespace icheat::haar_kernels {

inline constexpr double kInvSqrt2 = 0.70710678118654752440084436210484903928;

inline void require(bool condition, const char* fact) {
  if (!condition) throw RuntimeError("", std::string("haar: ") + fact);
}

inline bool is_power_of_two(std::size_t n) { return n != 0 && (n & (n - 1)) == 0; }

// One analysis level: 2·half inputs to half averages and half details. The buffers never overlap, so the loop
// vectorizes.
// The input may be float (a sparse row's dense tile): each value is widened exactly to double first.
template <class T>
inline __attribute__((always_inline)) void analyze_level(const T* __restrict in, std::size_t half,
                                                         double* __restrict average, double* __restrict detail) {
  for (std::size_t i = 0; i < half; ++i) {
    double a = in[2 * i], b = in[2 * i + 1];
    average[i] = (a + b) * kInvSqrt2;
    detail[i] = (a - b) * kInvSqrt2;
  }
}

// Two analysis levels in one pass: 4·quads inputs to 2·quads fine details, quads coarse details and quads averages.
// The same operations on the same values as two analyze_level calls (so bit-identical), without writing and
// re-reading the intermediate averages.
template <class T>
inline __attribute__((always_inline)) void analyze_two_levels(const T* __restrict in, std::size_t quads,
                                                              double* __restrict average, double* __restrict fine,
                                                              double* __restrict coarse) {
  for (std::size_t i = 0; i < quads; ++i) {
    double a0 = in[4 * i], a1 = in[4 * i + 1], a2 = in[4 * i + 2], a3 = in[4 * i + 3];
    double s0 = (a0 + a1) * kInvSqrt2, s1 = (a2 + a3) * kInvSqrt2;
    fine[2 * i] = (a0 - a1) * kInvSqrt2;
    fine[2 * i + 1] = (a2 - a3) * kInvSqrt2;
    average[i] = (s0 + s1) * kInvSqrt2;
    coarse[i] = (s0 - s1) * kInvSqrt2;
  }
}

// The levels after the first: n averages in `a` down to one. Details go straight to their final places in `out`
// (out[n/2..n), ..., out[1]), averages ping-pong between `a` and `b` (b holds >= n/2).
inline void analyze_rest(double* a, double* b, std::size_t n, double* out) {
  while (n > 1) {
    std::size_t half = n / 2;
    analyze_level(a, half, b, out + half);
    std::swap(a, b);
    n = half;
  }
  out[0] = a[0];
}

// One analysis level over sparse nodes: n nodes at ascending positions pos with C values each (val[i·C + c]) to their
// parents, in place (a parent is written no later than its first child is read). An absent node is the dense
// transform's +0 (every absent subtree averages to +0), and the dense operations are done on it literally, so that
// even the signs of zeros match: (a + 0)·r and (a − 0)·r, (0 + b)·r and (0 − b)·r. The one exception is the dense
// forward_tile's last odd sample, the sample at `lone` (if m is odd), whose average and detail it takes as a·r:
// pass its position in the first level of its tile, else a value no node has. detail(q, d) receives each parent's
// C details in ascending q. Returns the parent count.
template <int C, class Detail>
std::size_t analyze_sparse_level(std::uint32_t* pos, double* val, std::size_t n, std::uint32_t lone,
                                 const Detail& detail) {
  std::size_t out = 0;
  for (std::size_t i = 0; i < n; ++out) {
    std::uint32_t p = pos[i];
    double average[C], difference[C];
    if ((p & 1) == 0 && i + 1 < n && pos[i + 1] == p + 1) {
      for (int c = 0; c < C; ++c) {
        double a = val[i * C + c], b = val[(i + 1) * C + c];
        average[c] = (a + b) * kInvSqrt2;
        difference[c] = (a - b) * kInvSqrt2;
      }
      i += 2;
    } else if ((p & 1) == 0) {
      if (p == lone) {
        for (int c = 0; c < C; ++c) average[c] = difference[c] = val[i * C + c] * kInvSqrt2;
      } else {
        for (int c = 0; c < C; ++c) {
          double a = val[i * C + c];
          average[c] = (a + 0.0) * kInvSqrt2;
          difference[c] = (a - 0.0) * kInvSqrt2;
        }
      }
      ++i;
    } else {
      for (int c = 0; c < C; ++c) {
        double b = val[i * C + c];
        average[c] = (0.0 + b) * kInvSqrt2;
        difference[c] = (0.0 - b) * kInvSqrt2;
      }
      ++i;
    }
    pos[out] = p >> 1;
    for (int c = 0; c < C; ++c) val[out * C + c] = average[c];
    detail(p >> 1, difference);
  }
  return out;
}

// One synthesis level: half averages and half details to 2·half outputs.
inline void synthesize_level(const double* __restrict average, const double* __restrict detail, std::size_t half,
                      double* __restrict out) {
  for (std::size_t i = 0; i < half; ++i) {
    double a = average[i], d = detail[i];
    out[2 * i] = (a + d) * kInvSqrt2;
    out[2 * i + 1] = (a - d) * kInvSqrt2;
  }
}

// The levels before the last: from coefficients[0] up to the M/2 averages the last level needs, ping-ponging
// between `a` and `b` (M/2 each) so that they end in `a` (the in-place inverse needs `b` free for the last level).
inline double* synthesize_to_last(const double* coefficients, std::size_t size, double* a, double* b) {
  int levels = std::countr_zero(size) - 1;  // synthesis steps from 1 average to size/2
  double* cur = levels % 2 == 0 ? a : b;
  double* other = cur == a ? b : a;
  cur[0] = coefficients[0];
  for (std::size_t n = 1; n < size / 2; n *= 2) {
    synthesize_level(cur, coefficients + n, n, other);
    std::swap(cur, other);
  }
  return cur;
}

// Columns per tile of the cache-blocked forward transform: a tile's samples and level buffers stay in L1 (16 + 12
// KiB), so each sample is read once and each coefficient written once however long the row, instead of every level
// streaming the row's averages through L2/L3 again.
inline constexpr std::size_t kTile = 2048;

// Columns [begin, begin + tile) of a zero-padded row of `size` columns through log2(tile) levels, the first `valid`
// of them real samples (at tile_samples[0, valid)): the details go to their final places in out, the tile's average
// is returned. scratch holds >= tile doubles. Built per instruction set (haar_kernels.cpp).
double forward_tile_samples(const double* tile_samples, std::size_t valid, std::size_t size, std::size_t begin,
                            std::size_t tile, double* out, double* scratch);
double forward_tile_samples(const float* tile_samples, std::size_t valid, std::size_t size, std::size_t begin,
                            std::size_t tile, double* out, double* scratch);

// n entries of C interleaved float channels (in[k·C + c]) into C float planes `stride` apart (out[c·stride + k]):
// the dense tile path's scatter for a run of contiguous columns, vectorised in the clones.
template <int C>
inline __attribute__((always_inline)) void spread_run_body(const float* __restrict in, std::size_t n,
                                                           float* __restrict out, std::size_t stride) {
  for (std::size_t k = 0; k < n; ++k)
    for (int c = 0; c < C; ++c) out[std::size_t(c) * stride + k] = in[k * C + c];
}
// spread_run_body<3>, built per instruction set (haar_kernels.cpp).
void spread_run_3(const float* __restrict in, std::size_t n, float* __restrict out, std::size_t stride);
template <int C>
void spread_run(const float* in, std::size_t n, float* out, std::size_t stride) {
  if constexpr (C == 3) {
    spread_run_3(in, n, out, stride);
  } else {
    spread_run_body<C>(in, n, out, stride);
  }
}

// The same for a row of m samples.
inline double forward_tile(const double* samples, std::size_t m, std::size_t size, std::size_t begin, std::size_t tile,
                    double* out, double* scratch) {
  std::size_t valid = m > begin ? std::min(m - begin, tile) : 0;
  return forward_tile_samples(valid ? samples + begin : samples, valid, size, begin, tile, out, scratch);
}

// The per-tile energy pass in two-double GCC/Clang vector extensions (SSE2, which is all the build may assume, or
// NEON): the auto-vectorizer leaves max reductions scalar under IEEE semantics.
using Double2 = double __attribute__((vector_size(16)));
inline constexpr std::size_t kBlock = 16;

inline Double2 load2(const double* p) {
  Double2 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// Coefficients [begin, begin + n) of C channels, whole blocks: adds their squares to the lanes and records each
// block's largest energy sum_c coef_c², formed exactly as offer() forms it (so a block whose maximum falls short of
// the bar holds nothing that could enter). Written in eight-double vectors, lane j = coefficient k ≡ j (mod 8), which
// is the lanes' own layout (lanes[c][(k % 8) / 2][k % 2]): each lane adds k, then k + 8, as the two-double code did,
// so the sums are the same bits; a maximum does not depend on the order. One op per vector in the AVX-512 clone,
// four SSE2 ops in the default one.
using Double8 = double __attribute__((vector_size(64)));

// block_energies_body<C>, built per instruction set (haar_kernels.cpp).
void block_energies_1(const double* const (&c)[3], std::size_t begin, std::size_t n, Double2 (&lanes)[3][4],
                      double* block_max);
void block_energies_2(const double* const (&c)[3], std::size_t begin, std::size_t n, Double2 (&lanes)[3][4],
                      double* block_max);
void block_energies_3(const double* const (&c)[3], std::size_t begin, std::size_t n, Double2 (&lanes)[3][4],
                      double* block_max);

template <int C>
void block_energies(const double* const (&c)[3], std::size_t begin, std::size_t n, Double2 (&lanes)[3][4],
                    double* block_max) {
  if constexpr (C == 1) block_energies_1(c, begin, n, lanes, block_max);
  if constexpr (C == 2) block_energies_2(c, begin, n, lanes, block_max);
  if constexpr (C == 3) block_energies_3(c, begin, n, lanes, block_max);
}

// Deterministic sum of the squares of the coefficients whose mask is 0: eight lanes in index order, combined
// pairwise (eight independent chains also vectorize, which one strict left-to-right sum may not).
inline double sum_squares_unmasked(const double* x, const std::uint8_t* mask, std::size_t n) {
  double lane[8] = {};
  std::size_t k = 0;
  for (; k + 8 <= n; k += 8)
    for (int j = 0; j < 8; ++j) {
      double v = mask[k + j] ? 0.0 : x[k + j];
      lane[j] += v * v;
    }
  for (int j = 0; k < n; ++k, ++j) {
    double v = mask[k] ? 0.0 : x[k];
    lane[j] += v * v;
  }
  return ((lane[0] + lane[1]) + (lane[2] + lane[3])) + ((lane[4] + lane[5]) + (lane[6] + lane[7]));
}

// The same sum over the n coefficients at ascending indices index[0, n) (every other one is 0, and adds nothing):
// each in the lane of its index, so bit-identical to sum_squares_unmasked over the dense row.
inline double sum_squares_unmasked_sparse(const double* x, const std::uint32_t* index, const std::uint8_t* mask,
                                   std::size_t n) {
  double lane[8] = {};
  for (std::size_t p = 0; p < n; ++p) {
    std::uint32_t k = index[p];
    double v = mask[k] ? 0.0 : x[k];
    lane[k % 8] += v * v;
  }
  return ((lane[0] + lane[1]) + (lane[2] + lane[3])) + ((lane[4] + lane[5]) + (lane[6] + lane[7]));
}

inline double relative(double dropped, double total) { return total > 0 ? std::sqrt(dropped) / std::sqrt(total) : 0.0; }

// The one ranking of coefficients: larger key first, ties to the lower index (so results never depend on the
// selection algorithm).
inline bool ranks_above(double key_a, std::uint32_t a, double key_b, std::uint32_t b) {
  return (key_a > key_b) | ((key_a == key_b) & (a < b));  // branch-free: the outcome is unpredictable in partitions
}

inline std::vector<double>& thread_scratch(std::size_t n) {
  thread_local std::vector<double> buffer;
  if (buffer.size() < n) buffer.resize(n);
  return buffer;
}

}  // namespace icheat::haar_kernels
