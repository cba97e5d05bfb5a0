// The sparse products: SIMD streaming over float rows; compact rows with F16C/AVX-512 kernels and packed rows with an
// FMA/F16C kernel, chosen at run time.
#include "relight/products.h"

#include <Imath/half.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "core/parallel.h"

namespace icheat {
std::vector<PackedCoefficient> pack_coefficients(std::span<const glm::dvec3> coefficients) {
  std::vector<PackedCoefficient> out(coefficients.size());
  for (std::size_t k = 0; k < coefficients.size(); ++k)
    out[k] = {{float(coefficients[k].x), float(coefficients[k].y), float(coefficients[k].z)}, 0.0f};
  return out;
}

std::vector<glm::vec3> sparse_product(const TransportRows& rows, std::span<const PackedCoefficient> w) {
  std::vector<glm::vec3> out(rows.rows());
  // Indices below haar_size are the rows' invariant (read_transport_file and RowCompressor check it), so the hot
  // loop does not re-read the index array to check them.
  if (rows.index.size() * 3 != rows.value.size() || w.size() < rows.haar_size)
    throw std::invalid_argument("sparse_product: rows and vector disagree");
  const std::uint32_t* index = rows.index.data();
  const float* value = rows.value.data();
  const std::uint64_t total = rows.index.size();
  parallel_chunks(rows.rows(), 512, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r) {
      std::uint64_t k = rows.row_offset[r], end = rows.row_offset[r + 1];
#if defined(__SSE2__)
      // An unaligned 4-float load of a 3-float value reads the next value's red into lane 3, where the pad (0)
      // cancels it; the file's last value has no successor and takes the scalar path below.
      std::uint64_t vector_end = end == total ? (end > k ? end - 1 : k) : end;
      __m128 a0 = _mm_setzero_ps(), a1 = _mm_setzero_ps(), a2 = _mm_setzero_ps(), a3 = _mm_setzero_ps();
      for (; k + 4 <= vector_end; k += 4) {
        a0 = _mm_add_ps(a0, _mm_mul_ps(_mm_loadu_ps(value + 3 * k), _mm_load_ps(w[index[k]].rgb)));
        a1 = _mm_add_ps(a1, _mm_mul_ps(_mm_loadu_ps(value + 3 * k + 3), _mm_load_ps(w[index[k + 1]].rgb)));
        a2 = _mm_add_ps(a2, _mm_mul_ps(_mm_loadu_ps(value + 3 * k + 6), _mm_load_ps(w[index[k + 2]].rgb)));
        a3 = _mm_add_ps(a3, _mm_mul_ps(_mm_loadu_ps(value + 3 * k + 9), _mm_load_ps(w[index[k + 3]].rgb)));
      }
      for (; k < vector_end; ++k)
        a0 = _mm_add_ps(a0, _mm_mul_ps(_mm_loadu_ps(value + 3 * k), _mm_load_ps(w[index[k]].rgb)));
      alignas(16) float sum[4];
      _mm_store_ps(sum, _mm_add_ps(_mm_add_ps(a0, a1), _mm_add_ps(a2, a3)));
      glm::vec3 acc(sum[0], sum[1], sum[2]);
#else
      glm::vec3 acc(0.0f);
#endif
      for (; k < end; ++k) {
        const float* c = w[index[k]].rgb;
        acc += glm::vec3(value[3 * k] * c[0], value[3 * k + 1] * c[1], value[3 * k + 2] * c[2]);
      }
      out[r] = acc;
    }
  });
  return out;
}

namespace {

// IEEE binary16 from binary32, rounded to nearest even (subnormals kept, overflow to infinity).
// Imath's conversions (round to nearest even), as the cedit storage and inspect use.
std::uint16_t float_to_half(float f) { return imath_float_to_half(f); }
float half_to_float(std::uint16_t h) { return imath_half_to_float(h); }

#if defined(__x86_64__) || defined(__i386__)
// The coefficients the compact products prefetch ahead of the ones they read (the rows stream from memory).
constexpr std::size_t kCompactPrefetch = 256;

// One 8-byte load and one conversion per coefficient: lanes r, g, b and the index's bits as a half, which the
// vector's zero pad cancels (a NaN there stays in the ignored lane).
__attribute__((target("sse2,f16c"), always_inline)) inline __m128 compact_term(const CompactCoefficient* coef,
                                                                                const PackedCoefficient* w) {
  __m128 v = _mm_cvtph_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(coef)));
  return _mm_mul_ps(v, _mm_load_ps(w[coef->index].rgb));
}

