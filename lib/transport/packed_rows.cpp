// Packing rows over their channel basis: eigenvectors of the 3×3 channel Gram matrix, half values, 16-bit indices.
#include "transport/packed_rows.h"

#include <Imath/half.h>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <memory>
#include <stdexcept>
#include <string>

#include "core/parallel.h"
#include "transport/transport.h"

namespace icheat {
namespace {

using Mat3 = std::array<std::array<double, 3>, 3>;

// Eigen-decomposition of a symmetric 3×3 matrix by cyclic Jacobi rotations: values descending, vectors[q] the q-th
// eigenvector (unit length, its largest-magnitude component positive, so the result is unique up to ties).
void symmetric_eigen(Mat3 a, std::array<double, 3>& values, Mat3& vectors) {
  Mat3 v{};
  for (int i = 0; i < 3; ++i) v[i][i] = 1.0;
  for (int sweep = 0; sweep < 32; ++sweep) {
    double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    double diag = a[0][0] * a[0][0] + a[1][1] * a[1][1] + a[2][2] * a[2][2];
    if (off <= 1e-30 * diag || off == 0.0) break;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        if (a[p][q] == 0.0) continue;
        double theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
        double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        for (int k = 0; k < 3; ++k) {  // a ← a·J
          double akp = a[k][p], akq = a[k][q];
          a[k][p] = c * akp - s * akq;
          a[k][q] = s * akp + c * akq;
        }
        for (int k = 0; k < 3; ++k) {  // a ← Jᵀ·a
          double apk = a[p][k], aqk = a[q][k];
          a[p][k] = c * apk - s * aqk;
          a[q][k] = s * apk + c * aqk;
        }
        for (int k = 0; k < 3; ++k) {  // v ← v·J (columns are the eigenvectors)
          double vkp = v[k][p], vkq = v[k][q];
          v[k][p] = c * vkp - s * vkq;
          v[k][q] = s * vkp + c * vkq;
        }
      }
  }
  std::array<int, 3> order = {0, 1, 2};
  std::sort(order.begin(), order.end(), [&](int x, int y) { return a[x][x] > a[y][y] || (a[x][x] == a[y][y] && x < y); });
  for (int q = 0; q < 3; ++q) {
    int col = order[std::size_t(q)];
    values[std::size_t(q)] = a[col][col];
    int largest = 0;
    for (int c = 1; c < 3; ++c)
      if (std::abs(v[c][col]) > std::abs(v[largest][col])) largest = c;
    double sign = v[largest][col] < 0 ? -1.0 : 1.0;
    for (int c = 0; c < 3; ++c) vectors[std::size_t(q)][std::size_t(c)] = sign * v[c][col];
  }
}

struct PackedRow {
  int rank = 3;
  std::array<float, 9> basis{};
  std::array<float, 3> error{};
  std::vector<std::uint16_t> words;
};

// Encodes one row at `rank`, measuring the error of the decoded values against the float ones.
void encode_row(const std::uint32_t* index, const float* value, std::size_t count, const Mat3& u, int rank,
                PackedRow& out) {
  out.rank = rank;
  out.words.resize(count * std::size_t(1 + rank));
  std::array<double, 3> scale{};
  for (std::size_t k = 0; k < count; ++k)
    for (int q = 0; q < rank; ++q) {
      double s = 0;
      for (int c = 0; c < 3; ++c) s += u[std::size_t(q)][std::size_t(c)] * double(value[3 * k + std::size_t(c)]);
      scale[std::size_t(q)] = std::max(scale[std::size_t(q)], std::abs(s));
    }
  out.basis.fill(0.0f);
  std::array<float, 3> inverse{};
  for (int q = 0; q < rank; ++q) {
    float sq = scale[std::size_t(q)] > 0 ? float(scale[std::size_t(q)]) : 1.0f;
    inverse[std::size_t(q)] = 1.0f / sq;
    for (int c = 0; c < 3; ++c) out.basis[std::size_t(3 * q + c)] = float(u[std::size_t(q)][std::size_t(c)]) * sq;
  }
  std::array<double, 3> error{}, energy{};
  std::uint16_t* w = out.words.data();
  for (std::size_t k = 0; k < count; ++k) {
    *w++ = std::uint16_t(index[k]);
    float back[3] = {0, 0, 0};
    for (int q = 0; q < rank; ++q) {
      double s = 0;
      for (int c = 0; c < 3; ++c) s += u[std::size_t(q)][std::size_t(c)] * double(value[3 * k + std::size_t(c)]);
      std::uint16_t h = imath_float_to_half(float(s) * inverse[std::size_t(q)]);
      *w++ = h;
      float hf = imath_half_to_float(h);
      for (int c = 0; c < 3; ++c) back[c] += hf * out.basis[std::size_t(3 * q + c)];
    }
    for (int c = 0; c < 3; ++c) {
      double t = value[3 * k + std::size_t(c)], d = double(back[c]) - t;
      error[std::size_t(c)] += d * d;
      energy[std::size_t(c)] += t * t;
    }
  }
  for (int c = 0; c < 3; ++c)
    out.error[std::size_t(c)] =
        energy[std::size_t(c)] > 0 ? float(std::sqrt(error[std::size_t(c)] / energy[std::size_t(c)])) : 0.0f;
}

void pack_row(const std::uint32_t* index, const float* value, std::size_t count, double tolerance, PackedRow& out) {
  Mat3 gram{};
  for (std::size_t k = 0; k < count; ++k)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) gram[std::size_t(i)][std::size_t(j)] += double(value[3 * k + std::size_t(i)]) * double(value[3 * k + std::size_t(j)]);
  std::array<double, 3> lambda{};
  Mat3 u{};
  symmetric_eigen(gram, lambda, u);
  // The rounding of a half (relative 2^-11 at most) comes on top of the factoring; the tolerance bounds the sum.
  for (int rank = 1; rank <= 3; ++rank) {
    encode_row(index, value, count, u, rank, out);
    bool within = true;
    for (float e : out.error) within = within && double(e) <= tolerance;
    if (within || rank == 3) return;
  }
}

}  // namespace

