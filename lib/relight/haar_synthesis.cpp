// SparseHaarSynthesizer: difference arrays and one prefix sum per row.
#include "relight/haar_synthesis.h"

#include <cmath>
#include <stdexcept>

#include "wavelet/haar.h"

namespace icheat {
SparseHaarSynthesizer::SparseHaarSynthesizer(std::size_t m) : m_(m), size_(haar_size(m)), diff_(9 * m, 0.0) {
  levels_ = 0;
  while ((std::size_t(1) << levels_) < size_) ++levels_;
  inv_sqrt_width_.resize(std::size_t(levels_) + 1);
  for (int l = 0; l <= levels_; ++l) inv_sqrt_width_[std::size_t(l)] = 1.0 / std::sqrt(double(size_ >> l));
}

void SparseHaarSynthesizer::scatter(Row r, std::size_t stride, std::size_t slot, double* constant) {
  double* d = diff_.data() + slot;
  for (int c = 0; c < 3; ++c) constant[c] = 0.0;
  for (std::size_t e = 0; e < r.count; ++e) {
    std::uint32_t k = r.index[e];
    const float* v = r.value + 3 * e;
    if (k == 0) {  // the scaling function: 1/√M on every column
      for (int c = 0; c < 3; ++c) constant[c] += double(v[c]) * inv_sqrt_width_[0];
      continue;
    }
    if (k >= size_) throw std::invalid_argument("SparseHaarSynthesizer: coefficient index beyond haar_size(m)");
    int level = 31 - __builtin_clz(k);
    std::size_t width = size_ >> level, begin = (std::size_t(k) - (std::size_t(1) << level)) * width;
    std::size_t middle = begin + width / 2, end = begin + width;
    if (begin >= m_) continue;  // the support lies in the zero padding
    double w = inv_sqrt_width_[std::size_t(level)];
    for (int c = 0; c < 3; ++c) {
      double step = double(v[c]) * w;
      d[stride * begin + std::size_t(c)] += step;
      if (middle < m_) d[stride * middle + std::size_t(c)] -= 2.0 * step;
      if (end < m_) d[stride * end + std::size_t(c)] += step;
    }
  }
}

void SparseHaarSynthesizer::synthesize(const std::uint32_t* index, const float* value, std::size_t count,
                                       double* out) {
  double acc[3];
  scatter({index, value, count}, 3, 0, acc);
  double a0 = acc[0], a1 = acc[1], a2 = acc[2];  // in registers (see synthesize_update)
  double* d = diff_.data();
  double* out0 = out;
  double* out1 = out + m_;
  double* out2 = out + 2 * m_;
  for (std::size_t j = 0; j < m_; ++j) {
    a0 += d[3 * j];
    a1 += d[3 * j + 1];
    a2 += d[3 * j + 2];
    d[3 * j] = d[3 * j + 1] = d[3 * j + 2] = 0.0;  // zero for the next call, while the line is in cache
    out0[j] = a0;
    out1[j] = a1;
    out2[j] = a2;
  }
}

void SparseHaarSynthesizer::synthesize_update(Row t, Row d, Row o, double* out) {
  double acc[9];
  scatter(t, 9, 0, acc);
  scatter(d, 9, 3, acc + 3);
  scatter(o, 9, 6, acc + 6);
  // Locals, not acc[]: the array's address escaped into scatter(), which would keep the sums in memory.
  double t0 = acc[0], t1 = acc[1], t2 = acc[2], d0 = acc[3], d1 = acc[4], d2 = acc[5], o0 = acc[6], o1 = acc[7],
         o2 = acc[8];
  double* diff = diff_.data();
  double* out0 = out;
  double* out1 = out + m_;
  double* out2 = out + 2 * m_;
  for (std::size_t j = 0; j < m_; ++j) {
    double* s = diff + 9 * j;
    t0 += s[0];
    t1 += s[1];
    t2 += s[2];
    d0 += s[3];
    d1 += s[4];
    d2 += s[5];
    o0 += s[6];
    o1 += s[7];
    o2 += s[8];
    for (int q = 0; q < 9; ++q) s[q] = 0.0;
    out0[j] = d0 * t0 + o0;
    out1[j] = d1 * t1 + o1;
    out2[j] = d2 * t2 + o2;
  }
}

}  // namespace icheat
