// The Haar basis (orthonormality, layout, Parseval) and row culling (selection, error report, edge cases).
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <iterator>
#include <numeric>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/rng.h"
#include "wavelet/haar.h"

using namespace icheat;

namespace {

// Primes, powers of two, and 5000: tiles of 2048 columns that are full, partly padding and all padding.
const std::size_t kSizes[] = {1, 2, 3, 7, 13, 64, 1000, 4096, 5000, 65536};

std::vector<double> random_row(std::size_t m, std::uint64_t seed, double lo = -1, double hi = 1) {
  Rng rng(seed, 17);
  std::vector<double> row(m);
  for (double& x : row) x = lo + (hi - lo) * rng.next_double();
  return row;
}

// Transport-like rows: a smooth positive base, visibility steps and some noise.
std::vector<double> transport_row(std::size_t m, std::uint64_t seed) {
  Rng rng(seed, 23);
  std::vector<double> row(m);
  double phase = rng.next_double() * 6.28;
  for (std::size_t i = 0; i < m; ++i) {
    double t = double(i) / double(std::max<std::size_t>(m, 1));
    double visible = std::sin(40 * t + phase) > -0.3 ? 1.0 : 0.0;
    row[i] = visible * (1.5 + std::cos(7 * t + phase)) + 0.05 * rng.next_double();
  }
  return row;
}

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  long double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += static_cast<long double>(a[i]) * b[i];
  return static_cast<double>(s);
}

std::vector<double> forward(const std::vector<double>& samples) {
  std::vector<double> coefficients(haar_size(samples.size())), scratch(coefficients.size());
  haar_forward_padded(samples, coefficients, scratch);
  return coefficients;
}

std::vector<double> inverse(const std::vector<double>& coefficients, std::size_t m) {
  std::vector<double> samples(m), scratch(coefficients.size());
  haar_inverse_truncated(coefficients, samples, scratch);
  return samples;
}

// The relative L2 distance of b from a.
double relative_distance(const std::vector<double>& a, const std::vector<double>& b) {
  long double d = 0, n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    long double e = static_cast<long double>(a[i]) - b[i];
    d += e * e;
    n += static_cast<long double>(a[i]) * a[i];
  }
  return n > 0 ? static_cast<double>(std::sqrt(d / n)) : static_cast<double>(std::sqrt(d));
}

CulledRow compress(const std::vector<std::vector<double>>& channels, const CullOptions& options) {
  RowCompressor compressor(channels[0].size(), static_cast<int>(channels.size()));
  std::vector<const double*> rows;
  for (const auto& channel : channels) rows.push_back(channel.data());
  CulledRow out;
  compressor.compress(rows.data(), options, out);
  return out;
}

// Per-coefficient energies sum_c coef_c² of a row, from an independent transform.
std::vector<double> energies(const std::vector<std::vector<double>>& channels) {
  std::vector<double> e(haar_size(channels[0].size()), 0.0);
  for (const auto& channel : channels) {
    std::vector<double> coefficients = forward(channel);
    for (std::size_t k = 0; k < e.size(); ++k) e[k] += coefficients[k] * coefficients[k];
  }
  return e;
}

// The relative error per channel if exactly `kept` (sorted) were kept, from an independent transform.
std::vector<double> truncation_errors(const std::vector<std::vector<double>>& channels,
                                      const std::vector<std::uint32_t>& kept) {
  std::vector<double> errors;
  for (const auto& channel : channels) {
    std::vector<double> coefficients = forward(channel);
    long double dropped = 0, total = 0;
    for (std::size_t k = 0; k < coefficients.size(); ++k) {
      long double e = static_cast<long double>(coefficients[k]) * coefficients[k];
      total += e;
      if (!std::binary_search(kept.begin(), kept.end(), static_cast<std::uint32_t>(k))) dropped += e;
    }
    errors.push_back(total > 0 ? static_cast<double>(std::sqrt(dropped / total)) : 0.0);
  }
  return errors;
}

}  // namespace

TEST(HaarTransform, SizeIsNextPowerOfTwo) {
  EXPECT_EQ(haar_size(0), 1u);
  EXPECT_EQ(haar_size(1), 1u);
  EXPECT_EQ(haar_size(2), 2u);
  EXPECT_EQ(haar_size(3), 4u);
  EXPECT_EQ(haar_size(13), 16u);
  EXPECT_EQ(haar_size(1000), 1024u);
  EXPECT_EQ(haar_size(4096), 4096u);
  EXPECT_EQ(haar_size(65537), 131072u);
}

TEST(HaarTransform, ForwardThenInverseIsIdentity) {
  for (std::size_t m : kSizes) {
    SCOPED_TRACE(m);
    std::vector<double> row = random_row(m, m);
    EXPECT_LT(relative_distance(row, inverse(forward(row), m)), 1e-12);

    std::vector<double> padded(haar_size(m), 0.0);
    std::copy(row.begin(), row.end(), padded.begin());
    std::vector<double> v = padded;
    haar_forward(v);
    EXPECT_EQ(v, forward(row)) << "in-place and padded transforms must agree bit for bit";
    haar_inverse(v);
    EXPECT_LT(relative_distance(padded, v), 1e-12);
  }
}