bool PackedRows::derive_word_offsets() {
  std::size_t n = rows();
  if (rank.size() != n) return false;
  word_offset.assign(n + 1, 0);
  for (std::size_t r = 0; r < n; ++r) {
    if (rank[r] < 1 || rank[r] > 3 || row_offset[r + 1] < row_offset[r]) return false;
    word_offset[r + 1] = word_offset[r] + (row_offset[r + 1] - row_offset[r]) * (1u + rank[r]);
  }
  return word_offset[n] == words.size();
}

PackedRows pack_rows(std::size_t haar_size, std::size_t n, const std::function<RowCoefficients(std::size_t)>& row,
                     const std::function<void(std::size_t)>& release, const PackOptions& options) {
  if (haar_size > kPackedMaxHaarSize)
    throw std::invalid_argument("pack_rows: a basis of " + std::to_string(haar_size) + " does not fit 16-bit indices");
  // Each row is packed on its own, then copied to its place in the words once every row's size is known: no pass
  // over all coefficients runs on one thread.
  std::vector<PackedRow> packed(n);
  std::vector<std::uint64_t> row_offset(n + 1, 0), word_offset(n + 1, 0);
  parallel_chunks(n, 256, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r) {
      RowCoefficients c = row(r);
      pack_row(c.index, c.value, c.count, options.tolerance, packed[r]);
      row_offset[r + 1] = c.count;
      if (release) release(r);
    }
  });
  for (std::size_t r = 0; r < n; ++r) {
    word_offset[r + 1] = word_offset[r] + packed[r].words.size();
    row_offset[r + 1] += row_offset[r];
  }
  // Left uninitialised until each row's copy writes it (zeroing first would fault every page in on one thread).
  std::shared_ptr<std::uint16_t[]> words(new std::uint16_t[word_offset[n]]);
  std::vector<std::uint8_t> rank(n);
  std::vector<float> basis(9 * n), error(3 * n);
  parallel_chunks(n, 256, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r) {
      PackedRow& p = packed[r];
      rank[r] = std::uint8_t(p.rank);
      std::copy(p.basis.begin(), p.basis.end(), basis.begin() + std::ptrdiff_t(9 * r));
      std::copy(p.error.begin(), p.error.end(), error.begin() + std::ptrdiff_t(3 * r));
      std::copy(p.words.begin(), p.words.end(), words.get() + word_offset[r]);
      p = PackedRow{};
    }
  });
  PackedRows out;
  out.haar_size = haar_size;
  out.row_offset = std::move(row_offset);
  const std::uint16_t* first = words.get();
  out.words = SharedArray<std::uint16_t>::borrow({first, word_offset[n]}, std::shared_ptr<const void>(std::move(words), first));
  out.rank = std::move(rank);
  out.basis = std::move(basis);
  out.encode_error = std::move(error);
  if (!out.derive_word_offsets()) throw std::logic_error("pack_rows: words and ranks disagree");
  return out;
}