// Eight running sums per row, a_j over the coefficients k ≡ j (mod 8) in order, the tail into a_0, combined as
// ((a0+a4) + (a1+a5)) + ((a2+a6) + (a3+a7)): eight independent addition chains, so the latency of one add does not
// bound the loop. compact_product_avx512 keeps the same sums in two 512-bit registers (128-bit lane j of the first
// is a_j, of the second a_{j+4}), so both give the same bytes.
__attribute__((target("sse2,f16c"))) inline glm::vec3 combine_sums(const __m128* a, float scale) {
  __m128 t0 = _mm_add_ps(a[0], a[4]), t1 = _mm_add_ps(a[1], a[5]), t2 = _mm_add_ps(a[2], a[6]),
         t3 = _mm_add_ps(a[3], a[7]);
  alignas(16) float sum[4];
  _mm_store_ps(sum, _mm_add_ps(_mm_add_ps(t0, t1), _mm_add_ps(t2, t3)));
  return glm::vec3(sum[0], sum[1], sum[2]) * scale;
}

__attribute__((target("sse2,f16c"))) void compact_product_f16c(const CompactRows& rows, const PackedCoefficient* w,
                                                                std::size_t r0, std::size_t r1, glm::vec3* out) {
  const CompactCoefficient* coef = rows.coefficients.data();
  for (std::size_t r = r0; r < r1; ++r) {
    std::uint64_t k = rows.row_offset[r], end = rows.row_offset[r + 1];
    __m128 a[8];
    for (auto& x : a) x = _mm_setzero_ps();
    for (; k + 8 <= end; k += 8) {
      _mm_prefetch(reinterpret_cast<const char*>(coef + k + kCompactPrefetch), _MM_HINT_T0);
      for (int j = 0; j < 8; ++j) a[j] = _mm_add_ps(a[j], compact_term(coef + k + j, w));
    }
    for (; k < end; ++k) a[0] = _mm_add_ps(a[0], compact_term(coef + k, w));
    out[r] = combine_sums(a, rows.row_scale[r]);
  }
}

// GCC 12's AVX-512 headers start some intrinsics from an "undefined" register and then warn about it.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
__attribute__((target("avx512f,f16c"))) inline __m512 compact_terms4(const CompactCoefficient* coef,
                                                                      const PackedCoefficient* w) {
  __m512 v = _mm512_cvtph_ps(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(coef)));
  __m512 b = _mm512_castps128_ps512(_mm_load_ps(w[coef[0].index].rgb));
  b = _mm512_insertf32x4(b, _mm_load_ps(w[coef[1].index].rgb), 1);
  b = _mm512_insertf32x4(b, _mm_load_ps(w[coef[2].index].rgb), 2);
  b = _mm512_insertf32x4(b, _mm_load_ps(w[coef[3].index].rgb), 3);
  return _mm512_mul_ps(v, b);
}

__attribute__((target("avx512f,f16c"))) void compact_product_avx512(const CompactRows& rows,
                                                                     const PackedCoefficient* w, std::size_t r0,
                                                                     std::size_t r1, glm::vec3* out) {
  const CompactCoefficient* coef = rows.coefficients.data();
  for (std::size_t r = r0; r < r1; ++r) {
    std::uint64_t k = rows.row_offset[r], end = rows.row_offset[r + 1];
    __m512 low = _mm512_setzero_ps(), high = _mm512_setzero_ps();
    for (; k + 8 <= end; k += 8) {
      _mm_prefetch(reinterpret_cast<const char*>(coef + k + kCompactPrefetch), _MM_HINT_T0);
      low = _mm512_add_ps(low, compact_terms4(coef + k, w));
      high = _mm512_add_ps(high, compact_terms4(coef + k + 4, w));
    }
    __m128 a[8] = {_mm512_castps512_ps128(low),      _mm512_extractf32x4_ps(low, 1),
                   _mm512_extractf32x4_ps(low, 2),   _mm512_extractf32x4_ps(low, 3),
                   _mm512_castps512_ps128(high),     _mm512_extractf32x4_ps(high, 1),
                   _mm512_extractf32x4_ps(high, 2),  _mm512_extractf32x4_ps(high, 3)};
    for (; k < end; ++k) a[0] = _mm_add_ps(a[0], compact_term(coef + k, w));
    out[r] = combine_sums(a, rows.row_scale[r]);
  }
}
#pragma GCC diagnostic pop
#endif

