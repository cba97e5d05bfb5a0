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

// Two analysis levels in one pass: 4·quads inputs to 2·quads fine details, quads coarse details and quads averages.
// The same operations on the same values as two analyze_level calls (so bit-identical), without writing and
// re-reading the intermediate averages: ~15% faster.
void analyze_two_levels(const double* __restrict in, std::size_t quads, double* __restrict average,
                        double* __restrict fine, double* __restrict coarse) {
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
// between `a` and `b` (M/2 each) so that they end in `a` (the in-place inverse needs `b` free for the last level).
double* synthesize_to_last(const double* coefficients, std::size_t size, double* a, double* b) {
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
constexpr std::size_t kTile = 2048;

// Columns [begin, begin + tile) of a zero-padded row of `size` columns (m real samples) through log2(tile) levels:
// the details go to their final places in out, the tile's average is returned. scratch holds >= tile doubles.
double forward_tile(const double* samples, std::size_t m, std::size_t size, std::size_t begin, std::size_t tile,
                    double* out, double* scratch) {
  std::size_t valid = m > begin ? std::min(m - begin, tile) : 0;
  std::size_t half = tile / 2;
  double* detail = out + size / 2 + begin / 2;
  if (valid == 0) {  // all padding
    for (std::size_t offset = size / 2, position = begin / 2, n = half; n >= 1; offset /= 2, position /= 2, n /= 2)
      std::fill(out + offset + position, out + offset + position + n, 0.0);
    return 0.0;
  }
  if (tile == 1) return samples[begin];
  double* a = scratch;
  double* b = scratch + half;
  std::size_t n, offset, position;  // n averages in a, whose n/2 details go to out + offset + position
  if (valid == tile && tile >= 4) {
    analyze_two_levels(samples + begin, tile / 4, a, detail, out + size / 4 + begin / 4);
    n = tile / 4;
    offset = size / 8;
    position = begin / 8;
  } else {
    std::size_t pairs = valid / 2, i = pairs;
    analyze_level(samples + begin, pairs, a, detail);
    if (valid % 2) {  // the last sample pairs with a zero column
      a[i] = detail[i] = samples[begin + valid - 1] * kInvSqrt2;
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

// The per-tile energy pass in two-double GCC/Clang vector extensions (SSE2, which is all the build may assume, or
// NEON): the auto-vectorizer leaves max reductions scalar under IEEE semantics.
using Double2 = double __attribute__((vector_size(16)));
constexpr std::size_t kBlock = 16;

Double2 load2(const double* p) {
  Double2 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

// Coefficients [begin, begin + n) of C channels, whole blocks: adds their squares to the lanes and records each
// block's largest energy sum_c coef_c², formed exactly as offer() forms it (so a block whose maximum falls short of
// the bar holds nothing that could enter).
template <int C>
void block_energies(const double* const (&c)[3], std::size_t begin, std::size_t n, Double2 (&lanes)[3][4],
                    double* block_max) {
  Double2 l[3][4];  // in registers: the compiler cannot tell the stores to block_max do not alias `lanes`
  std::memcpy(l, lanes, sizeof l);
  for (std::size_t k = begin; k < begin + n; k += kBlock) {
    Double2 most[2] = {};  // two chains: max has a latency of several cycles
    for (std::size_t j = 0; j < kBlock; j += 2) {
      Double2 x = load2(c[0] + k + j), e = x * x;
      l[0][j / 2 % 4] += e;
      if constexpr (C > 1) {
        Double2 y = load2(c[1] + k + j), y2 = y * y;
        l[1][j / 2 % 4] += y2;
        e = e + y2;
      }
      if constexpr (C > 2) {
        Double2 z = load2(c[2] + k + j), z2 = z * z;
        l[2][j / 2 % 4] += z2;
        e = e + z2;
      }
      most[j / 2 % 2] = e > most[j / 2 % 2] ? e : most[j / 2 % 2];
    }
    Double2 both = most[0] > most[1] ? most[0] : most[1];
    block_max[k / kBlock] = std::max(both[0], both[1]);
  }
  std::memcpy(lanes, l, sizeof l);
}

// Deterministic sum of the squares of the coefficients whose mask is 0: eight lanes in index order, combined
// pairwise (eight independent chains also vectorize, which one strict left-to-right sum may not).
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
  return (key_a > key_b) | ((key_a == key_b) & (a < b));  // branch-free: the outcome is unpredictable in partitions
}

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

RowCompressor::RowCompressor(std::size_t m, int channels) : m_(m), size_(haar_size(m)), channels_(channels) {
  require(channels >= 1 && channels <= 3, "RowCompressor: channels must be 1, 2 or 3");
  require(size_ <= (std::size_t{1} << 32), "RowCompressor: rows beyond 2^32 columns do not fit 32-bit indices");
  coefficients_.resize(static_cast<std::size_t>(channels) * size_);
  std::size_t tile = std::min(size_, kTile), tiles = size_ / tile;
  scratch_.resize(std::max(size_, tile + 4 * tiles));  // see transform()
  block_max_.resize(size_ / kBlock);
  kept_mask_.assign(size_, 0);
}

void RowCompressor::compress(const double* const* rows, const CullOptions& options, CulledRow& out) {
  require(!std::isnan(options.max_error), "compress: max_error is NaN");
  bool streaming =
      options.max_error < 0 && options.method == CullMethod::kStreaming && options.keep > 0 && options.keep < size_;
  std::size_t stream_keep = streaming ? options.keep : 0;
  kept_.clear();
  entries_.clear();
  std::array<double, 3> total{};
  switch (channels_) {
    case 1: total = transform<1>(rows, stream_keep); break;
    case 2: total = transform<2>(rows, stream_keep); break;
    default: total = transform<3>(rows, stream_keep); break;
  }
  for (int c = 0; c < channels_; ++c)
    if (!std::isfinite(total[c]))
      throw RuntimeError("", "compress: channel " + std::to_string(c) +
                                 " has non-finite energy (NaN or Inf values, or magnitudes beyond ~1e150)");

  if (options.max_error >= 0) {
    // The report takes the selection's own sums of the dropped energy, so it meets the bound the selection checked.
    std::array<double, 3> dropped{};
    switch (channels_) {
      case 1: dropped = select_max_error<1>(options.max_error, total); break;
      case 2: dropped = select_max_error<2>(options.max_error, total); break;
      default: dropped = select_max_error<3>(options.max_error, total); break;
    }
    sort_kept();
    emit(total, &dropped, out);
    return;
  }
  if (streaming) {
    for (const Entry& entry : entries_) kept_.push_back(entry.index);
  } else if (options.keep == 0 || options.keep >= size_) {
    select_all_nonzero();
  } else {
    select_top_nth_element(options.keep);
  }
  sort_kept();
  emit(total, nullptr, out);
}

// The forward transform of every channel, tile by tile (see forward_tile), returning each channel's energy. While a
// tile is in L1, its details' energies are summed and the largest energy of each block of kBlock coefficients is
// noted, so the streaming top-K (stream_keep > 0) afterwards reads back only the few blocks that can hold a candidate.
template <int C>
std::array<double, 3> RowCompressor::transform(const double* const* rows, std::size_t stream_keep) {
  std::size_t tile = std::min(size_, kTile), tiles = size_ / tile;
  double* level = scratch_.data();     // tile
  double* average = level + tile;      // 3 × tiles: each channel's tile averages
  double* rest = average + 3 * tiles;  // tiles / 2: analyze_rest's second buffer
  const double* c[3] = {coefficients(0), coefficients(C > 1 ? 1 : 0), coefficients(C > 2 ? 2 : 0)};
  Double2 lanes[3][4] = {};  // energy sums: fixed lanes in a fixed order, so they are deterministic
  double tail[3] = {};
  auto add_tail = [&](std::size_t begin, std::size_t n) {
    for (int ch = 0; ch < C; ++ch)
      for (std::size_t k = begin; k < begin + n; ++k) tail[ch] += c[ch][k] * c[ch][k];
  };
  for (std::size_t t = 0; t < tiles; ++t) {
    std::size_t begin = t * tile;
    for (int ch = 0; ch < C; ++ch)
      average[ch * tiles + t] = forward_tile(rows[ch], m_, size_, begin, tile, coefficients(ch), level);
    // Level j of the tile is [size/2^j + begin/2^j, + tile/2^j): whole blocks while tile/2^j >= kBlock.
    for (std::size_t n = tile / 2, offset = size_ / 2, position = begin / 2; n >= 1;
         n /= 2, offset /= 2, position /= 2) {
      if (n >= kBlock) {
        block_energies<C>(c, offset + position, n, lanes, block_max_.data());
      } else {
        add_tail(offset + position, n);
      }
    }
  }
  for (int ch = 0; ch < C; ++ch) analyze_rest(average + ch * tiles, rest, tiles, coefficients(ch));
  add_tail(0, tiles);

  if (stream_keep > 0) {
    // Index order is coarse to fine: the large coarse details come first, the bar rises at once, and few of the many
    // fine ones ever get in. Below `coarse` the levels have fewer than kBlock details per tile (no block maxima).
    Entry bar{0.0, 0};  // a coefficient must rank above it to enter; {0, 0} admits every nonzero one
    std::size_t coarse = std::min(size_, kBlock * tiles);
    for (std::size_t k = 0; k < coarse; ++k) offer<C>(k, stream_keep, bar);
    for (std::size_t b = coarse / kBlock; b < size_ / kBlock; ++b) {
      if (block_max_[b] < bar.key || block_max_[b] == 0) continue;  // nothing in the block can enter
      for (std::size_t k = b * kBlock; k < (b + 1) * kBlock; ++k) offer<C>(k, stream_keep, bar);
    }
    if (entries_.size() > stream_keep) cut_offers(stream_keep);
  }

  std::array<double, 3> total{};
  for (int ch = 0; ch < C; ++ch) {
    Double2 sum = (lanes[ch][0] + lanes[ch][1]) + (lanes[ch][2] + lanes[ch][3]);
    total[ch] = (sum[0] + sum[1]) + tail[ch];
  }
  return total;
}

// Offers coefficient k to the `keep` best (entries_). Candidates that rank above `bar` are appended; when the buffer
// holds 2·keep, nth_element cuts it back to the keep best and the bar rises to the lowest of them. Each candidate
// costs one comparison and an append, where a bounded heap paid a sift of log2(keep) unpredictable branches (12% of
// precompute-transport's time on room). Coefficients come coarse to fine, not in rank order; ranks_above is a strict
// total order (ties by index), so the set kept is exactly the top `keep` whatever the cuts. finish_offers() makes
// the last cut.
template <int C>
void RowCompressor::offer(std::size_t k, std::size_t keep, Entry& bar) {
  double e = coefficients(0)[k] * coefficients(0)[k];
  if constexpr (C > 1) e += coefficients(1)[k] * coefficients(1)[k];
  if constexpr (C > 2) e += coefficients(2)[k] * coefficients(2)[k];
  auto index = static_cast<std::uint32_t>(k);
  if (!(e > 0) || !ranks_above(e, index, bar.key, bar.index)) return;  // zeros never enter
  entries_.push_back({e, index});
  if (entries_.size() >= 2 * keep) bar = cut_offers(keep);
}

RowCompressor::Entry RowCompressor::cut_offers(std::size_t keep) {
  auto nth = entries_.begin() + static_cast<std::ptrdiff_t>(keep - 1);
  std::nth_element(entries_.begin(), nth, entries_.end(),
                   [](const Entry& a, const Entry& b) { return ranks_above(a.key, a.index, b.key, b.index); });
  entries_.resize(keep);
  return entries_.back();
}

void RowCompressor::select_all_nonzero() {
  for (std::uint32_t k = 0; k < size_; ++k) {
    bool nonzero = false;
    for (int c = 0; c < channels_; ++c) nonzero = nonzero || coefficients(c)[k] * coefficients(c)[k] > 0;
    if (nonzero) kept_.push_back(k);
  }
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

// Max-error mode ranks coefficients by their energy relative to each channel's total, sum_c coef_c² · weight_c with
// weight_c = 1 / total_c: the bound is relative per channel, so a dim channel is not starved by a bright one. (The
// weight is capped so a subnormal total cannot make 0 · Inf.)
std::array<double, 3> RowCompressor::weights(const std::array<double, 3>& total) const {
  std::array<double, 3> weight{};
  for (int c = 0; c < channels_; ++c)
    weight[c] = total[c] > 0 ? std::min(1 / total[c], std::numeric_limits<double>::max()) : 0.0;
  return weight;
}

// Keeping a prefix of that order, every channel's dropped energy only falls as the prefix grows, so the shortest
// feasible prefix is found by a quickselect that carries the energy of what it has dropped. Coefficients whose key is
// below max_error² / (2M) are dropped up front: all of them together hold less than max_error² of every channel.
template <int C>
std::array<double, 3> RowCompressor::select_max_error(double max_error, const std::array<double, 3>& total) {
  auto feasible = [&](const std::array<double, 3>& dropped) {
    for (int c = 0; c < C; ++c)
      if (relative(dropped[c], total[c]) > max_error) return false;
    return true;
  };
  auto energy = [&](int c, std::size_t k) { return coefficients(c)[k] * coefficients(c)[k]; };
  auto above = [](const Entry& a, const Entry& b) { return ranks_above(a.key, a.index, b.key, b.index); };
  if (max_error >= 1) return total;  // dropping everything has relative error exactly 1
  const std::array<double, 3> weight = weights(total);
  const double* co[3] = {coefficients(0), coefficients(C > 1 ? 1 : 0), coefficients(C > 2 ? 2 : 0)};

  // One vectorized pass: candidates (key >= floor) into candidates_, the energy of the rest into `dropped`. A pair
  // with a candidate is written branch-free (in noisy rows whether an entry is one is a coin toss).
  std::array<double, 3> dropped{};
  if (candidates_.size() < 2 * size_) candidates_.resize(2 * size_);  // once (resizing would zero them every row)
  Entry* entry = candidates_.data();
  Entry* spare = entry + size_;
  std::size_t candidates = 0;
  for (double floor = max_error * max_error / (2.0 * double(size_));; floor = 0) {
    candidates = 0;
    Double2 lanes[3] = {}, limit = {floor, floor}, zero = {0, 0};
    auto key_of = [&](std::size_t k) {  // the scalar twin of the vector key below, bit-identical to it
      double key = energy(0, k) * weight[0];
      if constexpr (C > 1) key += energy(1, k) * weight[1];
      if constexpr (C > 2) key += energy(2, k) * weight[2];
      return key;
    };
    std::size_t k = 0;
    for (; k + 2 <= size_; k += 2) {
      Double2 e[3], key = zero;
      for (int c = 0; c < C; ++c) {
        Double2 x = load2(co[c] + k);
        e[c] = x * x;
        key = c == 0 ? e[c] * weight[c] : key + e[c] * weight[c];
      }
      auto drop = (key < limit) | (key <= zero);
      for (int c = 0; c < C; ++c) lanes[c] += drop ? e[c] : zero;
      if (drop[0] & drop[1]) continue;  // the common case in smooth rows
      for (int j = 0; j < 2; ++j) {
        entry[candidates] = {key[j], static_cast<std::uint32_t>(k + j)};
        candidates += !drop[j];
      }
    }
    for (; k < size_; ++k) {  // size_ == 1
      double key = key_of(k);
      if (key < floor || !(key > 0)) {
        for (int c = 0; c < C; ++c) lanes[c][0] += energy(c, k);
      } else {
        entry[candidates++] = {key, static_cast<std::uint32_t>(k)};
      }
    }
    for (int c = 0; c < C; ++c) dropped[c] = lanes[c][0] + lanes[c][1];
    if (feasible(dropped) || floor == 0) break;  // else rounding beat the bound's margin: no shortcut
  }

  // Quickselect: [0, lo) is kept, [hi, n) dropped (its energy in `dropped`), [lo, hi) undecided.
  std::size_t lo = 0, hi = candidates, rounds = 0;
  auto entry_energy = [&](std::size_t i, std::array<double, 3>& sum) {
    for (int c = 0; c < C; ++c) sum[c] += energy(c, entry[i].index);
  };
  while (lo < hi) {
    if (hi - lo <= 16 || ++rounds > 64) {  // small, or unlucky pivots: finish by sorting
      std::sort(entry + lo, entry + hi, above);
      while (hi > lo) {
        std::array<double, 3> more = dropped;
        entry_energy(hi - 1, more);
        if (!feasible(more)) break;
        dropped = more;
        --hi;
      }
      break;
    }
    // Median of three by rank, then [lo, mid) ranks above the pivot, the pivot at mid, (mid, hi) below it.
    Entry a = entry[lo], b = entry[lo + (hi - lo) / 2], c = entry[hi - 1];
    Entry pivot = above(a, b) ? (above(b, c) ? b : above(a, c) ? c : a) : (above(a, c) ? a : above(b, c) ? c : b);
    // Partition through the spare half, branch-free: each entry is written to the next free slot at both ends and
    // only one end advances (an in-place swap loop would stall on its own stores).
    std::size_t top = lo, bottom = hi;
    for (std::size_t i = lo; i < hi; ++i) {
      Entry x = entry[i];
      bool up = above(x, pivot);
      spare[top] = x;
      spare[bottom - 1] = x;
      top += up;
      bottom -= !up;
    }
    std::copy(spare + lo, spare + hi, entry + lo);
    std::size_t mid = top;
    std::iter_swap(entry + mid,
                   std::find_if(entry + mid, entry + hi, [&](const Entry& x) { return x.index == pivot.index; }));
    std::array<double, 3> below = dropped;
    for (std::size_t i = mid + 1; i < hi; ++i) entry_energy(i, below);
    std::array<double, 3> with_pivot = below;
    entry_energy(mid, with_pivot);
    if (feasible(with_pivot)) {  // the pivot and all below it go; the answer lies above
      dropped = with_pivot;
      hi = mid;
    } else if (feasible(below)) {  // all below go, the pivot stays: found
      dropped = below;
      lo = hi = mid + 1;
    } else {  // the pivot and all above it stay
      lo = mid + 1;
    }
  }
  for (std::size_t i = 0; i < hi; ++i) kept_.push_back(entry[i].index);
  if (C > 1) prune(max_error, total, dropped);
  return dropped;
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
  const std::array<double, 3> weight = weights(total);
  entries_.clear();
  for (std::uint32_t k : kept_) {
    bool fits = true;
    double key = 0;
    for (int c = 0; c < channels_; ++c) {
      fits = fits && energy(c, k) <= room[c];
      key = c == 0 ? energy(c, k) * weight[c] : key + energy(c, k) * weight[c];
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

// Puts kept_ in ascending order: a sort for a few, a pass over a bitmap of all M for many.
void RowCompressor::sort_kept() {
  if (kept_.size() < size_ / 64) {
    std::sort(kept_.begin(), kept_.end());
    return;
  }
  for (std::uint32_t k : kept_) kept_mask_[k] = 1;
  std::size_t n = 0;
  for (std::uint32_t k = 0; k < size_; ++k) {
    if (!kept_mask_[k]) continue;
    kept_[n++] = k;
    kept_mask_[k] = 0;
  }
}

// Writes the kept coefficients (kept_ ascending) and the per-channel report, with the dropped energy given or found.
void RowCompressor::emit(const std::array<double, 3>& total, const std::array<double, 3>* dropped_energy,
                         CulledRow& out) {
  std::size_t n = kept_.size();
  out.index.assign(kept_.begin(), kept_.end());
  out.value.resize(n * static_cast<std::size_t>(channels_));
  out.total_energy = out.kept_energy = out.relative_error = out.stored_error = {};
  std::array<double, 3> rounding{};
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t k = kept_[i];
    for (int c = 0; c < channels_; ++c) {
      double x = coefficients(c)[k];
      float stored = static_cast<float>(x);
      out.value[i * channels_ + c] = stored;
      out.kept_energy[c] += x * x;
      double r = x - static_cast<double>(stored);
      rounding[c] += r * r;
    }
  }
  bool masked = false;
  for (int c = 0; c < channels_; ++c) {
    // total − kept is off by the summation error, <~1e-13·total; trusted only far above it, else the dropped
    // coefficients are summed themselves: a lossless row must report exactly 0.
    double dropped = total[c] - out.kept_energy[c];
    if (dropped_energy) {
      dropped = (*dropped_energy)[c];
    } else if (!(dropped > 1e-6 * total[c])) {
      if (!masked)
        for (std::uint32_t k : kept_) kept_mask_[k] = 1;
      masked = true;
      dropped = sum_squares_unmasked(coefficients(c), kept_mask_.data(), size_);
    }
    out.total_energy[c] = total[c];
    out.relative_error[c] = relative(dropped, total[c]);
    out.stored_error[c] = relative(dropped + rounding[c], total[c]);
  }
  if (masked)
    for (std::uint32_t k : kept_) kept_mask_[k] = 0;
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
