// The sparse products: SIMD streaming over float rows; compact rows with F16C/AVX-512 kernels chosen at run time.
#include "relight/products.h"

#include <Imath/half.h>

#include <algorithm>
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
    for (; k + 8 <= end; k += 8)
      for (int j = 0; j < 8; ++j) a[j] = _mm_add_ps(a[j], compact_term(coef + k + j, w));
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

#if defined(__x86_64__) || defined(__i386__)
// One row of rank R: four interleaved sums per component (coefficients k ≡ j mod 4), combined (a0+a1)+(a2+a3).
template <int R>
__attribute__((target("sse2,f16c"))) glm::vec3 packed_row_f16c(const std::uint16_t* words, std::uint64_t count,
                                                                const float* basis, const PackedCoefficient* w) {
  __m128 a[R][4];
  for (auto& q : a)
    for (auto& x : q) x = _mm_setzero_ps();
  std::uint64_t k = 0;
  constexpr int S = R + 1;
  for (; k + 4 <= count; k += 4, words += 4 * S)
    for (int j = 0; j < 4; ++j) {
      const std::uint16_t* c = words + j * S;
      __m128 b = _mm_load_ps(w[c[0]].rgb);
      for (int q = 0; q < R; ++q) a[q][j] = _mm_add_ps(a[q][j], _mm_mul_ps(_mm_set1_ps(_cvtsh_ss(c[1 + q])), b));
    }
  for (; k < count; ++k, words += S) {
    __m128 b = _mm_load_ps(w[words[0]].rgb);
    for (int q = 0; q < R; ++q) a[q][0] = _mm_add_ps(a[q][0], _mm_mul_ps(_mm_set1_ps(_cvtsh_ss(words[1 + q])), b));
  }
  glm::vec3 out(0.0f);
  for (int q = 0; q < R; ++q) {
    alignas(16) float sum[4];
    _mm_store_ps(sum, _mm_add_ps(_mm_add_ps(a[q][0], a[q][1]), _mm_add_ps(a[q][2], a[q][3])));
    out += glm::vec3(sum[0], sum[1], sum[2]) * glm::vec3(basis[3 * q], basis[3 * q + 1], basis[3 * q + 2]);
  }
  return out;
}

// Rank 1, four coefficients per 16-byte load: the four halves gathered into one vector and converted at once. Eight
// running sums a_j over the coefficients k ≡ j (mod 8), the tail into a_0, combined as in combine_sums (without the
// scale); packed_row1_avx512 keeps the same sums in two 512-bit registers, so both give the same bytes.
inline __m128i packed_halves_of_pairs() {
  return _mm_setr_epi8(2, 3, 6, 7, 10, 11, 14, 15, -1, -1, -1, -1, -1, -1, -1, -1);
}

__attribute__((target("ssse3,f16c"))) glm::vec3 packed_row1_ssse3(const std::uint16_t* words, std::uint64_t count,
                                                                   const float* basis, const PackedCoefficient* w) {
  __m128 a[8];
  for (auto& x : a) x = _mm_setzero_ps();
  const __m128i halves = packed_halves_of_pairs();
  std::uint64_t k = 0;
  for (; k + 8 <= count; k += 8, words += 16)
    for (int g = 0; g < 2; ++g) {
      const std::uint16_t* q = words + 8 * g;
      __m128 s = _mm_cvtph_ps(_mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(q)), halves));
      a[4 * g] = _mm_add_ps(a[4 * g], _mm_mul_ps(_mm_shuffle_ps(s, s, 0x00), _mm_load_ps(w[q[0]].rgb)));
      a[4 * g + 1] = _mm_add_ps(a[4 * g + 1], _mm_mul_ps(_mm_shuffle_ps(s, s, 0x55), _mm_load_ps(w[q[2]].rgb)));
      a[4 * g + 2] = _mm_add_ps(a[4 * g + 2], _mm_mul_ps(_mm_shuffle_ps(s, s, 0xaa), _mm_load_ps(w[q[4]].rgb)));
      a[4 * g + 3] = _mm_add_ps(a[4 * g + 3], _mm_mul_ps(_mm_shuffle_ps(s, s, 0xff), _mm_load_ps(w[q[6]].rgb)));
    }
  for (; k < count; ++k, words += 2)
    a[0] = _mm_add_ps(a[0], _mm_mul_ps(_mm_set1_ps(_cvtsh_ss(words[1])), _mm_load_ps(w[words[0]].rgb)));
  return combine_sums(a, 1.0f) * glm::vec3(basis[0], basis[1], basis[2]);
}

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
__attribute__((target("avx512f,ssse3,f16c"))) inline __m512 packed_terms4(const std::uint16_t* q,
                                                                          const PackedCoefficient* w) {
  const __m512i spread = _mm512_setr_epi32(0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3);
  __m128 s = _mm_cvtph_ps(_mm_shuffle_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(q)), packed_halves_of_pairs()));
  __m512 b = _mm512_castps128_ps512(_mm_load_ps(w[q[0]].rgb));
  b = _mm512_insertf32x4(b, _mm_load_ps(w[q[2]].rgb), 1);
  b = _mm512_insertf32x4(b, _mm_load_ps(w[q[4]].rgb), 2);
  b = _mm512_insertf32x4(b, _mm_load_ps(w[q[6]].rgb), 3);
  return _mm512_mul_ps(_mm512_permutexvar_ps(spread, _mm512_castps128_ps512(s)), b);
}

