// The matrix update E = D∘T + O formed sparsely over D's breakpoints equals the sample-domain reference.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "core/rng.h"
#include "relight/edit_update.h"
#include "transport/packed_rows.h"
#include "wavelet/haar.h"

using namespace icheat;

namespace {

// `count` distinct ascending indices below `limit`, biased to coarse levels as culled rows are, with RGB values.
void random_row(Rng& rng, std::size_t limit, std::size_t count, std::vector<std::uint32_t>& index,
                std::vector<float>& value) {
  std::set<std::uint32_t> picked;
  while (picked.size() < std::min(count, limit)) {
    double u = rng.next_double();
    picked.insert(std::uint32_t(std::min<double>(double(limit) - 1, std::floor(double(limit) * u * u * u))));
  }
  index.assign(picked.begin(), picked.end());
  value.resize(3 * index.size());
  for (auto& v : value) v = float(rng.next_double() * 2.0 - 1.0);
}

// Row r of `rows` rebuilt to m sample-domain values per channel (in double).
std::vector<double> dense(const TransportRows& rows, std::size_t r, std::size_t m) {
  std::size_t M = rows.haar_size;
  std::vector<double> out(3 * m);
  for (int c = 0; c < 3; ++c) {
    std::vector<double> coef(M, 0.0), samples(m), scratch(M);
    for (std::uint64_t k = rows.row_offset[r]; k < rows.row_offset[r + 1]; ++k)
      coef[rows.index[k]] = rows.value[3 * k + std::size_t(c)];
    haar_inverse_truncated(coef, samples, scratch);
    std::copy(samples.begin(), samples.end(), out.begin() + std::ptrdiff_t(std::size_t(c) * m));
  }
  return out;
}

struct Case {
  TransportRows t;
  EditData edit;
};

// Random transport rows over m columns (M the next power of two) and an edit of every other row: Haar rows
// (wavelet) or sample-domain rows on a random subset of columns.
Case make_case(std::size_t m, bool wavelet, std::uint64_t seed) {
  Rng rng(seed, 0);
  Case c;
  std::size_t M = haar_size(m), n = 40;
  c.t.gather_count = m;
  c.t.haar_size = M;
  for (std::size_t r = 0; r < n; ++r) {
    std::vector<std::uint32_t> idx;
    std::vector<float> val;
    random_row(rng, M, 1 + r * 7 % 200, idx, val);
    c.t.index.insert(c.t.index.end(), idx.begin(), idx.end());
    c.t.value.insert(c.t.value.end(), val.begin(), val.end());
    c.t.row_offset.push_back(c.t.index.size());
    c.t.row_error.insert(c.t.row_error.end(), 3, 0.0f);
    c.t.row_energy.insert(c.t.row_energy.end(), 3, 1.0f);
  }
  EditData& e = c.edit;
  e.wavelet = wavelet;
  e.view_count = n;
  e.gather_count = m;
  e.haar_size = M;
  for (std::uint32_t r = 0; r < n; r += 2) {
    e.rows.push_back(r);
    std::vector<std::uint32_t> idx;
    std::vector<float> val;
    std::size_t limit = wavelet ? M : m;
    random_row(rng, limit, r % 6 == 0 ? 0 : 1 + r % 30, idx, val);  // some rows have no D (offsets only)
    e.d.append_row(idx, val);
    if (!wavelet && r % 4 == 0) {
      e.o.append_row(idx, val);  // an .edit's O lies on D's entries
    } else {
      random_row(rng, limit, r % 5 == 0 ? 0 : 1 + r % 20, idx, val);
      if (!wavelet) e.o.append_row({}, {});
      else e.o.append_row(idx, val);
    }
  }
  return c;
}

}  // namespace

class EditUpdateSparse : public ::testing::TestWithParam<std::tuple<std::size_t, bool>> {};