PackedRows pack_rows(const TransportRows& rows, const PackOptions& options) {
  PackedRows out = pack_rows(rows.haar_size, rows.rows(), [&](std::size_t r) {
    std::uint64_t first = rows.row_offset[r];
    return RowCoefficients{rows.index.data() + first, rows.value.data() + 3 * first, rows.row_offset[r + 1] - first};
  }, {}, options);
  out.gather_count = rows.gather_count;
  out.row_begin = rows.row_begin;
  out.row_error = rows.row_error;
  out.row_energy = rows.row_energy;
  out.row_source = rows.row_source;
  return out;
}

namespace {

// One row's words decoded: per coefficient its index, then Σ_q s_q · basis_q with s_q the half values in order.
void decode_words(const std::uint16_t* w, const float* basis, int rank, std::uint64_t count, std::uint32_t* index,
                  float* value) {
  for (std::uint64_t k = 0; k < count; ++k) {
    index[k] = *w++;
    float v[3] = {0, 0, 0};
    for (int q = 0; q < rank; ++q) {
      float s = imath_half_to_float(*w++);
      for (int c = 0; c < 3; ++c) v[c] += s * basis[3 * q + c];
    }
    for (int c = 0; c < 3; ++c) value[3 * k + std::size_t(c)] = v[c];
  }
}

#if defined(__x86_64__) || defined(__i386__)
// The same with the conversion in hardware rather than Imath's 256 KB table (exact both ways, so the same floats),
// which a row's random halves would otherwise walk through the cache.
// Rank as a constant (1..3), the three channels in one vector: v = 0 + s_0·u_0 (+ s_1·u_1 (+ s_2·u_2)), the same
// single-precision operations in the same order as the scalar loop per channel, so the same floats. Each coefficient
// reads four halves and stores four floats (the fourth is the next coefficient's first, written after it), so the
// last three coefficients take the scalar loop: nothing is read past the row's words or written past its values.
template <int Rank>
__attribute__((target("f16c"))) void decode_words_f16c_rank(const std::uint16_t* w, const float* basis,
                                                            std::uint64_t count, std::uint32_t* index, float* value) {
  __m128 u[3];
  for (int q = 0; q < Rank; ++q) u[q] = _mm_setr_ps(basis[3 * q], basis[3 * q + 1], basis[3 * q + 2], 0.0f);
  std::uint64_t k = 0;
  for (; k + 3 < count; ++k, w += 1 + Rank) {
    index[k] = w[0];
    std::uint64_t halves;
    std::memcpy(&halves, w + 1, sizeof halves);
    __m128 s = _mm_cvtph_ps(_mm_cvtsi64_si128(std::int64_t(halves)));
    __m128 v = _mm_add_ps(_mm_setzero_ps(), _mm_mul_ps(_mm_shuffle_ps(s, s, 0x00), u[0]));
    if constexpr (Rank >= 2) v = _mm_add_ps(v, _mm_mul_ps(_mm_shuffle_ps(s, s, 0x55), u[1]));
    if constexpr (Rank >= 3) v = _mm_add_ps(v, _mm_mul_ps(_mm_shuffle_ps(s, s, 0xaa), u[2]));
    _mm_storeu_ps(value + 3 * k, v);
  }
  for (; k < count; ++k, w += 1 + Rank) {
    index[k] = w[0];
    float v[3] = {0, 0, 0};
    for (int q = 0; q < Rank; ++q) {
      float s = _cvtsh_ss(w[1 + q]);
      for (int c = 0; c < 3; ++c) v[c] += s * basis[3 * q + c];
    }
    for (int c = 0; c < 3; ++c) value[3 * k + std::size_t(c)] = v[c];
  }
}

__attribute__((target("f16c"))) void decode_words_f16c(const std::uint16_t* w, const float* basis, int rank,
                                                       std::uint64_t count, std::uint32_t* index, float* value) {
  switch (rank) {
    case 1: return decode_words_f16c_rank<1>(w, basis, count, index, value);
    case 2: return decode_words_f16c_rank<2>(w, basis, count, index, value);
    case 3: return decode_words_f16c_rank<3>(w, basis, count, index, value);
  }
  for (std::uint64_t k = 0; k < count; ++k) {
    index[k] = *w++;
    float v[3] = {0, 0, 0};
    for (int q = 0; q < rank; ++q) {
      float s = _cvtsh_ss(*w++);
      for (int c = 0; c < 3; ++c) v[c] += s * basis[3 * q + c];
    }
    for (int c = 0; c < 3; ++c) value[3 * k + std::size_t(c)] = v[c];
  }
}

bool has_f16c() {
  static const bool yes = __builtin_cpu_supports("f16c");
  return yes;
}
#endif

}  // namespace