TEST(HaarTransform, ParsevalAndInnerProducts) {
  for (std::size_t m : kSizes) {
    SCOPED_TRACE(m);
    std::vector<double> a = random_row(m, 100 + m), b = random_row(m, 200 + m, -3, 5);
    std::vector<double> wa = forward(a), wb = forward(b);
    EXPECT_NEAR(dot(wa, wa), dot(a, a), 1e-12 * dot(a, a));
    EXPECT_NEAR(dot(wa, wb), dot(a, b), 1e-12 * std::sqrt(dot(a, a) * dot(b, b)));
  }
}

// Transforming the unit vectors gives the basis matrix: orthogonal, and each row is the documented Haar function.
TEST(HaarTransform, BasisIsOrthonormalInHeapLayout) {
  const std::size_t size = 16;
  std::vector<std::vector<double>> w(size);  // w[j] = coefficients of unit vector j = column j of the basis
  for (std::size_t j = 0; j < size; ++j) {
    std::vector<double> e(size, 0.0);
    e[j] = 1;
    w[j] = forward(e);
  }
  for (std::size_t a = 0; a < size; ++a)
    for (std::size_t b = 0; b < size; ++b) {
      double rows = 0, columns = 0;
      for (std::size_t j = 0; j < size; ++j) {
        rows += w[j][a] * w[j][b];
        columns += w[a][j] * w[b][j];
      }
      EXPECT_NEAR(rows, a == b ? 1.0 : 0.0, 1e-14) << a << "," << b;
      EXPECT_NEAR(columns, a == b ? 1.0 : 0.0, 1e-14) << a << "," << b;
    }
  // Coefficient k >= 1 at level l covers [(k − 2^l)·w, (k − 2^l + 1)·w), w = M/2^l: +1/√w left, −1/√w right.
  for (std::size_t j = 0; j < size; ++j) EXPECT_NEAR(w[j][0], 1 / std::sqrt(double(size)), 1e-15);
  for (std::size_t k = 1; k < size; ++k) {
    std::size_t level = std::bit_width(k) - 1, width = size >> level, begin = (k - (std::size_t{1} << level)) * width;
    for (std::size_t j = 0; j < size; ++j) {
      double expected = 0;
      if (j >= begin && j < begin + width) expected = (j < begin + width / 2 ? 1 : -1) / std::sqrt(double(width));
      EXPECT_NEAR(w[j][k], expected, 1e-15) << "coefficient " << k << " column " << j;
    }
  }
}

TEST(HaarTransform, ConstantRowHasOneCoefficient) {
  for (std::size_t size : {1, 2, 64, 65536}) {
    std::vector<double> coefficients = forward(std::vector<double>(size, 2.5));
    EXPECT_NEAR(coefficients[0], 2.5 * std::sqrt(double(size)), 1e-13 * std::sqrt(double(size)));
    for (std::size_t k = 1; k < size; ++k) ASSERT_EQ(coefficients[k], 0.0) << size << " " << k;
  }
}

TEST(HaarTransform, RejectsBadLengths) {
  std::vector<double> v(6), scratch(8);
  EXPECT_THROW(haar_forward(v), RuntimeError);
  EXPECT_THROW(haar_inverse(v), RuntimeError);
  std::vector<double> eight(8), short_scratch(4);
  EXPECT_THROW(haar_forward(eight, short_scratch), RuntimeError);
  std::vector<double> wrong(4);
  EXPECT_THROW(haar_forward_padded(v, wrong, scratch), RuntimeError);
}

TEST(WaveletCull, ReportedErrorMatchesReconstruction) {
  for (std::size_t m : {7, 13, 1000, 4096, 5000, 16384}) {
    for (int channels = 1; channels <= 3; ++channels) {
      for (double max_error : {-1.0, 0.2, 0.02}) {
        SCOPED_TRACE(testing::Message() << "m " << m << " channels " << channels << " max_error " << max_error);
        std::vector<std::vector<double>> rows;
        for (int c = 0; c < channels; ++c) rows.push_back(transport_row(m, 31 * m + c));
        CullOptions options;
        options.keep = std::max<std::size_t>(1, m / 20);
        options.max_error = max_error;
        CulledRow row = compress(rows, options);
        ASSERT_EQ(row.value.size(), row.index.size() * channels);
        std::vector<double> expected = truncation_errors(rows, row.index);
        for (int c = 0; c < channels; ++c) {
          // Parseval holds over the M padded columns: rebuild all of them against the zero-padded row.
          std::size_t size = haar_size(m);
          std::vector<double> padded = rows[c], rebuilt(size);
          padded.resize(size, 0.0);
          reconstruct(row, channels, c, size, rebuilt);
          EXPECT_NEAR(row.stored_error[c], relative_distance(padded, rebuilt), 1e-9);
          // Over the m real columns the error can only be smaller (the padding's share is discarded).
          std::vector<double> samples(m);
          reconstruct(row, channels, c, m, samples);
          double actual = relative_distance(rows[c], samples);
          if (m == size) {
            EXPECT_NEAR(row.stored_error[c], actual, 1e-9);
          } else {
            EXPECT_LE(actual, row.stored_error[c] + 1e-12);
          }
          EXPECT_NEAR(row.relative_error[c], expected[c], 1e-9);
          if (max_error < 0) {
            EXPECT_GT(row.relative_error[c], 1e-4) << "the test needs a lossy case";
          }
          // Float storage of the kept values adds at most ~float epsilon to the truncation error.
          EXPECT_GE(row.stored_error[c], row.relative_error[c]);
          EXPECT_LT(row.stored_error[c] - row.relative_error[c], 1e-6);
          double total = dot(rows[c], rows[c]);
          EXPECT_NEAR(row.total_energy[c], total, 1e-12 * total);
          EXPECT_NEAR(std::sqrt(std::max(0.0, row.total_energy[c] - row.kept_energy[c]) / row.total_energy[c]),
                      row.relative_error[c], 1e-7);
        }
      }
    }
  }
}