__attribute__((target("avx512f,ssse3,f16c"))) glm::vec3 packed_row1_avx512(const std::uint16_t* words,
                                                                           std::uint64_t count, const float* basis,
                                                                           const PackedCoefficient* w) {
  __m512 low = _mm512_setzero_ps(), high = _mm512_setzero_ps();
  std::uint64_t k = 0;
  for (; k + 8 <= count; k += 8, words += 16) {
    low = _mm512_add_ps(low, packed_terms4(words, w));
    high = _mm512_add_ps(high, packed_terms4(words + 8, w));
  }
  __m128 a[8] = {_mm512_castps512_ps128(low),     _mm512_extractf32x4_ps(low, 1),
                 _mm512_extractf32x4_ps(low, 2),  _mm512_extractf32x4_ps(low, 3),
                 _mm512_castps512_ps128(high),    _mm512_extractf32x4_ps(high, 1),
                 _mm512_extractf32x4_ps(high, 2), _mm512_extractf32x4_ps(high, 3)};
  for (; k < count; ++k, words += 2)
    a[0] = _mm_add_ps(a[0], _mm_mul_ps(_mm_set1_ps(_cvtsh_ss(words[1])), _mm_load_ps(w[words[0]].rgb)));
  return combine_sums(a, 1.0f) * glm::vec3(basis[0], basis[1], basis[2]);
}

__attribute__((target("ssse3,f16c"))) void packed_product_f16c(const PackedRows& rows, const PackedCoefficient* w,
                                                               std::size_t r0, std::size_t r1, glm::vec3* out,
                                                               bool avx512) {
  for (std::size_t r = r0; r < r1; ++r) {
    const std::uint16_t* words = rows.words.data() + rows.word_offset[r];
    std::uint64_t count = rows.row_offset[r + 1] - rows.row_offset[r];
    const float* basis = rows.basis.data() + 9 * r;
    switch (rows.rank[r]) {
      case 1:
        out[r] = avx512 ? packed_row1_avx512(words, count, basis, w) : packed_row1_ssse3(words, count, basis, w);
        break;
      case 2: out[r] = packed_row_f16c<2>(words, count, basis, w); break;
      default: out[r] = packed_row_f16c<3>(words, count, basis, w); break;
    }
  }
}
#pragma GCC diagnostic pop
#endif

void packed_product_scalar(const PackedRows& rows, const PackedCoefficient* w, std::size_t r0, std::size_t r1,
                           glm::vec3* out) {
  for (std::size_t r = r0; r < r1; ++r) {
    int rank = rows.rank[r];
    const std::uint16_t* words = rows.words.data() + rows.word_offset[r];
    std::uint64_t count = rows.row_offset[r + 1] - rows.row_offset[r];
    glm::vec3 sum[3] = {glm::vec3(0.0f), glm::vec3(0.0f), glm::vec3(0.0f)};
    for (std::uint64_t k = 0; k < count; ++k, words += 1 + rank) {
      const float* b = w[words[0]].rgb;
      for (int q = 0; q < rank; ++q) sum[q] += imath_half_to_float(words[1 + q]) * glm::vec3(b[0], b[1], b[2]);
    }
    const float* basis = rows.basis.data() + 9 * r;
    glm::vec3 acc(0.0f);
    for (int q = 0; q < rank; ++q) acc += sum[q] * glm::vec3(basis[3 * q], basis[3 * q + 1], basis[3 * q + 2]);
    out[r] = acc;
  }
}

}  // namespace

std::vector<glm::vec3> sparse_product(const PackedRows& rows, std::span<const PackedCoefficient> w_in) {
  std::vector<glm::vec3> out(rows.rows());
  if (w_in.size() < rows.haar_size || rows.word_offset.size() != rows.rows() + 1)
    throw std::invalid_argument("sparse_product: rows and vector disagree");
  // Padded with zeros to every 16-bit index: the rows' indices are not checked against M on load.
  std::vector<PackedCoefficient> padded;
  std::span<const PackedCoefficient> w = w_in;
  if (w.size() < kPackedMaxHaarSize) {
    padded.assign(kPackedMaxHaarSize, PackedCoefficient{{0.0f, 0.0f, 0.0f}, 0.0f});
    std::copy(w_in.begin(), w_in.end(), padded.begin());
    w = padded;
  }
  bool f16c = has_f16c(), avx512 = has_avx512();
  parallel_chunks(rows.rows(), 512, [&](std::size_t r0, std::size_t r1) {
#if defined(__x86_64__) || defined(__i386__)
    if (f16c) {
      packed_product_f16c(rows, w.data(), r0, r1, out.data(), avx512);
      return;
    }
#endif
    packed_product_scalar(rows, w.data(), r0, r1, out.data());
  });
  return out;
}

}  // namespace icheat