void compact_product_scalar(const CompactRows& rows, const PackedCoefficient* w, std::size_t r0, std::size_t r1,
                            glm::vec3* out) {
  for (std::size_t r = r0; r < r1; ++r) {
    glm::vec3 acc(0.0f);
    for (std::uint64_t k = rows.row_offset[r]; k < rows.row_offset[r + 1]; ++k) {
      const CompactCoefficient& c = rows.coefficients[k];
      const float* b = w[c.index].rgb;
      acc += glm::vec3(half_to_float(c.rgb[0]) * b[0], half_to_float(c.rgb[1]) * b[1], half_to_float(c.rgb[2]) * b[2]);
    }
    out[r] = acc * rows.row_scale[r];
  }
}

bool has_avx512() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool yes = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("f16c");
  return yes;
#else
  return false;
#endif
}

bool has_f16c() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool yes = __builtin_cpu_supports("f16c");
  return yes;
#else
  return false;
#endif
}

}  // namespace

CompactRows compact_rows(const TransportRows& rows) {
  if (rows.haar_size > kCompactMaxHaarSize)
    throw std::invalid_argument("compact_rows: a basis of " + std::to_string(rows.haar_size) +
                                " does not fit 16-bit indices");
  CompactRows out;
  out.haar_size = rows.haar_size;
  out.row_offset = rows.row_offset;
  out.coefficients.resize(rows.index.size());
  out.row_scale.resize(rows.rows());
  out.row_error.resize(3 * rows.rows());
  parallel_chunks(rows.rows(), 1024, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r) {
      std::uint64_t first = rows.row_offset[r], end = rows.row_offset[r + 1];
      float largest = 0.0f;
      for (std::uint64_t k = 3 * first; k < 3 * end; ++k) largest = std::max(largest, std::abs(rows.value[k]));
      float scale = largest > 0 ? largest : 1.0f, inverse = 1.0f / scale;
      double error[3] = {0, 0, 0}, energy[3] = {0, 0, 0};
      for (std::uint64_t k = first; k < end; ++k) {
        CompactCoefficient& c = out.coefficients[k];
        c.index = std::uint16_t(rows.index[k]);
        for (int ch = 0; ch < 3; ++ch) {
          float v = rows.value[3 * k + std::size_t(ch)];
          c.rgb[ch] = float_to_half(v * inverse);
          double back = double(half_to_float(c.rgb[ch])) * double(scale);
          error[ch] += (back - v) * (back - v);
          energy[ch] += double(v) * double(v);
        }
      }
      out.row_scale[r] = scale;
      for (int ch = 0; ch < 3; ++ch)
        out.row_error[3 * r + std::size_t(ch)] = energy[ch] > 0 ? float(std::sqrt(error[ch] / energy[ch])) : 0.0f;
    }
  });
  return out;
}

std::vector<glm::vec3> sparse_product(const CompactRows& rows, std::span<const PackedCoefficient> w) {
  std::vector<glm::vec3> out(rows.rows());
  if (w.size() < rows.haar_size) throw std::invalid_argument("sparse_product: rows and vector disagree");
  bool f16c = has_f16c(), avx512 = has_avx512();
  parallel_chunks(rows.rows(), 512, [&](std::size_t r0, std::size_t r1) {
#if defined(__x86_64__) || defined(__i386__)
    if (avx512) {
      compact_product_avx512(rows, w.data(), r0, r1, out.data());
      return;
    }
    if (f16c) {
      compact_product_f16c(rows, w.data(), r0, r1, out.data());
      return;
    }
#endif
    compact_product_scalar(rows, w.data(), r0, r1, out.data());
  });
  return out;
}