TEST(WaveletCull, TopKMatchesBruteForceSort) {
  for (std::size_t m : {13, 1000, 5000, 65536}) {
    for (int channels = 1; channels <= 3; ++channels) {
      for (std::size_t keep : {1, 5, 100}) {
        SCOPED_TRACE(testing::Message() << "m " << m << " channels " << channels << " keep " << keep);
        std::vector<std::vector<double>> rows;
        for (int c = 0; c < channels; ++c) rows.push_back(random_row(m, 7 * m + c + keep));
        std::vector<double> e = energies(rows);
        std::vector<std::uint32_t> order(e.size());
        std::iota(order.begin(), order.end(), 0u);
        std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return e[a] > e[b]; });
        std::vector<std::uint32_t> expected;
        for (std::uint32_t k : order)
          if (expected.size() < keep && e[k] > 0) expected.push_back(k);
        std::sort(expected.begin(), expected.end());

        for (CullMethod method : {CullMethod::kStreaming, CullMethod::kNthElement}) {
          CullOptions options;
          options.keep = keep;
          options.method = method;
          CulledRow row = compress(rows, options);
          EXPECT_EQ(row.index, expected) << (method == CullMethod::kStreaming ? "streaming" : "nth_element");
          std::vector<double> coefficients = forward(rows[0]);
          for (std::size_t i = 0; i < row.index.size(); ++i)
            EXPECT_EQ(row.value[i * channels], static_cast<float>(coefficients[row.index[i]]));
        }
      }
    }
  }
}

// One compressor reused over rows of very different shape and scale (smooth, noisy, one spike, ×1e-20, ×1e20):
// the starting bar it carries from the previous row (half that row's K-th energy share) sometimes admits too few
// candidates and must fall back; the kept set is still exactly the top K.
TEST(WaveletCull, ReusedCompressorKeepsTheTopKWhateverThePreviousRow) {
  const std::size_t m = 4096, keep = 64;
  RowCompressor reused(m, 1);
  for (int r = 0; r < 40; ++r) {
    std::vector<double> row = random_row(m, 1000 + std::uint64_t(r));
    double scale = r % 5 == 3 ? 1e-20 : r % 5 == 4 ? 1e20 : 1.0;
    if (r % 3 == 0) std::fill(row.begin(), row.end(), 0.0), row[std::size_t(r) * 97 % m] = 1.0;  // one spike
    if (r % 3 == 1)
      for (std::size_t j = 0; j < m; ++j) row[j] = std::sin(double(j) * 0.001) + 2.0;  // smooth: few large details
    for (double& v : row) v *= scale;
    SCOPED_TRACE(testing::Message() << "row " << r);
    const double* channels[1] = {row.data()};
    CullOptions streaming, reference;
    streaming.keep = reference.keep = keep;
    reference.method = CullMethod::kNthElement;
    CulledRow got, expected;
    reused.compress(channels, streaming, got);
    RowCompressor fresh(m, 1);
    fresh.compress(channels, reference, expected);
    EXPECT_EQ(got.index, expected.index);
    EXPECT_EQ(got.value, expected.value);
  }
}

TEST(WaveletCull, KeepZeroKeepsEveryNonzeroCoefficient) {
  std::vector<double> row = random_row(1000, 5);
  std::fill(row.begin() + 100, row.begin() + 612, 0.0);  // zero blocks give zero details
  std::vector<double> coefficients = forward(row);
  std::vector<std::uint32_t> nonzero;
  for (std::uint32_t k = 0; k < coefficients.size(); ++k)
    if (coefficients[k] != 0) nonzero.push_back(k);
  ASSERT_LT(nonzero.size(), coefficients.size());
  CullOptions options;
  options.keep = 0;
  CulledRow culled = compress({row}, options);
  EXPECT_EQ(culled.index, nonzero);
  EXPECT_EQ(culled.relative_error[0], 0.0);
  EXPECT_LT(culled.stored_error[0], 1e-7);
}