void decode_packed_row_portable(const PackedRows& p, std::size_t r, std::uint32_t* index, float* value) {
  decode_words(p.words.data() + p.word_offset[r], p.basis.data() + 9 * r, p.rank[r],
               p.row_offset[r + 1] - p.row_offset[r], index, value);
}

void decode_packed_row(const PackedRows& p, std::size_t r, std::uint32_t* index, float* value) {
  int rank = p.rank[r];
  const std::uint16_t* w = p.words.data() + p.word_offset[r];
  const float* basis = p.basis.data() + 9 * r;
  std::uint64_t count = p.row_offset[r + 1] - p.row_offset[r];
#if defined(__x86_64__) || defined(__i386__)
  if (has_f16c())
    decode_words_f16c(w, basis, rank, count, index, value);
  else
#endif
    decode_words(w, basis, rank, count, index, value);
  std::uint32_t largest = 0;
  for (std::uint64_t k = 0; k < count; ++k) largest = std::max(largest, index[k]);
  if (count && largest >= p.haar_size)
    throw std::out_of_range("packed row " + std::to_string(r) + " has coefficient index " + std::to_string(largest) +
                            ", past the basis size " + std::to_string(p.haar_size));
}

namespace {

TransportRows unpacked_shell(const PackedRows& p) {
  TransportRows out;
  out.gather_count = p.gather_count;
  out.haar_size = p.haar_size;
  out.row_begin = p.row_begin;
  out.row_error.assign(p.row_error.begin(), p.row_error.end());
  out.row_energy.assign(p.row_energy.begin(), p.row_energy.end());
  out.row_source.assign(p.row_source.begin(), p.row_source.end());
  return out;
}

}  // namespace

TransportRows unpack_rows(const PackedRows& p) {
  TransportRows out = unpacked_shell(p);
  out.row_offset.assign(p.row_offset.begin(), p.row_offset.end());
  out.index.resize(p.coefficients());
  out.value.resize(3 * p.coefficients());
  parallel_chunks(p.rows(), 1024, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r)
      decode_packed_row(p, r, out.index.data() + p.row_offset[r], out.value.data() + 3 * p.row_offset[r]);
  });
  return out;
}

TransportRows unpack_rows(const PackedRows& p, std::span<const std::uint32_t> only) {
  TransportRows out = unpacked_shell(p);
  std::size_t n = p.rows();
  std::vector<std::uint8_t> wanted(n, 0);
  for (std::size_t i : only) {
    if (i < p.row_begin || i - p.row_begin >= n) throw std::invalid_argument("unpack_rows: row outside the rows");
    wanted[i - p.row_begin] = 1;
  }
  out.row_offset.assign(n + 1, 0);
  for (std::size_t r = 0; r < n; ++r)
    out.row_offset[r + 1] = out.row_offset[r] + (wanted[r] ? p.row_offset[r + 1] - p.row_offset[r] : 0);
  out.index.resize(out.row_offset[n]);
  out.value.resize(3 * out.row_offset[n]);
  parallel_chunks(n, 1024, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r)
      if (wanted[r]) decode_packed_row(p, r, out.index.data() + out.row_offset[r], out.value.data() + 3 * out.row_offset[r]);
  });
  return out;
}

}  // namespace icheat