namespace {

// Every build of the packed product sums alike, so all give the same bytes: per component q of the row's rank
// eight running sums a_j (RGB), coefficient k of the row fused-multiply-added into a_{k mod 8} in order
// (a_j ← fma(W(B)_index, s_qk, a_j), one rounding), combined as ((a0+a4) + (a1+a5)) + ((a2+a6) + (a3+a7)), and the
// row's value Σ_q sum_q ∘ u_q summed over q in order from zero. Eight sums keep eight fused multiply-adds in flight.
constexpr int kPackedSums = 8;
// The words a row's product prefetches ahead of the ones it reads: the rows stream from memory once per frame.
constexpr int kPackedPrefetchWords = 1024;

template <int R>
glm::vec3 packed_row_value(const float (*sum)[4], const float* basis) {
  glm::vec3 out(0.0f);
  for (int q = 0; q < R; ++q)
    out += glm::vec3(sum[q][0], sum[q][1], sum[q][2]) * glm::vec3(basis[3 * q], basis[3 * q + 1], basis[3 * q + 2]);
  return out;
}

template <int R>
glm::vec3 packed_row_scalar(const std::uint16_t* words, std::uint64_t count, const float* basis,
                            const PackedCoefficient* w) {
  constexpr int S = R + 1;
  float a[R][kPackedSums][3] = {};
  for (std::uint64_t k = 0; k < count; ++k, words += S) {
    const float* b = w[words[0]].rgb;
    for (int q = 0; q < R; ++q) {
      float s = imath_half_to_float(words[1 + q]);
      float* acc = a[q][k % kPackedSums];
      for (int c = 0; c < 3; ++c) acc[c] = std::fma(b[c], s, acc[c]);
    }
  }
  float sum[R][4];
  for (int q = 0; q < R; ++q)
    for (int c = 0; c < 3; ++c) {
      const auto& x = a[q];
      sum[q][c] = ((x[0][c] + x[4][c]) + (x[1][c] + x[5][c])) + ((x[2][c] + x[6][c]) + (x[3][c] + x[7][c]));
    }
  return packed_row_value<R>(sum, basis);
}

#if defined(__x86_64__) || defined(__i386__)
template <int R>
__attribute__((target("sse2,fma"), always_inline)) inline glm::vec3 packed_row_combine(const __m128 (*a)[kPackedSums],
                                                                                       const float* basis) {
  float sum[R][4];
  for (int q = 0; q < R; ++q) {
    const __m128* x = a[q];
    __m128 t = _mm_add_ps(_mm_add_ps(_mm_add_ps(x[0], x[4]), _mm_add_ps(x[1], x[5])),
                          _mm_add_ps(_mm_add_ps(x[2], x[6]), _mm_add_ps(x[3], x[7])));
    _mm_storeu_ps(sum[q], t);
  }
  return packed_row_value<R>(sum, basis);
}

// One 16-byte W(B) load per coefficient (RGB and the zero pad) and one fused multiply-add per component, with the
// rows prefetched ahead. The loads bound it, not the conversions, so each half is converted on its own.
template <int R>
__attribute__((target("sse2,f16c,fma"))) glm::vec3 packed_row_fma(const std::uint16_t* words, std::uint64_t count,
                                                                  const float* basis, const PackedCoefficient* w) {
  constexpr int S = R + 1;
  __m128 a[R][kPackedSums];
  for (auto& q : a)
    for (auto& x : q) x = _mm_setzero_ps();
  std::uint64_t k = 0;
  for (; k + kPackedSums <= count; k += kPackedSums, words += kPackedSums * S) {
    _mm_prefetch(reinterpret_cast<const char*>(words + kPackedPrefetchWords), _MM_HINT_T0);
    for (int j = 0; j < kPackedSums; ++j) {
      const std::uint16_t* c = words + j * S;
      __m128 b = _mm_load_ps(w[c[0]].rgb);
      for (int q = 0; q < R; ++q) a[q][j] = _mm_fmadd_ps(b, _mm_set1_ps(_cvtsh_ss(c[1 + q])), a[q][j]);
    }
  }
  for (int j = 0; k < count; ++k, ++j, words += S) {
    __m128 b = _mm_load_ps(w[words[0]].rgb);
    for (int q = 0; q < R; ++q) a[q][j] = _mm_fmadd_ps(b, _mm_set1_ps(_cvtsh_ss(words[1 + q])), a[q][j]);
  }
  return packed_row_combine<R>(a, basis);
}

// The same sums four coefficients at a time: 128-bit lane i of a 512-bit register is a_i (coefficients 4g + i of a
// block of 16, g even) or a_{4+i} (g odd), the halves of 16 coefficients converted at once (for rank 2 and 3 taken
// out of the interleaved words by one permutation) and spread over the lanes, the W(B) entries inserted lane by lane.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
template <int R>
__attribute__((target("avx512f,avx512bw,f16c,fma"))) glm::vec3 packed_row_avx512(const std::uint16_t* words,
                                                                                   std::uint64_t count,
                                                                                   const float* basis,
                                                                                   const PackedCoefficient* w) {
  constexpr int S = R + 1;
  // Word e of the 32 picked from a block's words p = 0..16·S − 1, held as [words 0..31 | words 16..47] (rank 2) or
  // [words 0..31 | words 32..63] (rank 3): half q of coefficient i is word S·i + 1 + q; an index ≥ 32 reads the
  // second register.
  alignas(64) static constexpr std::uint16_t pick[3][32] = {
      // rank 2: e < 16 the first half of coefficient e, e ≥ 16 the second of coefficient e − 16 (p ≥ 32 → p + 16)
      {1, 4, 7, 10, 13, 16, 19, 22, 25, 28, 31, 50, 53, 56, 59, 62, 2, 5, 8, 11, 14, 17, 20, 23, 26, 29, 48, 51, 54, 57, 60, 63},
      // rank 3: e < 16 the first half of coefficient e, e ≥ 16 the second
      {1, 5, 9, 13, 17, 21, 25, 29, 33, 37, 41, 45, 49, 53, 57, 61, 2, 6, 10, 14, 18, 22, 26, 30, 34, 38, 42, 46, 50, 54, 58, 62},
      // rank 3: e < 16 the third half of coefficient e
      {3, 7, 11, 15, 19, 23, 27, 31, 35, 39, 43, 47, 51, 55, 59, 63, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0}};
  __m512 acc[R][2];
  for (auto& q : acc) q[0] = q[1] = _mm512_setzero_ps();
  std::uint64_t k = 0;
  for (; k + 16 <= count; k += 16, words += 16 * S) {
    const char* ahead = reinterpret_cast<const char*>(words + kPackedPrefetchWords);
    _mm_prefetch(ahead, _MM_HINT_T0);
    if constexpr (R > 1) _mm_prefetch(ahead + 64, _MM_HINT_T0);
    __m512 sv[R];
    if constexpr (R == 1) {
      sv[0] = _mm512_cvtph_ps(_mm512_cvtepi32_epi16(_mm512_srli_epi32(_mm512_loadu_si512(words), 16)));
    } else {
      __m512i lo = _mm512_loadu_si512(words), hi = _mm512_loadu_si512(words + (R == 2 ? 16 : 32));
      __m512i h = _mm512_permutex2var_epi16(lo, _mm512_load_si512(pick[R - 2]), hi);
      sv[0] = _mm512_cvtph_ps(_mm512_castsi512_si256(h));
      sv[1] = _mm512_cvtph_ps(_mm512_extracti64x4_epi64(h, 1));
      if constexpr (R == 3)
        sv[2] = _mm512_cvtph_ps(_mm512_castsi512_si256(_mm512_permutex2var_epi16(lo, _mm512_load_si512(pick[2]), hi)));
    }
    for (int g = 0; g < 4; ++g) {
      const std::uint16_t* c = words + 4 * g * S;
      __m512 b = _mm512_castps128_ps512(_mm_load_ps(w[c[0]].rgb));
      b = _mm512_insertf32x4(b, _mm_load_ps(w[c[S]].rgb), 1);
      b = _mm512_insertf32x4(b, _mm_load_ps(w[c[2 * S]].rgb), 2);
      b = _mm512_insertf32x4(b, _mm_load_ps(w[c[3 * S]].rgb), 3);
      const __m512i spread = _mm512_add_epi32(_mm512_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3),
                                              _mm512_set1_epi32(4 * g));
      for (int q = 0; q < R; ++q)
        acc[q][g & 1] = _mm512_fmadd_ps(b, _mm512_permutexvar_ps(spread, sv[q]), acc[q][g & 1]);
    }
  }
  __m128 a[R][kPackedSums];
  for (int q = 0; q < R; ++q)
    for (int i = 0; i < 4; ++i) {
      a[q][i] = _mm512_extractf32x4_ps(acc[q][0], i);
      a[q][4 + i] = _mm512_extractf32x4_ps(acc[q][1], i);
    }
  for (int j = 0; k < count; ++k, j = (j + 1) % kPackedSums, words += S) {
    __m128 b = _mm_load_ps(w[words[0]].rgb);
    for (int q = 0; q < R; ++q) a[q][j] = _mm_fmadd_ps(b, _mm_set1_ps(_cvtsh_ss(words[1 + q])), a[q][j]);
  }
  return packed_row_combine<R>(a, basis);
}
#pragma GCC diagnostic pop