TEST(WaveletCull, MaxErrorMeetsBoundAndIsMinimal) {
  for (std::size_t m : {13, 1000, 4096, 5000}) {
    for (int channels = 1; channels <= 3; ++channels) {
      for (double bound : {0.5, 0.1, 0.01, 1e-4}) {
        SCOPED_TRACE(testing::Message() << "m " << m << " channels " << channels << " bound " << bound);
        std::vector<std::vector<double>> rows;
        // Channels of very different brightness: the per-channel bound must hold for the dim one too.
        for (int c = 0; c < channels; ++c) {
          rows.push_back(transport_row(m, 11 * m + c));
          for (double& x : rows.back()) x *= std::pow(100.0, -c);
        }
        CullOptions options;
        options.max_error = bound;
        CulledRow row = compress(rows, options);
        std::vector<double> errors = truncation_errors(rows, row.index);
        for (int c = 0; c < channels; ++c) {
          EXPECT_LE(row.relative_error[c], bound);
          EXPECT_LE(errors[c], bound * (1 + 1e-12));
        }
        // No single kept coefficient can be dropped: with it, some channel's error exceeds the bound (up to the
        // rounding of sums taken in another order).
        std::vector<std::vector<double>> coefficients;
        std::vector<long double> total(channels, 0), dropped(channels, 0);
        for (int c = 0; c < channels; ++c) {
          coefficients.push_back(forward(rows[c]));
          for (std::uint32_t k = 0; k < coefficients[c].size(); ++k) {
            long double e = static_cast<long double>(coefficients[c][k]) * coefficients[c][k];
            total[c] += e;
            if (!std::binary_search(row.index.begin(), row.index.end(), k)) dropped[c] += e;
          }
        }
        std::size_t droppable = 0;
        for (std::uint32_t k : row.index) {
          bool fits = true;
          for (int c = 0; c < channels; ++c) {
            long double e = static_cast<long double>(coefficients[c][k]) * coefficients[c][k];
            fits = fits && std::sqrt((dropped[c] + e) / total[c]) <= bound * (1 - 1e-9);
          }
          droppable += fits;
        }
        EXPECT_EQ(droppable, 0u);
        if (channels == 1) {  // one channel: the smallest possible count is the shortest prefix by energy
          std::vector<double> e = energies(rows);
          std::sort(e.begin(), e.end(), std::greater<>());
          long double sum = 0, kept = 0;
          for (double x : e) sum += x;
          std::size_t count = 0;
          while (std::sqrt(std::max<long double>(0, sum - kept) / sum) > bound) kept += e[count++];
          EXPECT_EQ(row.index.size(), count);
        }
      }
    }
  }
}

TEST(WaveletCull, MaxErrorEdgeCases) {
  std::vector<double> row = random_row(100, 3);
  CullOptions options;
  options.max_error = 1.0;  // dropping everything has relative error exactly 1
  EXPECT_TRUE(compress({row}, options).index.empty());
  options.max_error = 0.0;
  CulledRow all = compress({row}, options);
  // 28 zero padding columns [100, 128) hold 14 + 7 + 3 + 1 details that are exactly zero.
  EXPECT_EQ(all.index.size(), 128u - 25u);
  EXPECT_EQ(all.relative_error[0], 0.0);
  // A black channel meets any bound; the others decide.
  std::vector<double> black(100, 0.0);
  options.max_error = 0.1;
  CulledRow mixed = compress({row, black, row}, options);
  CulledRow alone = compress({row}, options);
  EXPECT_EQ(mixed.index, alone.index);
  EXPECT_EQ(mixed.total_energy[1], 0.0);
  EXPECT_EQ(mixed.relative_error[1], 0.0);
  for (std::size_t i = 0; i < mixed.index.size(); ++i) EXPECT_EQ(mixed.value[i * 3 + 1], 0.0f);
  options.max_error = std::nan("");
  EXPECT_THROW(compress({row}, options), RuntimeError);
}

TEST(WaveletCull, DyadicPiecewiseConstantRowIsExact) {
  const std::size_t size = 4096;
  std::vector<double> row(size);
  const double levels[] = {3.0, -1.0, 0.5, 7.0};  // constant on quarters: scaling + 1 + 2 details
  for (std::size_t i = 0; i < size; ++i) row[i] = levels[i / (size / 4)];
  CulledRow culled = compress({row}, CullOptions{});
  EXPECT_EQ(culled.index, (std::vector<std::uint32_t>{0, 1, 2, 3}));
  EXPECT_EQ(culled.relative_error[0], 0.0);
  // Analytic coefficients: scaling = sum/√M, top detail = (left − right)/√M, quarter details = (a − b)·(M/4)/√(M/2).
  double q = size / 4.0;
  EXPECT_NEAR(culled.value[0], (3.0 - 1.0 + 0.5 + 7.0) * q / std::sqrt(double(size)), 1e-4);
  EXPECT_NEAR(culled.value[1], ((3.0 - 1.0) - (0.5 + 7.0)) * q / std::sqrt(double(size)), 1e-4);
  EXPECT_NEAR(culled.value[2], (3.0 + 1.0) * q / std::sqrt(size / 2.0), 1e-4);
  EXPECT_NEAR(culled.value[3], (0.5 - 7.0) * q / std::sqrt(size / 2.0), 1e-4);

  CulledRow constant = compress({std::vector<double>(size, 0.25)}, CullOptions{});
  ASSERT_EQ(constant.index, std::vector<std::uint32_t>{0});
  EXPECT_FLOAT_EQ(constant.value[0], 0.25f * 64);
  EXPECT_EQ(constant.relative_error[0], 0.0);
}

TEST(WaveletCull, ZeroRowGivesEmptySet) {
  for (double max_error : {-1.0, 0.0, 0.1}) {
    CullOptions options;
    options.max_error = max_error;
    for (int channels = 1; channels <= 3; ++channels) {
      CulledRow row = compress(std::vector<std::vector<double>>(channels, std::vector<double>(1000, 0.0)), options);
      EXPECT_TRUE(row.index.empty());
      EXPECT_TRUE(row.value.empty());
      for (int c = 0; c < 3; ++c) {
        EXPECT_EQ(row.total_energy[c], 0.0);
        EXPECT_EQ(row.relative_error[c], 0.0);
        EXPECT_EQ(row.stored_error[c], 0.0);
      }
    }
  }
}

