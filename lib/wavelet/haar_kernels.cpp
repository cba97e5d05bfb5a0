// The kernels of haar_kernels.h that are built per instruction set and chosen at run time.
#include "wavelet/haar_kernels.h"

#include "core/vector_clones.h"

namespace icheat::haar_kernels {

// Columns [begin, begin + tile) of a zero-padded row of `size` columns through log2(tile) levels, the first `valid`
// of them real samples (at tile_samples[0, valid)): the details go to their final places in out, the tile's average
// is returned. scratch holds >= tile doubles. The samples are doubles (dense rows) or floats (a sparse row's dense
// tiles); either way the same operations on the same values. Floats halve the bytes the dense tile path spreads,
// reads and clears again, which is what it waits on.
template <class T>
inline __attribute__((always_inline)) double forward_tile_body(const T* tile_samples, std::size_t valid,
                                                               std::size_t size, std::size_t begin, std::size_t tile,
                                                               double* out, double* scratch) {
  std::size_t half = tile / 2;
  double* detail = out + size / 2 + begin / 2;
  if (valid == 0) {  // all padding
    for (std::size_t offset = size / 2, position = begin / 2, n = half; n >= 1; offset /= 2, position /= 2, n /= 2)
      std::fill(out + offset + position, out + offset + position + n, 0.0);
    return 0.0;
  }
  if (tile == 1) return tile_samples[0];
  double* a = scratch;
  double* b = scratch + half;
  std::size_t n, offset, position;  // n averages in a, whose n/2 details go to out + offset + position
  if (valid == tile && tile >= 4) {
    analyze_two_levels(tile_samples, tile / 4, a, detail, out + size / 4 + begin / 4);
    n = tile / 4;
    offset = size / 8;
    position = begin / 8;
  } else {
    std::size_t pairs = valid / 2, i = pairs;
    analyze_level(tile_samples, pairs, a, detail);
    if (valid % 2) {  // the last sample pairs with a zero column
      a[i] = detail[i] = double(tile_samples[valid - 1]) * kInvSqrt2;
      ++i;
    }
    std::fill(a + i, a + half, 0.0);
    std::fill(detail + i, detail + half, 0.0);
    n = half;
    offset = size / 4;
    position = begin / 4;
  }
  for (; n >= 4; n /= 4, offset /= 4, position /= 4) {
    analyze_two_levels(a, n / 4, b, out + offset + position, out + offset / 2 + position / 2);
    std::swap(a, b);
  }
  if (n == 2) {
    analyze_level(a, 1, b, out + offset + position);
    std::swap(a, b);
  }
  return a[0];
}
ICHEAT_VECTOR_CLONES double forward_tile_samples(const double* tile_samples, std::size_t valid, std::size_t size,
                                                std::size_t begin, std::size_t tile, double* out, double* scratch) {
  return forward_tile_body(tile_samples, valid, size, begin, tile, out, scratch);
}
ICHEAT_VECTOR_CLONES double forward_tile_samples(const float* tile_samples, std::size_t valid, std::size_t size,
                                                std::size_t begin, std::size_t tile, double* out, double* scratch) {
  return forward_tile_body(tile_samples, valid, size, begin, tile, out, scratch);
}

ICHEAT_VECTOR_CLONES void spread_run_3(const float* __restrict in, std::size_t n, float* __restrict out,
                                       std::size_t stride) {
  spread_run_body<3>(in, n, out, stride);
}

template <int C>
inline __attribute__((always_inline)) void block_energies_body(const double* const (&c)[3], std::size_t begin,
                                                               std::size_t n, Double2 (&lanes)[3][4],
                                                               double* block_max) {
  Double8 l[3];  // in registers: the compiler cannot tell the stores to block_max do not alias `lanes`
  std::memcpy(l, lanes, sizeof l);
  for (std::size_t k = begin; k < begin + n; k += kBlock) {
    Double8 most[2];
    for (std::size_t j = 0; j < 2; ++j) {
      Double8 x, y, z;  // loaded by memcpy: a vector returned by value would change the ABI between the clones
      std::memcpy(&x, c[0] + k + 8 * j, sizeof x);
      Double8 e = x * x;
      l[0] += e;
      if constexpr (C > 1) {
        std::memcpy(&y, c[1] + k + 8 * j, sizeof y);
        Double8 y2 = y * y;
        l[1] += y2;
        e = e + y2;
      }
      if constexpr (C > 2) {
        std::memcpy(&z, c[2] + k + 8 * j, sizeof z);
        Double8 z2 = z * z;
        l[2] += z2;
        e = e + z2;
      }
      most[j] = e;
    }
    Double8 m8 = most[0] > most[1] ? most[0] : most[1];
    double m = m8[0];
    for (int i = 1; i < 8; ++i) m = std::max(m, m8[i]);
    block_max[k / kBlock] = std::max(m, 0.0);
  }
  std::memcpy(lanes, l, sizeof l);
}

ICHEAT_VECTOR_CLONES void block_energies_1(const double* const (&c)[3], std::size_t begin, std::size_t n,
                                           Double2 (&lanes)[3][4], double* block_max) {
  block_energies_body<1>(c, begin, n, lanes, block_max);
}
ICHEAT_VECTOR_CLONES void block_energies_2(const double* const (&c)[3], std::size_t begin, std::size_t n,
                                           Double2 (&lanes)[3][4], double* block_max) {
  block_energies_body<2>(c, begin, n, lanes, block_max);
}
ICHEAT_VECTOR_CLONES void block_energies_3(const double* const (&c)[3], std::size_t begin, std::size_t n,
                                           Double2 (&lanes)[3][4], double* block_max) {
  block_energies_body<3>(c, begin, n, lanes, block_max);
}

}  // namespace icheat::haar_kernels