TEST_P(EditUpdateSparse, EqualsTheSampleDomainUpdate) {
  auto [m, wavelet] = GetParam();
  Case c = make_case(m, wavelet, 7 + m);
  // Every nonzero coefficient: the two updates are the same function, up to double rounding (then float storage).
  EditUpdate sparse = compute_edit_update(c.t, c.edit, 0), reference = compute_edit_update_dense(c.t, c.edit, 0);
  ASSERT_EQ(sparse.view_rows, reference.view_rows);
  ASSERT_EQ(sparse.e.rows(), reference.e.rows());
  double worst = 0.0;
  for (std::size_t r = 0; r < sparse.e.rows(); ++r) {
    auto a = dense(sparse.e, r, m), b = dense(reference.e, r, m);
    double norm = 0.0, diff = 0.0;
    for (std::size_t k = 0; k < a.size(); ++k) norm += b[k] * b[k], diff += (a[k] - b[k]) * (a[k] - b[k]);
    EXPECT_LE(std::sqrt(diff), 1e-6 * std::sqrt(norm) + 1e-12) << "row " << r;
    worst = std::max(worst, norm);
    for (int ch = 0; ch < 3; ++ch)
      EXPECT_NEAR(sparse.e.row_energy[3 * r + std::size_t(ch)], reference.e.row_energy[3 * r + std::size_t(ch)],
                  1e-5 * (1.0 + reference.e.row_energy[3 * r + std::size_t(ch)]));
  }
  EXPECT_GT(worst, 0.0);  // the rows are not all zero

  // Culled to 24: the same row (the dense path may keep rounding noise where the sparse one has exact zeros, and
  // no ties among random values), and the same reported error.
  EditUpdate sparse_k = compute_edit_update(c.t, c.edit, 24), reference_k = compute_edit_update_dense(c.t, c.edit, 24);
  ASSERT_EQ(sparse_k.e.rows(), reference_k.e.rows());
  for (std::size_t r = 0; r < sparse_k.e.rows(); ++r) {
    EXPECT_LE(sparse_k.e.row_offset[r + 1] - sparse_k.e.row_offset[r], 24u);
    auto a = dense(sparse_k.e, r, m), b = dense(reference_k.e, r, m), full = dense(reference.e, r, m);
    double norm = 0.0, diff = 0.0;
    for (std::size_t k = 0; k < a.size(); ++k) norm += full[k] * full[k], diff += (a[k] - b[k]) * (a[k] - b[k]);
    EXPECT_LE(std::sqrt(diff), 1e-6 * std::sqrt(norm) + 1e-12) << "row " << r;
  }
  for (std::size_t k = 0; k < sparse_k.e.row_error.size(); ++k)
    EXPECT_NEAR(sparse_k.e.row_error[k], reference_k.e.row_error[k], 1e-5f);
}

// Powers of two and not (the padding: E lives on the m real columns only), Haar and sample-domain edits.
INSTANTIATE_TEST_SUITE_P(Sizes, EditUpdateSparse,
                         ::testing::Combine(::testing::Values(std::size_t(512), std::size_t(300), std::size_t(1)),
                                            ::testing::Bool()));

// relight's default keep: each E row keeps as many coefficients as its T and O rows hold together. A scale (D
// constant over the row) then gives E = D·T with every coefficient of T, where a fixed keep below T's count culls
// it; a D that varies is culled to that budget, in both updates alike.
TEST(EditUpdateKeep, TheDefaultKeepsAScaleWhole) {
  const std::size_t m = 512;
  Case c = make_case(m, true, 11);
  const double d = 0.9;  // S = 1.9 on every real column: coefficient 0 of a constant is d·√M
  const float c0 = float(d * std::sqrt(double(m)));
  EditData scale = c.edit;
  scale.d = {};
  scale.o = {};
  for (std::size_t r = 0; r < scale.rows.size(); ++r) {
    scale.d.append_row({0}, {c0, c0, c0});
    scale.o.append_row({}, {});
  }
  EditUpdate whole = compute_edit_update(c.t, scale, kEditKeepInputs), fixed = compute_edit_update(c.t, scale, 8);
  bool some_culled = false;
  for (std::size_t r = 0; r < scale.rows.size(); ++r) {
    std::size_t t_row = scale.rows[r], t_count = c.t.row_offset[t_row + 1] - c.t.row_offset[t_row];
    ASSERT_EQ(whole.e.row_offset[r + 1] - whole.e.row_offset[r], t_count) << "row " << r;
    for (std::size_t k = 0; k < t_count; ++k) {
      EXPECT_EQ(whole.e.index[whole.e.row_offset[r] + k], c.t.index[c.t.row_offset[t_row] + k]);
      for (std::size_t ch = 0; ch < 3; ++ch)
        EXPECT_NEAR(whole.e.value[3 * (whole.e.row_offset[r] + k) + ch],
                    d * c.t.value[3 * (c.t.row_offset[t_row] + k) + ch], 1e-6);
    }
    for (std::size_t ch = 0; ch < 3; ++ch) EXPECT_LE(whole.e.row_error[3 * r + ch], 1e-6f);
    some_culled = some_culled || (t_count > 8 && fixed.e.row_error[3 * r] > 0.0f);
  }
  EXPECT_TRUE(some_culled);  // the fixed keep does cull these rows

  // A varying D and O: at most T's + O's count per row, and the sparse update equals the dense reference.
  EditUpdate sparse = compute_edit_update(c.t, c.edit, kEditKeepInputs),
             reference = compute_edit_update_dense(c.t, c.edit, kEditKeepInputs);
  ASSERT_EQ(sparse.e.rows(), reference.e.rows());
  for (std::size_t r = 0; r < sparse.e.rows(); ++r) {
    std::size_t t_row = c.edit.rows[r];
    std::size_t budget = edit_row_keep(kEditKeepInputs, c.t.row_offset[t_row + 1] - c.t.row_offset[t_row],
                                       c.edit.o.offset[r + 1] - c.edit.o.offset[r]);
    EXPECT_LE(sparse.e.row_offset[r + 1] - sparse.e.row_offset[r], budget) << "row " << r;
    auto a = dense(sparse.e, r, m), b = dense(reference.e, r, m);
    double norm = 0.0, diff = 0.0;
    for (std::size_t k = 0; k < a.size(); ++k) norm += b[k] * b[k], diff += (a[k] - b[k]) * (a[k] - b[k]);
    EXPECT_LE(std::sqrt(diff), 1e-6 * std::sqrt(norm) + 1e-12) << "row " << r;
  }
  EXPECT_EQ(edit_row_keep(24, 100, 7), 24u);
  EXPECT_EQ(edit_row_keep(0, 100, 7), 0u);
}