TEST(WaveletCull, HugeDynamicRangeStaysFinite) {
  const std::size_t m = 4096;
  Rng rng(9, 9);
  std::vector<double> row(m);
  for (double& x : row) x = std::pow(10.0, -30 + 60 * rng.next_double()) * (rng.next_double() < 0.5 ? -1 : 1);
  std::vector<double> tiny(m);
  for (double& x : tiny) x = 1e-30 * (1 + rng.next_double());
  for (double max_error : {-1.0, 0.01}) {
    CullOptions options;
    options.max_error = max_error;
    CulledRow culled = compress({row, tiny}, options);
    ASSERT_FALSE(culled.index.empty());
    for (float v : culled.value) EXPECT_TRUE(std::isfinite(v));
    for (int c = 0; c < 2; ++c) {
      EXPECT_TRUE(std::isfinite(culled.total_energy[c]));
      EXPECT_GT(culled.total_energy[c], 0.0);
      EXPECT_TRUE(std::isfinite(culled.relative_error[c]));
      EXPECT_TRUE(std::isfinite(culled.stored_error[c]));
      EXPECT_LE(culled.relative_error[c], 1.0);
      std::vector<double> rebuilt(m);
      reconstruct(culled, 2, c, m, rebuilt);
      EXPECT_NEAR(culled.stored_error[c], relative_distance(c == 0 ? row : tiny, rebuilt), 1e-9);
    }
    if (max_error >= 0) {
      EXPECT_LE(culled.relative_error[1], max_error) << "the dim channel has its own bound";
    }
  }
  std::vector<double> bad = row;
  bad[17] = std::nan("");
  EXPECT_THROW(compress({bad}, CullOptions{}), RuntimeError);
  bad[17] = INFINITY;
  EXPECT_THROW(compress({bad}, CullOptions{}), RuntimeError);
}

TEST(WaveletCull, TiesGoToLowerIndexDeterministically) {
  // Alternating ±1: every finest detail is √2, everything else 0 — 32 exact ties.
  std::vector<double> row(64);
  for (std::size_t i = 0; i < row.size(); ++i) row[i] = i % 2 ? -1.0 : 1.0;
  for (CullMethod method : {CullMethod::kStreaming, CullMethod::kNthElement}) {
    CullOptions options;
    options.keep = 5;
    options.method = method;
    EXPECT_EQ(compress({row}, options).index, (std::vector<std::uint32_t>{32, 33, 34, 35, 36}));
  }
  CullOptions options;
  options.max_error = std::sqrt(27.5 / 32.0);  // 5 of the 32 equal coefficients must stay
  EXPECT_EQ(compress({row}, options).index, (std::vector<std::uint32_t>{32, 33, 34, 35, 36}));

  // 2048 ties offered through many cuts of the candidate buffer (each cut keeps 100 of 200): the first 100 stay,
  // on the dense path and on the sparse one (every other sample absent: ties of half the energy, after the average
  // coefficient 0, which is now far larger).
  std::vector<double> wide(4096);
  for (std::size_t i = 0; i < wide.size(); ++i) wide[i] = i % 2 ? -1.0 : 1.0;
  std::vector<std::uint32_t> first100(100);
  std::iota(first100.begin(), first100.end(), 2048u);
  for (CullMethod method : {CullMethod::kStreaming, CullMethod::kNthElement}) {
    CullOptions o;
    o.keep = 100;
    o.method = method;
    EXPECT_EQ(compress({wide}, o).index, first100);
  }
  RowCompressor sparse(wide.size(), 1);
  std::vector<std::uint32_t> even;
  std::vector<float> ones;
  for (std::uint32_t i = 0; i < wide.size(); i += 2) even.push_back(i), ones.push_back(1.0f);
  CulledRow culled;
  CullOptions o;
  o.keep = 100;
  sparse.compress_sparse(even, ones, o, culled, SparsePath::kSparse);
  std::vector<std::uint32_t> average_and_first99 = {0};
  average_and_first99.insert(average_and_first99.end(), first100.begin(), first100.end() - 1);
  EXPECT_EQ(culled.index, average_and_first99);

  // Reusing one compressor gives the same bytes as fresh ones.
  std::vector<double> a = transport_row(4096, 1), b = transport_row(4096, 2);
  RowCompressor reused(4096, 2);
  const double* first[] = {a.data(), b.data()};
  const double* second[] = {b.data(), a.data()};
  CulledRow x1, y, x2;
  for (double max_error : {-1.0, 0.05}) {
    CullOptions o;
    o.max_error = max_error;
    reused.compress(first, o, x1);
    reused.compress(second, o, y);
    reused.compress(first, o, x2);
    EXPECT_EQ(x1.index, x2.index);
    EXPECT_EQ(x1.value, x2.value);
    EXPECT_EQ(x1.relative_error, x2.relative_error);
    CulledRow fresh = compress({a, b}, o);
    EXPECT_EQ(fresh.index, x1.index);
    EXPECT_EQ(fresh.value, x1.value);
  }
}