bool has_avx512_packed() {
  static const bool yes = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw") &&
                          __builtin_cpu_supports("fma") && __builtin_cpu_supports("f16c");
  return yes;
}

bool has_fma() {
  static const bool yes = __builtin_cpu_supports("fma") && __builtin_cpu_supports("f16c");
  return yes;
}
#endif

// One row's product by rank (1..3), for one build.
using PackedRowKernel = glm::vec3 (*)(const std::uint16_t*, std::uint64_t, const float*, const PackedCoefficient*);
struct PackedBuild {
  PackedRowKernel by_rank[3];
};

}  // namespace

bool packed_kernel_available(PackedKernel kernel) {
  switch (kernel) {
    case PackedKernel::Auto:
    case PackedKernel::Scalar: return true;
#if defined(__x86_64__) || defined(__i386__)
    case PackedKernel::Fma: return has_fma();
    case PackedKernel::Avx512: return has_avx512_packed();
#else
    case PackedKernel::Fma:
    case PackedKernel::Avx512: return false;
#endif
  }
  return false;
}

std::vector<glm::vec3> sparse_product(const PackedRows& rows, std::span<const PackedCoefficient> w_in,
                                      PackedKernel kernel) {
  std::vector<glm::vec3> out(rows.rows());
  if (w_in.size() < rows.haar_size || rows.word_offset.size() != rows.rows() + 1)
    throw std::invalid_argument("sparse_product: rows and vector disagree");
  if (!packed_kernel_available(kernel)) throw std::invalid_argument("sparse_product: that kernel needs another CPU");
  // Padded with zeros to every 16-bit index: the rows' indices are not checked against M on load.
  std::vector<PackedCoefficient> padded;
  std::span<const PackedCoefficient> w = w_in;
  if (w.size() < kPackedMaxHaarSize) {
    padded.assign(kPackedMaxHaarSize, PackedCoefficient{{0.0f, 0.0f, 0.0f}, 0.0f});
    std::copy(w_in.begin(), w_in.end(), padded.begin());
    w = padded;
  }
  if (kernel == PackedKernel::Auto)
    kernel = packed_kernel_available(PackedKernel::Avx512) ? PackedKernel::Avx512
             : packed_kernel_available(PackedKernel::Fma)  ? PackedKernel::Fma
                                                           : PackedKernel::Scalar;
  PackedBuild build{{packed_row_scalar<1>, packed_row_scalar<2>, packed_row_scalar<3>}};
#if defined(__x86_64__) || defined(__i386__)
  if (kernel == PackedKernel::Avx512) build = {{packed_row_avx512<1>, packed_row_avx512<2>, packed_row_avx512<3>}};
  if (kernel == PackedKernel::Fma) build = {{packed_row_fma<1>, packed_row_fma<2>, packed_row_fma<3>}};
#endif
  parallel_chunks(rows.rows(), 512, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r) {
      int rank = std::clamp<int>(rows.rank[r], 1, 3);
      out[r] = build.by_rank[rank - 1](rows.words.data() + rows.word_offset[r], rows.row_offset[r + 1] - rows.row_offset[r],
                                       rows.basis.data() + 9 * r, w.data());
    }
  });
  return out;
}

}  // namespace icheat