// Equal energies at the cut: the kept ones are the lowest indices (DESIGN §5), as the dense reference keeps them.
TEST(EditUpdateCull, TiesAtTheCutGoToTheLowerIndices) {
  std::size_t m = 256, M = haar_size(m);
  Case c;
  c.t.gather_count = m;
  c.t.haar_size = M;
  // One row of 40 equal coefficients at scattered indices, and a D that is one constant (the scaling function):
  // every E coefficient has the same energy.
  for (std::uint32_t k = 3; k < 3 + 40 * 5; k += 5) {
    c.t.index.push_back(k);
    c.t.value.insert(c.t.value.end(), {0.5f, -0.25f, 0.125f});
  }
  c.t.row_offset.push_back(c.t.index.size());
  c.t.row_error.assign(3, 0.0f);
  c.t.row_energy.assign(3, 1.0f);
  c.edit.wavelet = true;
  c.edit.view_count = 1;
  c.edit.gather_count = m;
  c.edit.haar_size = M;
  c.edit.rows = {0};
  c.edit.d.append_row({0}, {float(std::sqrt(double(M))), float(std::sqrt(double(M))), float(std::sqrt(double(M)))});
  c.edit.o.append_row({}, {});
  // A cut that keeps few (the k-th largest found from the top) and one that drops few (found from the bottom).
  for (std::size_t keep : {std::size_t(7), std::size_t(37)}) {
    EditUpdate sparse = compute_edit_update(c.t, c.edit, keep), reference = compute_edit_update_dense(c.t, c.edit, keep);
    ASSERT_EQ(sparse.e.index.size(), keep);
    for (std::size_t q = 0; q < keep; ++q) EXPECT_EQ(sparse.e.index[q], c.t.index[q]) << q;
    EXPECT_EQ(sparse.e.index, reference.e.index);
    for (std::size_t k = 0; k < sparse.e.value.size(); ++k)
      EXPECT_NEAR(sparse.e.value[k], reference.e.value[k], 1e-6f * std::abs(reference.e.value[k]));
    // Kept `keep` of 40 equal ones: the error is √((40 − keep)/40) in every channel.
    for (int ch = 0; ch < 3; ++ch)
      EXPECT_NEAR(sparse.e.row_error[std::size_t(ch)], std::sqrt(double(40 - keep) / 40.0), 1e-6) << keep;
  }
}