TEST(WaveletCull, SparseDotIsRowTimesVector) {
  const std::size_t m = 1000;
  std::vector<double> a = transport_row(m, 4), b = transport_row(m, 5), light = random_row(m, 6, 0, 2);
  CullOptions options;
  options.keep = 64;
  CulledRow row = compress({a, b}, options);
  std::vector<double> dense = forward(light);
  for (int c = 0; c < 2; ++c) {
    std::vector<double> rebuilt(m);
    reconstruct(row, 2, c, m, rebuilt);
    double expected = dot(rebuilt, light);
    EXPECT_NEAR(sparse_dot(row, 2, c, dense), expected, 1e-9 * std::abs(expected));
  }
  EXPECT_THROW(sparse_dot(row, 2, 2, dense), RuntimeError);
  EXPECT_THROW(sparse_dot(row, 3, 0, dense), RuntimeError);
}

TEST(WaveletCull, RejectsBadChannelCounts) {
  EXPECT_THROW(RowCompressor(100, 0), RuntimeError);
  EXPECT_THROW(RowCompressor(100, 4), RuntimeError);
}

// ---- compress_sparse: the same CulledRow as compress() on the densified row, bit for bit.
namespace {

struct SparseRow {
  std::size_t m;
  int channels;
  std::vector<std::uint32_t> index;
  std::vector<float> value;  // channels per entry
  std::vector<std::vector<double>> dense() const {
    std::vector<std::vector<double>> rows(static_cast<std::size_t>(channels), std::vector<double>(m, 0.0));
    for (std::size_t i = 0; i < index.size(); ++i)
      for (int c = 0; c < channels; ++c) rows[static_cast<std::size_t>(c)][index[i]] = value[i * channels + c];
    return rows;
  }
};

enum class Pattern { kEmpty, kFirst, kLast, kMiddle, kAll, kRuns, kConstantRuns, kScattered1, kScattered10, kHalf };
const Pattern kPatterns[] = {Pattern::kEmpty,  Pattern::kFirst,        Pattern::kLast,       Pattern::kMiddle,
                             Pattern::kAll,    Pattern::kRuns,         Pattern::kConstantRuns, Pattern::kScattered1,
                             Pattern::kScattered10, Pattern::kHalf};

// Values of mixed sign and magnitude, some channels ±0 and some whole entries ±0 (still listed), or all 1. A zero's
// sign shows in a kept coefficient whose other channels are not 0, so it must come out as the dense transform's.
SparseRow make_sparse_row(std::size_t m, int channels, Pattern pattern, std::uint64_t seed) {
  Rng rng(seed, 29);
  SparseRow row{m, channels, {}, {}};
  std::vector<bool> on(m, false);
  auto range = [&](std::size_t a, std::size_t b) {
    for (std::size_t j = a; j < std::min(b, m); ++j) on[j] = true;
  };
  switch (pattern) {
    case Pattern::kEmpty: break;
    case Pattern::kFirst: range(0, 1); break;
    case Pattern::kLast: range(m - 1, m); break;
    case Pattern::kMiddle: range(m / 2, m / 2 + 1); break;
    case Pattern::kAll: range(0, m); break;
    case Pattern::kRuns:
    case Pattern::kConstantRuns:
      for (int r = 0; r < 4; ++r) {
        std::size_t a = rng.next_u32() % m, len = 1 + rng.next_u32() % std::max<std::size_t>(m / 8, 1);
        range(a, a + len);
      }
      break;
    case Pattern::kScattered1:
    case Pattern::kScattered10:
    case Pattern::kHalf: {
      double p = pattern == Pattern::kScattered1 ? 0.01 : pattern == Pattern::kScattered10 ? 0.1 : 0.5;
      for (std::size_t j = 0; j < m; ++j) on[j] = rng.next_double() < p;
      break;
    }
  }
  for (std::size_t j = 0; j < m; ++j) {
    if (!on[j]) continue;
    row.index.push_back(static_cast<std::uint32_t>(j));
    bool zero_entry = pattern != Pattern::kConstantRuns && rng.next_double() < 0.05;
    for (int c = 0; c < channels; ++c) {
      float v = 1.0f;
      if (pattern != Pattern::kConstantRuns) {
        double u = rng.next_double();
        v = zero_entry || u < 0.15 ? (rng.next_u32() % 2 ? -0.0f : 0.0f)
                                   : float((u - 0.6) * std::exp2(double(rng.next_u32() % 16) - 8.0));
      }
      row.value.push_back(v);
    }
  }
  return row;
}

std::uint32_t bits(float x) { return std::bit_cast<std::uint32_t>(x); }

// Everything compress() reports, compared exactly (floats by their bits; a kept value is never a zero).
void expect_same_row(const CulledRow& expected, const CulledRow& actual, const std::string& what) {
  ASSERT_EQ(expected.index, actual.index) << what;
  ASSERT_EQ(expected.value.size(), actual.value.size()) << what;
  for (std::size_t i = 0; i < expected.value.size(); ++i)
    ASSERT_EQ(bits(expected.value[i]), bits(actual.value[i])) << what << " value " << i;
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(expected.total_energy[c], actual.total_energy[c]) << what << " channel " << c;
    EXPECT_EQ(expected.kept_energy[c], actual.kept_energy[c]) << what << " channel " << c;
    EXPECT_EQ(expected.relative_error[c], actual.relative_error[c]) << what << " channel " << c;
    EXPECT_EQ(expected.stored_error[c], actual.stored_error[c]) << what << " channel " << c;
  }
}

