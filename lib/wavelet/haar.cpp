// Orthonormal Haar transforms and row culling (see haar.h; DESIGN §5 and §9).
#include "wavelet/haar.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "core/error.h"

namespace icheat {
namespace {

constexpr double kInvSqrt2 = 0.70710678118654752440084436210484903928;

// Keys of max-error mode are in (0, 3]; one bucket per binade (the biased IEEE exponent) covers every double.
constexpr std::size_t kBuckets = 2048;

void require(bool condition, const char* fact) {
  if (!condition) throw RuntimeError("", std::string("haar: ") + fact);
}

bool is_power_of_two(std::size_t n) { return n != 0 && (n & (n - 1)) == 0; }

// One analysis level: 2·half inputs to half averages and half details. The buffers never overlap, so the loop
// vectorizes.
void analyze_level(const double* __restrict in, std::size_t half, double* __restrict average,
                   double* __restrict detail) {
  for (std::size_t i = 0; i < half; ++i) {
    double a = in[2 * i], b = in[2 * i + 1];
    average[i] = (a + b) * kInvSqrt2;
    detail[i] = (a - b) * kInvSqrt2;
  }
}

// The levels after the first: n averages in `a` down to one. Details go straight to their final places in `out`
// (out[n/2..n), ..., out[1]), averages ping-pong between `a` and `b` (b holds >= n/2).
void analyze_rest(double* a, double* b, std::size_t n, double* out) {
  while (n > 1) {
    std::size_t half = n / 2;
    analyze_level(a, half, b, out + half);
    std::swap(a, b);
    n = half;
  }
  out[0] = a[0];
}

// One synthesis level: half averages and half details to 2·half outputs.
void synthesize_level(const double* __restrict average, const double* __restrict detail, std::size_t half,
                      double* __restrict out) {
  for (std::size_t i = 0; i < half; ++i) {
    double a = average[i], d = detail[i];
    out[2 * i] = (a + d) * kInvSqrt2;
    out[2 * i + 1] = (a - d) * kInvSqrt2;
  }
}

// The levels before the last: from coefficients[0] up to the M/2 averages the last level needs, ping-ponging
// between `a` and `b` (M/2 each). Returns the buffer holding them; `end_in_a` forces it to be `a`.
double* synthesize_to_last(const double* coefficients, std::size_t size, double* a, double* b, bool end_in_a) {
  int levels = std::countr_zero(size) - 1;  // synthesis steps from 1 average to size/2
  double* cur = (levels % 2 == 0) == end_in_a ? a : b;
  double* other = cur == a ? b : a;
  cur[0] = coefficients[0];
  for (std::size_t n = 1; n < size / 2; n *= 2) {
    synthesize_level(cur, coefficients + n, n, other);
    std::swap(cur, other);
  }
  return cur;
}

// Deterministic sum of squares: eight lanes in index order, combined pairwise. (Eight independent chains also make
// it several times faster than one strict left-to-right sum, which the compiler may not reorder.)
double sum_squares(const double* x, std::size_t n) {
  double lane[8] = {};
  std::size_t k = 0;
  for (; k + 8 <= n; k += 8)
    for (int j = 0; j < 8; ++j) lane[j] += x[k + j] * x[k + j];
  for (int j = 0; k < n; ++k, ++j) lane[j] += x[k] * x[k];
  return ((lane[0] + lane[1]) + (lane[2] + lane[3])) + ((lane[4] + lane[5]) + (lane[6] + lane[7]));
}

// The same over the coefficients whose mask is 0.
double sum_squares_unmasked(const double* x, const std::uint8_t* mask, std::size_t n) {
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

double relative(double dropped, double total) { return total > 0 ? std::sqrt(dropped) / std::sqrt(total) : 0.0; }

// The one ranking of coefficients: larger key first, ties to the lower index (so results never depend on the
// selection algorithm).
bool ranks_above(double key_a, std::uint32_t a, double key_b, std::uint32_t b) {
  return key_a > key_b || (key_a == key_b && a < b);
}

std::size_t bucket_of(double key) { return static_cast<std::size_t>(std::bit_cast<std::uint64_t>(key) >> 52); }

std::vector<double>& thread_scratch(std::size_t n) {
  thread_local std::vector<double> buffer;
  if (buffer.size() < n) buffer.resize(n);
  return buffer;
}

}  // namespace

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
  double* average = synthesize_to_last(v.data(), size, scratch.data(), scratch.data() + half, true);
  std::memcpy(scratch.data() + half, v.data() + half, half * sizeof(double));
  synthesize_level(average, scratch.data() + half, half, v.data());
}

void haar_forward(std::span<double> v) { haar_forward(v, thread_scratch(v.size())); }
void haar_inverse(std::span<double> v) { haar_inverse(v, thread_scratch(v.size())); }

void haar_forward_padded(std::span<const double> samples, std::span<double> coefficients, std::span<double> scratch) {
  std::size_t m = samples.size(), size = coefficients.size();
  require(size == haar_size(m), "haar_forward_padded: coefficients.size() must be haar_size(samples.size())");
  require(scratch.size() >= size, "haar_forward_padded: scratch is shorter than the padded row");
  if (size == 1) {
    coefficients[0] = m ? samples[0] : 0.0;
    return;
  }
  std::size_t half = size / 2, pairs = m / 2;
  double* average = scratch.data();
  double* detail = coefficients.data() + half;
  analyze_level(samples.data(), pairs, average, detail);
  std::size_t i = pairs;
  if (m % 2) {  // the last sample pairs with a zero column
    average[i] = detail[i] = samples[m - 1] * kInvSqrt2;
    ++i;
  }
  std::fill(average + i, average + half, 0.0);
  std::fill(detail + i, detail + half, 0.0);
  analyze_rest(average, scratch.data() + half, half, coefficients.data());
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
  const double* average = synthesize_to_last(coefficients.data(), size, scratch.data(), scratch.data() + half, true);
  const double* detail = coefficients.data() + half;
  std::size_t pairs = m / 2;
  synthesize_level(average, detail, pairs, samples.data());
  if (m % 2) samples[m - 1] = (average[pairs] + detail[pairs]) * kInvSqrt2;
}

RowCompressor::RowCompressor(std::size_t m, int channels) : m_(m), size_(haar_size(m)), channels_(channels) {
  require(channels >= 1 && channels <= 3, "RowCompressor: channels must be 1, 2 or 3");
  require(size_ <= (std::size_t{1} << 32), "RowCompressor: rows beyond 2^32 columns do not fit 32-bit indices");
  coefficients_.resize(static_cast<std::size_t>(channels) * size_);
  scratch_.resize(size_);
  kept_mask_.assign(size_, 0);
  bucket_count_.assign(kBuckets, 0);
  bucket_energy_.assign(kBuckets * 3, 0.0);
  below_.resize(kBuckets + 1);
}

void RowCompressor::compress(const double* const* rows, const CullOptions& options, CulledRow& out) {
  require(!std::isnan(options.max_error), "compress: max_error is NaN");
  for (int c = 0; c < channels_; ++c)
    haar_forward_padded({rows[c], m_}, {coefficients(c), size_}, scratch_);
  std::array<double, 3> total{};
  for (int c = 0; c < channels_; ++c) {
    total[c] = sum_squares(coefficients(c), size_);
    if (!std::isfinite(total[c]))
      throw RuntimeError("", "compress: channel " + std::to_string(c) +
                                 " has non-finite energy (NaN or Inf values, or magnitudes beyond ~1e150)");
  }

  kept_.clear();
  if (options.max_error >= 0) {
    select_max_error(options.max_error, total);
  } else if (options.keep == 0 || options.keep >= size_) {
    select_all_nonzero();
  } else if (options.selection == Selection::kNthElement) {
    select_top_nth_element(options.keep);
  } else {
    switch (channels_) {
      case 1: select_top_heap<1>(options.keep); break;
      case 2: select_top_heap<2>(options.keep); break;
      default: select_top_heap<3>(options.keep); break;
    }
  }
  std::sort(kept_.begin(), kept_.end());
  emit(total, out);

  // The selection decided on its own partial sums; the report sums in another order. Should rounding put a channel
  // a hair over the bound, keep the next coefficient in rank order, so the reported error always meets it.
  if (options.max_error < 0) return;
  for (;;) {
    bool met = true;
    for (int c = 0; c < channels_; ++c) met = met && out.relative_error[c] <= options.max_error;
    if (met) return;
    Entry best{0.0, 0};
    for (std::uint32_t k = 0; k < size_; ++k) {
      if (std::binary_search(kept_.begin(), kept_.end(), k)) continue;
      double key = 0;
      for (int c = 0; c < channels_; ++c)
        if (total[c] > 0) key += coefficients(c)[k] * coefficients(c)[k] / total[c];
      if (key > best.key) best = {key, k};
    }
    if (best.key == 0) return;  // nothing left to add
    kept_.insert(std::upper_bound(kept_.begin(), kept_.end(), best.index), best.index);
    emit(total, out);
  }
}

void RowCompressor::select_all_nonzero() {
  for (std::uint32_t k = 0; k < size_; ++k) {
    bool nonzero = false;
    for (int c = 0; c < channels_; ++c) nonzero = nonzero || coefficients(c)[k] * coefficients(c)[k] > 0;
    if (nonzero) kept_.push_back(k);
  }
}

template <int C>
void RowCompressor::select_top_heap(std::size_t keep) {
  auto above = [](const Entry& a, const Entry& b) { return ranks_above(a.key, a.index, b.key, b.index); };
  const double* c0 = coefficients(0);
  const double* c1 = coefficients(C > 1 ? 1 : 0);
  const double* c2 = coefficients(C > 2 ? 2 : 0);
  auto energy = [&](std::size_t k) {
    double e = c0[k] * c0[k];
    if constexpr (C > 1) e += c1[k] * c1[k];
    if constexpr (C > 2) e += c2[k] * c2[k];
    return e;
  };
  entries_.clear();
  // A candidate must beat the lowest-ranked kept entry; scanning in index order, a tie never does. Below `keep`
  // entries the bar is 0, which also keeps zeros out.
  double bar = 0;
  auto offer = [&](double e, std::uint32_t k) {
    if (entries_.size() < keep) {
      entries_.push_back({e, k});
      std::push_heap(entries_.begin(), entries_.end(), above);
    } else {
      std::pop_heap(entries_.begin(), entries_.end(), above);
      entries_.back() = {e, k};
      std::push_heap(entries_.begin(), entries_.end(), above);
    }
    if (entries_.size() == keep) bar = entries_.front().key;
  };
  // Blocks of 16: energies and the "does any beat the bar" test vectorize, and after the first few thousand
  // columns almost every block is skipped whole (~keep·ln(M/keep) entries ever enter).
  constexpr std::size_t kBlock = 16;
  std::size_t k0 = 0;
  for (; k0 + kBlock <= size_; k0 += kBlock) {
    double e[kBlock];
    for (std::size_t j = 0; j < kBlock; ++j) e[j] = energy(k0 + j);
    bool any = false;
    for (std::size_t j = 0; j < kBlock; ++j) any |= e[j] > bar;
    if (!any) continue;
    for (std::size_t j = 0; j < kBlock; ++j)
      if (e[j] > bar) offer(e[j], static_cast<std::uint32_t>(k0 + j));
  }
  for (; k0 < size_; ++k0) {
    double e = energy(k0);
    if (e > bar) offer(e, static_cast<std::uint32_t>(k0));
  }
  for (const Entry& entry : entries_) kept_.push_back(entry.index);
}

void RowCompressor::select_top_nth_element(std::size_t keep) {
  entries_.clear();
  for (std::uint32_t k = 0; k < size_; ++k) {
    double e = 0;
    for (int c = 0; c < channels_; ++c) e += coefficients(c)[k] * coefficients(c)[k];
    if (e > 0) entries_.push_back({e, k});
  }
  if (entries_.size() > keep) {
    std::nth_element(entries_.begin(), entries_.begin() + static_cast<std::ptrdiff_t>(keep), entries_.end(),
                     [](const Entry& a, const Entry& b) { return ranks_above(a.key, a.index, b.key, b.index); });
    entries_.resize(keep);
  }
  for (const Entry& entry : entries_) kept_.push_back(entry.index);
}

// Coefficients rank by their energy relative to each channel's total, sum_c coef_c² / total_c: the bound is relative
// per channel, so a dim channel is not starved by a bright one. Keeping a prefix of that order, the dropped energy of
// every channel only falls, so the shortest feasible prefix is found by walking binades of the key from the top
// (whole binades are summed in one O(M) pass) and sorting only the binade where the bound is crossed.
void RowCompressor::select_max_error(double max_error, const std::array<double, 3>& total) {
  auto feasible = [&](const double* dropped) {
    for (int c = 0; c < channels_; ++c)
      if (relative(dropped[c], total[c]) > max_error) return false;
    return true;
  };
  auto energy = [&](int c, std::size_t k) { return coefficients(c)[k] * coefficients(c)[k]; };
  double* key = scratch_.data();  // the transform is done with the scratch
  std::size_t low = kBuckets, high = 0;
  for (std::size_t k = 0; k < size_; ++k) {
    double sum = 0;
    for (int c = 0; c < channels_; ++c)
      if (total[c] > 0) sum += energy(c, k) / total[c];
    key[k] = sum;
    if (sum <= 0) continue;
    std::size_t b = bucket_of(sum);
    low = std::min(low, b);
    high = std::max(high, b);
    ++bucket_count_[b];
    for (int c = 0; c < channels_; ++c) bucket_energy_[b * 3 + c] += energy(c, k);
  }
  if (low > high) return;  // all zero

  // below[b − low] = the energy of the binades under b: what is dropped when binades >= b are kept whole.
  std::vector<std::array<double, 3>>& below = below_;
  below[0] = {};
  for (std::size_t b = low; b <= high; ++b)
    for (int c = 0; c < channels_; ++c) below[b - low + 1][c] = below[b - low][c] + bucket_energy_[b * 3 + c];
  auto clear_buckets = [&] {
    std::fill(bucket_count_.begin() + low, bucket_count_.begin() + high + 1, 0u);
    std::fill(bucket_energy_.begin() + low * 3, bucket_energy_.begin() + (high + 1) * 3, 0.0);
  };
  if (feasible(below[high - low + 1].data())) {  // dropping everything meets the bound
    clear_buckets();
    return;
  }
  std::size_t cross = high;  // the highest binade whose keeping whole, with all above it, meets the bound
  while (!feasible(below[cross - low].data())) --cross;
  std::array<double, 3> dropped = below[cross - low];
  clear_buckets();

  entries_.clear();
  for (std::uint32_t k = 0; k < size_; ++k) {
    if (key[k] <= 0) continue;
    std::size_t b = bucket_of(key[k]);
    if (b > cross) kept_.push_back(k);
    else if (b == cross) entries_.push_back({key[k], k});
  }
  std::sort(entries_.begin(), entries_.end(),
            [](const Entry& a, const Entry& b) { return ranks_above(a.key, a.index, b.key, b.index); });
  // Drop the crossing binade's entries from its lowest-ranked up while the bound still holds.
  std::size_t keep = entries_.size();
  while (keep > 0) {
    std::array<double, 3> more = dropped;
    for (int c = 0; c < channels_; ++c) more[c] += energy(c, entries_[keep - 1].index);
    if (!feasible(more.data())) break;
    dropped = more;
    --keep;
  }
  for (std::size_t i = 0; i < keep; ++i) kept_.push_back(entries_[i].index);
  if (channels_ > 1) prune(max_error, total, dropped);
}

// With several channels the shortest prefix may hold coefficients some other channel's budget could absorb: try
// dropping each kept one, lowest rank first. Room only shrinks as coefficients go, so whatever does not fit now
// never will: one pass leaves a set from which no single coefficient can be dropped.
void RowCompressor::prune(double max_error, const std::array<double, 3>& total, std::array<double, 3>& dropped) {
  auto energy = [&](int c, std::size_t k) { return coefficients(c)[k] * coefficients(c)[k]; };
  // Room per channel, slightly generous: an exact test follows for every candidate it lets through.
  std::array<double, 3> room{};
  for (int c = 0; c < channels_; ++c)
    room[c] = total[c] > 0 ? max_error * max_error * total[c] * (1 + 1e-9) - dropped[c]
                           : std::numeric_limits<double>::infinity();
  entries_.clear();
  for (std::uint32_t k : kept_) {
    bool fits = true;
    double key = 0;
    for (int c = 0; c < channels_; ++c) {
      fits = fits && energy(c, k) <= room[c];
      if (total[c] > 0) key += energy(c, k) / total[c];
    }
    if (fits) entries_.push_back({key, k});
  }
  if (entries_.empty()) return;
  std::sort(entries_.begin(), entries_.end(),
            [](const Entry& a, const Entry& b) { return ranks_above(b.key, b.index, a.key, a.index); });
  std::vector<std::uint32_t>& removed = removed_;
  removed.clear();
  for (const Entry& entry : entries_) {
    std::array<double, 3> more = dropped;
    bool ok = true;
    for (int c = 0; c < channels_; ++c) {
      more[c] += energy(c, entry.index);
      ok = ok && relative(more[c], total[c]) <= max_error;
    }
    if (!ok) continue;
    dropped = more;
    removed.push_back(entry.index);
  }
  if (removed.empty()) return;
  std::sort(removed.begin(), removed.end());
  std::sort(kept_.begin(), kept_.end());
  std::size_t write = 0, r = 0;
  for (std::uint32_t k : kept_) {
    while (r < removed.size() && removed[r] < k) ++r;
    if (r < removed.size() && removed[r] == k) continue;
    kept_[write++] = k;
  }
  kept_.resize(write);
}

// Writes the kept coefficients (kept_ ascending) and the per-channel report.
void RowCompressor::emit(const std::array<double, 3>& total, CulledRow& out) {
  std::size_t n = kept_.size();
  out.index.assign(kept_.begin(), kept_.end());
  out.value.resize(n * static_cast<std::size_t>(channels_));
  out.total_energy = out.kept_energy = out.relative_error = out.stored_error = {};
  std::array<double, 3> rounding{};
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t k = kept_[i];
    kept_mask_[k] = 1;
    for (int c = 0; c < channels_; ++c) {
      double x = coefficients(c)[k];
      float stored = static_cast<float>(x);
      out.value[i * channels_ + c] = stored;
      out.kept_energy[c] += x * x;
      double r = x - static_cast<double>(stored);
      rounding[c] += r * r;
    }
  }
  for (int c = 0; c < channels_; ++c) {
    double dropped = sum_squares_unmasked(coefficients(c), kept_mask_.data(), size_);
    out.total_energy[c] = total[c];
    out.relative_error[c] = relative(dropped, total[c]);
    out.stored_error[c] = relative(dropped + rounding[c], total[c]);
  }
  for (std::uint32_t k : kept_) kept_mask_[k] = 0;
}

double sparse_dot(const CulledRow& row, int channels, int c, std::span<const double> dense_coefficients) {
  require(channels >= 1 && channels <= 3 && c >= 0 && c < channels, "sparse_dot: bad channel");
  require(row.value.size() == row.index.size() * static_cast<std::size_t>(channels),
          "sparse_dot: value count does not match index count × channels");
  double sum = 0;
  for (std::size_t i = 0; i < row.index.size(); ++i) {
    std::uint32_t k = row.index[i];
    require(k < dense_coefficients.size(), "sparse_dot: coefficient index beyond the dense vector");
    sum += static_cast<double>(row.value[i * channels + c]) * dense_coefficients[k];
  }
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