// Every cut, from dropping one coefficient of a row to keeping one, keeps the uncut row's coefficients of largest
// energy (the k-th largest is found from whichever end of the row's energies is nearer), unchanged.
TEST(EditUpdateCull, EveryCutKeepsTheLargest) {
  Case c = make_case(512, true, 5);
  EditUpdate full = compute_edit_update(c.t, c.edit, 0);
  for (std::size_t keep = 1; keep <= 200; keep += 3) {
    EditUpdate cut = compute_edit_update(c.t, c.edit, keep);
    ASSERT_EQ(cut.e.rows(), full.e.rows());
    for (std::size_t r = 0; r < full.e.rows(); ++r) {
      std::vector<std::pair<double, std::uint32_t>> ranked;  // (−energy, index): largest first, ties to lower index
      for (std::uint64_t k = full.e.row_offset[r]; k < full.e.row_offset[r + 1]; ++k) {
        double energy = 0.0;
        for (int ch = 0; ch < 3; ++ch) energy += double(full.e.value[3 * k + std::size_t(ch)]) * full.e.value[3 * k + std::size_t(ch)];
        ranked.push_back({-energy, full.e.index[k]});
      }
      std::sort(ranked.begin(), ranked.end());
      std::vector<std::uint32_t> expected;
      for (std::size_t q = 0; q < std::min(keep, ranked.size()); ++q) expected.push_back(ranked[q].second);
      std::sort(expected.begin(), expected.end());
      std::vector<std::uint32_t> got(cut.e.index.begin() + std::ptrdiff_t(cut.e.row_offset[r]),
                                     cut.e.index.begin() + std::ptrdiff_t(cut.e.row_offset[r + 1]));
      ASSERT_EQ(got, expected) << "keep " << keep << " row " << r;
      for (std::size_t q = 0; q < got.size(); ++q) {
        auto at = std::lower_bound(full.e.index.begin() + std::ptrdiff_t(full.e.row_offset[r]),
                                   full.e.index.begin() + std::ptrdiff_t(full.e.row_offset[r + 1]), got[q]);
        std::size_t k = std::size_t(at - full.e.index.begin());
        for (int ch = 0; ch < 3; ++ch)
          EXPECT_EQ(cut.e.value[3 * (cut.e.row_offset[r] + q) + std::size_t(ch)], full.e.value[3 * k + std::size_t(ch)]);
      }
    }
  }
}

// Over packed rows the update decodes each edited row itself: the same E, to the bit, as over the decoded rows, for
// every cut and with more threads than rows per chunk.
TEST(EditUpdateCull, PackedRowsGiveTheDecodedRowsUpdate) {
  Case c = make_case(512, true, 91);
  PackedRows packed = pack_rows(c.t);
  TransportRows decoded = unpack_rows(packed);
  for (std::size_t keep : {std::size_t(0), std::size_t(1), std::size_t(24), std::size_t(100000)}) {
    EditUpdate a = compute_edit_update(packed, c.edit, keep), b = compute_edit_update(decoded, c.edit, keep);
    EXPECT_EQ(a.e.row_offset, b.e.row_offset) << keep;
    EXPECT_EQ(a.e.index, b.e.index) << keep;
    EXPECT_EQ(a.e.value, b.e.value) << keep;
    EXPECT_EQ(a.e.row_error, b.e.row_error) << keep;
    EXPECT_EQ(a.e.row_energy, b.e.row_energy) << keep;
    for (std::size_t r = 0; r < a.e.rows(); ++r)
      EXPECT_LE(a.e.row_offset[r + 1] - a.e.row_offset[r], keep ? keep : c.t.haar_size) << keep;
  }
}

// A packed row decodes to the same floats in hardware as by Imath's table, at every rank and for every row length
// (the vector decoding leaves the last coefficients to the scalar loop).
TEST(EditUpdateCull, PackedRowsDecodeAlikeEveryWay) {
  Rng rng(3, 0);
  TransportRows t;
  t.gather_count = 512;
  t.haar_size = 512;
  std::size_t row = 0;
  for (int rank = 1; rank <= 3; ++rank)
    for (std::size_t count = 0; count < 12; ++count, ++row) {
      for (std::size_t k = 0; k < count; ++k) {
        t.index.push_back(std::uint32_t(k * 37 % 512));
        // rank 1: one colour; 2: two; 3: independent channels
        double a = rng.next_double() * 2 - 1, b = rank >= 2 ? rng.next_double() * 2 - 1 : 0.0, c = rank >= 3 ? rng.next_double() : 0.0;
        t.value.insert(t.value.end(), {float(a), float(0.5 * a + b), float(0.25 * a - b + c)});
      }
      std::sort(t.index.end() - std::ptrdiff_t(count), t.index.end());
      t.row_offset.push_back(t.index.size());
      t.row_error.insert(t.row_error.end(), 3, 0.0f);
      t.row_energy.insert(t.row_energy.end(), 3, 1.0f);
    }
  PackedRows packed = pack_rows(t);
  std::set<int> ranks;
  for (std::size_t r = 0; r < packed.rows(); ++r) {
    std::size_t count = packed.row_offset[r + 1] - packed.row_offset[r];
    ranks.insert(packed.rank[r]);
    std::vector<std::uint32_t> ia(count), ib(count);
    std::vector<float> va(3 * count), vb(3 * count);
    decode_packed_row(packed, r, ia.data(), va.data());
    decode_packed_row_portable(packed, r, ib.data(), vb.data());
    EXPECT_EQ(ia, ib) << r;
    EXPECT_EQ(va, vb) << r;  // bit for bit (operator== on floats: no NaN here)
  }
  EXPECT_EQ(ranks.size(), 3u);  // every rank was decoded
}