std::vector<CullOptions> sparse_test_modes() {
  std::vector<CullOptions> modes;
  for (std::size_t keep : {std::size_t{1}, std::size_t{5}, std::size_t{100}, std::size_t{0}, std::size_t{1} << 20}) {
    CullOptions o;
    o.keep = keep;
    modes.push_back(o);
    o.method = CullMethod::kNthElement;
    modes.push_back(o);
  }
  for (double max_error : {0.0, 1e-4, 0.01, 0.1, 0.5, 1.0}) {
    CullOptions o;
    o.max_error = max_error;
    modes.push_back(o);
  }
  return modes;
}

std::string describe(std::size_t m, int channels, int pattern, const CullOptions& o, const char* path) {
  return "m=" + std::to_string(m) + " C=" + std::to_string(channels) + " pattern=" + std::to_string(pattern) +
         " keep=" + std::to_string(o.keep) + " max_error=" + std::to_string(o.max_error) +
         (o.method == CullMethod::kNthElement ? " nth" : "") + " path=" + path;
}

}  // namespace

TEST(WaveletSparse, SameRowAsDenseForEveryPatternSizeAndMode) {
  // Primes, powers of two and one more or less: tiles of 2048 full, partly padding and all padding; m = 1, 2.
  const std::size_t sizes[] = {1, 2, 3, 5, 7, 13, 16, 17, 64, 1000, 2047, 2048, 2049, 4099, 5000, 65521, 65536};
  const std::vector<CullOptions> modes = sparse_test_modes();
  std::size_t rows_checked = 0, kept_total = 0;
  for (std::size_t m : sizes) {
    for (int channels : {1, 2, 3}) {
      if (m > 5000 && channels == 2) continue;  // keep the test quick; 1 and 3 cover the large sizes
      RowCompressor dense(m, channels), sparse(m, channels);
      for (Pattern pattern : kPatterns) {
        SparseRow row = make_sparse_row(m, channels, pattern, 7919 * m + 31 * std::uint64_t(pattern) + channels);
        std::vector<std::vector<double>> rows = row.dense();
        std::vector<const double*> pointers;
        for (const auto& r : rows) pointers.push_back(r.data());
        for (const CullOptions& options : modes) {
          CulledRow expected, actual;
          dense.compress(pointers.data(), options, expected);
          kept_total += expected.index.size();
          for (SparsePath path : {SparsePath::kSparse, SparsePath::kDense, SparsePath::kAuto}) {
            sparse.compress_sparse(row.index, row.value, options, actual, path);
            const char* name = path == SparsePath::kSparse ? "sparse" : path == SparsePath::kDense ? "dense" : "auto";
            expect_same_row(expected, actual, describe(m, channels, int(pattern), options, name));
            if (HasFatalFailure()) return;
          }
          ++rows_checked;
        }
      }
    }
  }
  EXPECT_GT(rows_checked, 1000u);
  EXPECT_GT(kept_total, 100000u);  // the comparisons were not all of empty rows
}

TEST(WaveletSparse, KnownCoefficientsOfOneEntryAndOfARun) {
  // One entry x at column j of m = 8 (M = 8): coefficient 0 is x/√8, and the detail of each level over j is
  // ±x/√w; a sparse transform that skipped a level or a sign would fail here.
  const std::size_t m = 8;
  RowCompressor compressor(m, 1);
  CulledRow row;
  CullOptions all;
  all.keep = 0;
  std::uint32_t j = 5;
  float x = 3.0f;
  compressor.compress_sparse(std::vector<std::uint32_t>{j}, std::vector<float>{x}, all, row, SparsePath::kSparse);
  // Index 0: sum/√8; 1: (left − right)/√8, j in the right half; 3: [4, 8) → j in the left quarter [4, 6);
  // 6: the pair [4, 6) → j = 5 is the right one.
  ASSERT_EQ(row.index, (std::vector<std::uint32_t>{0, 1, 3, 6}));
  EXPECT_NEAR(row.value[0], x / std::sqrt(8.0), 1e-6);
  EXPECT_NEAR(row.value[1], -x / std::sqrt(8.0), 1e-6);
  EXPECT_NEAR(row.value[2], x / std::sqrt(4.0), 1e-6);
  EXPECT_NEAR(row.value[3], -x / std::sqrt(2.0), 1e-6);
  EXPECT_EQ(row.relative_error[0], 0.0);
  EXPECT_NEAR(row.total_energy[0], 9.0, 1e-12);

  // A constant run over a whole dyadic block [8, 16) of m = 32: coefficient 0, the top detail and the one of the
  // block's parent only.
  RowCompressor run(32, 1);
  std::vector<std::uint32_t> index;
  for (std::uint32_t i = 8; i < 16; ++i) index.push_back(i);
  run.compress_sparse(index, std::vector<float>(8, 1.0f), all, row, SparsePath::kSparse);
  EXPECT_EQ(row.index, (std::vector<std::uint32_t>{0, 1, 2}));
}

TEST(WaveletSparse, SignsOfZerosAreTheDenseTransforms) {
  // −0 next to an absent (+0) sample: (−0 + 0)·r = +0 but (−0 − 0)·r = −0; and m odd, where the dense transform
  // takes the lone last sample as x·r (an average of −0 stays −0). Channel 1 keeps the coefficients nonzero.
  for (std::size_t m : {std::size_t{3}, std::size_t{5}, std::size_t{6}, std::size_t{2049}}) {
    for (std::uint32_t j : {std::uint32_t(m - 1), std::uint32_t(m - 2), std::uint32_t(0)}) {
      SparseRow row{m, 2, {j}, {-0.0f, 1.5f}};
      std::vector<std::vector<double>> rows = row.dense();
      const double* pointers[] = {rows[0].data(), rows[1].data()};
      RowCompressor compressor(m, 2);
      CullOptions all;
      all.keep = 0;
      CulledRow expected, actual;
      compressor.compress(pointers, all, expected);
      compressor.compress_sparse(row.index, row.value, all, actual, SparsePath::kSparse);
      ASSERT_FALSE(expected.index.empty());
      expect_same_row(expected, actual, "m=" + std::to_string(m) + " j=" + std::to_string(j));
    }
  }
}

TEST(WaveletSparse, RowsOfZerosGiveTheDenseResult) {
  // Entries that are all +0 are absent ones; −0 entries are not (and still give no coefficient to keep).
  for (float zero : {0.0f, -0.0f}) {
    for (std::size_t m : {std::size_t{1}, std::size_t{7}, std::size_t{4096}}) {
      SparseRow row{m, 3, {}, {}};
      for (std::uint32_t j = 0; j < m; j += 2) {
        row.index.push_back(j);
        for (int c = 0; c < 3; ++c) row.value.push_back(zero);
      }
      std::vector<std::vector<double>> rows = row.dense();
      const double* pointers[] = {rows[0].data(), rows[1].data(), rows[2].data()};
      RowCompressor compressor(m, 3);
      for (const CullOptions& options : sparse_test_modes()) {
        CulledRow expected, actual;
        compressor.compress(pointers, options, expected);
        compressor.compress_sparse(row.index, row.value, options, actual, SparsePath::kSparse);
        EXPECT_TRUE(actual.index.empty());
        expect_same_row(expected, actual, "zero rows, m=" + std::to_string(m));
      }
    }
  }
}

TEST(WaveletSparse, ReusedCompressorAndMixedPathsGiveTheSameBytes) {
  const std::size_t m = 5000;
  RowCompressor reused(m, 3);
  CullOptions options;
  options.keep = 50;
  std::vector<CulledRow> first;
  for (int pass = 0; pass < 2; ++pass) {
    for (int r = 0; r < 12; ++r) {
      Pattern pattern = kPatterns[std::size_t(r) % std::size(kPatterns)];
      SparseRow row = make_sparse_row(m, 3, pattern, 1234 + std::uint64_t(r));
      // Alternate the paths, and the modes, so every buffer is left in some other use's state.
      SparsePath path = (r + pass) % 2 ? SparsePath::kSparse : SparsePath::kDense;
      CullOptions o = options;
      if (r % 3 == 2) o.max_error = 0.02;
      CulledRow out;
      reused.compress_sparse(row.index, row.value, o, out, path);
      if (pass == 0) {
        first.push_back(out);
      } else {
        expect_same_row(first[std::size_t(r)], out, "row " + std::to_string(r));
      }
    }
  }
}

TEST(WaveletSparse, RejectsBadInput) {
  RowCompressor compressor(100, 3);
  CulledRow out;
  CullOptions options;
  std::vector<float> two(6, 1.0f);
  EXPECT_THROW(compressor.compress_sparse(std::vector<std::uint32_t>{5, 5}, two, options, out), RuntimeError);
  EXPECT_THROW(compressor.compress_sparse(std::vector<std::uint32_t>{6, 5}, two, options, out), RuntimeError);
  EXPECT_THROW(compressor.compress_sparse(std::vector<std::uint32_t>{5, 100}, two, options, out), RuntimeError);
  EXPECT_THROW(compressor.compress_sparse(std::vector<std::uint32_t>{5}, two, options, out), RuntimeError);
  for (SparsePath path : {SparsePath::kSparse, SparsePath::kDense}) {
    std::vector<float> bad = {1.0f, std::nanf(""), 0.0f, 2.0f, 3.0f, 4.0f};
    EXPECT_THROW(compressor.compress_sparse(std::vector<std::uint32_t>{5, 6}, bad, options, out, path),
                 RuntimeError);
    bad[1] = INFINITY;
    EXPECT_THROW(compressor.compress_sparse(std::vector<std::uint32_t>{5, 6}, bad, options, out, path),
                 RuntimeError);
  }
  // After a throw the compressor still gives the right answer (the dense path's buffer was cleared).
  SparseRow row = make_sparse_row(100, 3, Pattern::kRuns, 5);
  CulledRow expected, actual;
  RowCompressor fresh(100, 3);
  fresh.compress_sparse(row.index, row.value, options, expected, SparsePath::kSparse);
  compressor.compress_sparse(row.index, row.value, options, actual, SparsePath::kDense);
  expect_same_row(expected, actual, "after a throw");
}
