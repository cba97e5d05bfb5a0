// Row culling: the streaming top-K and error-bound selections over dense and sparse rows (see haar.h; DESIGN §5, §9).
#include "wavelet/haar.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <string>

#include "core/error.h"
#include "wavelet/haar_kernels.h"

namespace icheat {

using namespace haar_kernels;

RowCompressor::RowCompressor(std::size_t m, int channels) : m_(m), size_(haar_size(m)), channels_(channels) {
  require(channels >= 1 && channels <= 3, "RowCompressor: channels must be 1, 2 or 3");
  require(size_ <= (std::size_t{1} << 32), "RowCompressor: rows beyond 2^32 columns do not fit 32-bit indices");
  coefficients_.resize(static_cast<std::size_t>(channels) * size_);
  std::size_t tile = std::min(size_, kTile), tiles = size_ / tile;
  scratch_.resize(std::max(size_, tile + 4 * tiles));  // see transform()
  block_max_.resize(size_ / kBlock);
  kept_mask_.assign(size_, 0);
  node_pos_.resize(tile);
  node_value_.resize(tile * static_cast<std::size_t>(channels));
  tile_samples_.assign(tile * static_cast<std::size_t>(channels), 0.0f);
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
  view_ = {size_, false};
  select_and_emit(options, streaming, total, out);
}

void RowCompressor::compress_sparse(std::span<const std::uint32_t> index, std::span<const float> value,
                                    const CullOptions& options, CulledRow& out, SparsePath path) {
  require(!std::isnan(options.max_error), "compress: max_error is NaN");
  std::size_t nnz = index.size(), channels = static_cast<std::size_t>(channels_);
  require(value.size() == nnz * channels, "compress_sparse: value count is not index count × channels");
  // One branch-free pass, which also finds the runs of contiguous entries (run_start_[r], the first entry of run r,
  // then nnz). It is the first to touch the row (an edit row is ~150 KB, read from a file's mapping) and waits on
  // memory, so it also asks for the values the transform reads next: for each cache line of 16 indices, the lines
  // holding their values (three for RGB). The runs are recorded here, where the loop waits on memory anyway, rather
  // than found again per dense tile.
  bool descends = false;
  if (run_start_.size() < nnz + 2) run_start_.resize(nnz + 2);
  std::uint32_t* run_start = run_start_.data();
  run_start[0] = 0;
  std::size_t runs = nnz > 0;
  constexpr std::size_t kStep = 16;
  const char* values = reinterpret_cast<const char*>(value.data());
  const std::size_t value_bytes = value.size() * sizeof(float);
  for (std::size_t i0 = 1; i0 < nnz; i0 += kStep) {
    for (std::size_t at = i0 * channels * sizeof(float), b = 0; b < kStep * channels * sizeof(float); b += 64)
      if (at + b < value_bytes) __builtin_prefetch(values + at + b);
    for (std::size_t i = i0, i1 = std::min(nnz, i0 + kStep); i < i1; ++i) {
      descends |= index[i] <= index[i - 1];
      run_start[runs] = static_cast<std::uint32_t>(i);
      runs += index[i] != index[i - 1] + 1;
    }
  }
  run_start[runs] = static_cast<std::uint32_t>(nnz);
  require(!descends && (nnz == 0 || index[nnz - 1] < m_),
          "compress_sparse: indices must ascend strictly and be below m");
  if (path == SparsePath::kAuto)
    path = double(nnz) < kSparseCrossover * double(size_) || runs * kSparseMinRun <= nnz ? SparsePath::kSparse
                                                                                        : SparsePath::kDense;
  if (path == SparsePath::kDense) {
    // dense_rows_ is all 0 between uses: only the entries are written, and cleared again afterwards.
    if (dense_rows_.size() < channels * m_) dense_rows_.assign(channels * m_, 0.0);
    const double* rows[3];
    auto scatter = [&](bool clear) {
      for (std::size_t c = 0; c < channels; ++c) {
        double* row = dense_rows_.data() + c * m_;
        for (std::size_t i = 0; i < nnz; ++i) row[index[i]] = clear ? 0.0 : double(value[i * channels + c]);
        rows[c] = row;
      }
    };
    scatter(false);
    try {
      compress(rows, options, out);
    } catch (...) {
      scatter(true);
      throw;
    }
    scatter(true);
    return;
  }
  kept_.clear();
  entries_.clear();
  std::array<double, 3> total{};
  switch (channels_) {
    case 1: total = transform_sparse<1>(index.data(), value.data(), nnz); break;
    case 2: total = transform_sparse<2>(index.data(), value.data(), nnz); break;
    default: total = transform_sparse<3>(index.data(), value.data(), nnz); break;
  }
  select_and_emit(options, false, total, out);
}

// Checks the energies, selects from view_ (unless the dense transform streamed the top K already) and emits.
void RowCompressor::select_and_emit(const CullOptions& options, bool streamed, const std::array<double, 3>& total,
                                    CulledRow& out) {
  for (int c = 0; c < channels_; ++c)
    if (!std::isfinite(total[c]))
      throw RuntimeError("", "compress: channel " + std::to_string(c) +
                                 " has non-finite energy (NaN or Inf values, or magnitudes beyond ~1e150)");

  if (options.max_error >= 0) {
    build_support();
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
  if (streamed) {
    for (const Entry& entry : entries_) kept_.push_back(entry.index);
  } else if (options.keep == 0 || options.keep >= size_) {
    build_support();
    select_all_nonzero();
  } else if (view_.sparse && options.method == CullMethod::kStreaming) {
    switch (channels_) {
      case 1: select_top_sparse<1>(options.keep); break;
      case 2: select_top_sparse<2>(options.keep); break;
      default: select_top_sparse<3>(options.keep); break;
    }
  } else {
    build_support();
    select_top_nth_element(options.keep);
  }
  sort_kept();
  emit(total, nullptr, out);
}

// The sparse twin of transform(): the same coefficients, into the same places of coefficients_, and the same
// energy sums, from the entries only. Tile by tile like transform(): a tile with many entries is densified and goes
// through forward_tile and block_energies themselves; one with few through analyze_sparse_level, which writes only
// the coefficients its entries reach (the others are 0 in the dense transform: never kept, and adding nothing).
// transform() sums a tile's levels of >= kBlock details per tile in eight lanes per channel (coefficient k in lane
// k mod 8, in the order tile, level fine to coarse, k), its smaller levels in one tail sum in that order, then
// coefficients [0, tiles) in ascending order; the sparse tiles add to the same sums in the same order. The
// coefficients written are recorded as segments (ordered_, see Segment), and the view made sparse.
template <int C>
std::array<double, 3> RowCompressor::transform_sparse(const std::uint32_t* index, const float* value,
                                                      std::size_t nnz) {
  constexpr std::uint32_t kNone = ~std::uint32_t{0};  // no node's position (positions are below 2^31)
  const std::size_t tile = std::min(size_, kTile), tiles = size_ / tile;
  const int tile_levels = std::countr_zero(tile), levels = std::countr_zero(size_);
  const std::size_t dense_tile = std::max<std::size_t>(1, std::size_t(kDenseTileFraction * double(tile)));
  double* co[3] = {coefficients(0), coefficients(C > 1 ? 1 : 0), coefficients(C > 2 ? 2 : 0)};
  const double* cco[3] = {co[0], co[1], co[2]};
  Double2 lanes[3][4] = {};  // as in transform(): coefficient k in lanes[c][(k % 8) / 2][k % 2]
  double tail[3] = {};
  std::size_t raw = 0, count = 0;  // sparse_index_ entries; coefficients in all segments
  segments_.clear();
  auto reserve = [&](std::size_t more) {
    if (raw + more > sparse_index_.size()) sparse_index_.resize(std::max(2 * sparse_index_.size(), raw + more));
  };
  auto add_segment = [&](std::size_t bucket, bool range, std::size_t begin, std::size_t end) {
    if (end == begin) return;
    segments_.push_back({static_cast<std::uint32_t>(bucket), range, begin, end});
    count += end - begin;
  };
  tile_pos_.clear();
  tile_value_.clear();
  std::uint32_t* pos = node_pos_.data();
  double* val = node_value_.data();
  std::size_t run = 0;  // the run (run_start_, from compress_sparse) holding the current dense tile's entry
  for (std::size_t i = 0; i < nnz;) {
    // The tile's entries, and the work a sparse transform of them would take: an entry `gap` columns after the
    // previous nonzero one is alone for about log2(gap) levels. Entries whose values are all +0 are absent ones.
    // A tile with at least dense_tile entries goes dense without counting (either path gives the same result, so
    // this only chooses the work; counting was a third of transform_sparse's time on a real edit, 94% of whose
    // entries sit in tiles that full).
    std::size_t t = index[i] / tile, begin = t * tile, nodes = 0;
    std::size_t end = static_cast<std::size_t>(std::lower_bound(index + i, index + nnz, begin + tile) - index);
    if (end - i >= dense_tile) {
      nodes = dense_tile;
    } else {
      std::uint32_t previous = std::uint32_t(begin) - 1;
      for (std::size_t e = i; e < end; ++e) {
        std::uint32_t bits = 0;
        for (int c = 0; c < C; ++c) bits |= std::bit_cast<std::uint32_t>(value[e * C + c]);
        std::uint32_t gap = index[e] - previous;
        nodes += bits ? 1 + std::bit_width(gap - 1) : 0;
        previous = bits ? index[e] : previous;
      }
    }
    if (nodes == 0) {
      i = end;
      continue;
    }
    std::size_t n = tile / 2, offset = size_ / 2, position = begin / 2;  // as in transform()
    double average[3];
    if (nodes >= dense_tile) {
      // tile_samples_ is all 0 between uses: the entries are scattered in, and their span cleared again.
      std::size_t valid = std::min(m_ - begin, tile), lo = index[i] - begin, hi = index[end - 1] - begin + 1;
      float* samples = tile_samples_.data();
      for (std::size_t e = i; e < end;) {  // run by run of contiguous columns: most entries sit in long runs
        while (run_start_[run + 1] <= e) ++run;
        std::size_t f = std::min<std::size_t>(run_start_[run + 1], end);
        spread_run<C>(value + e * C, f - e, samples + (index[e] - begin), tile);
        e = f;
      }
      for (int c = 0; c < C; ++c) {
        average[c] = forward_tile_samples(samples + std::size_t(c) * tile, valid, size_, begin, tile, co[c],
                                          scratch_.data());
        std::fill(samples + std::size_t(c) * tile + lo, samples + std::size_t(c) * tile + hi, 0.0f);
      }
      for (int j = 0; j < tile_levels; ++j, n /= 2, offset /= 2, position /= 2) {
        std::size_t a = offset + position;
        if (n >= kBlock) {
          block_energies<C>(cco, a, n, lanes, block_max_.data());
        } else {
          for (int c = 0; c < C; ++c)
            for (std::size_t k = a; k < a + n; ++k) tail[c] += co[c][k] * co[c][k];
        }
        add_segment(static_cast<std::size_t>(levels - j), true, a, a + n);
      }
    } else {
      std::size_t live = 0;  // nodes of the current level
      for (std::size_t e = i; e < end; ++e) {
        std::uint32_t bits = 0;
        for (int c = 0; c < C; ++c) bits |= std::bit_cast<std::uint32_t>(value[e * C + c]);
        if (bits == 0) continue;
        pos[live] = static_cast<std::uint32_t>(index[e] - begin);
        for (int c = 0; c < C; ++c) val[live * C + c] = static_cast<double>(value[e * C + c]);
        ++live;
      }
      // forward_tile's lone last sample: m − 1 when m is odd, in the first level (its tile is then partly padding).
      std::uint32_t lone = m_ % 2 && m_ - 1 >= begin && m_ - 1 < begin + tile ? std::uint32_t(m_ - 1 - begin) : kNone;
      for (int j = 0; j < tile_levels; ++j, n /= 2, offset /= 2, position /= 2, lone = kNone) {
        reserve(live);
        std::size_t base = offset + position, first = raw;
        if (n >= kBlock) {
          live = analyze_sparse_level<C>(pos, val, live, lone, [&](std::uint32_t q, const double* x) {
            std::size_t k = base + q;
            sparse_index_[raw++] = static_cast<std::uint32_t>(k);
            for (int c = 0; c < C; ++c) {
              co[c][k] = x[c];
              lanes[c][(k % 8) / 2][k % 2] += x[c] * x[c];
            }
          });
        } else {
          live = analyze_sparse_level<C>(pos, val, live, lone, [&](std::uint32_t q, const double* x) {
            std::size_t k = base + q;
            sparse_index_[raw++] = static_cast<std::uint32_t>(k);
            for (int c = 0; c < C; ++c) {
              co[c][k] = x[c];
              tail[c] += x[c] * x[c];
            }
          });
        }
        add_segment(static_cast<std::size_t>(levels - j), false, first, raw);
      }
      for (int c = 0; c < C; ++c) average[c] = val[c];  // live == 1, at position 0: the tile's average
    }
    tile_pos_.push_back(static_cast<std::uint32_t>(t));
    for (int c = 0; c < C; ++c) tile_value_.push_back(average[c]);
    i = end;
  }
  // The levels over the tile averages (analyze_rest), then coefficient 0; and transform()'s add_tail(0, tiles),
  // in ascending index: these segments come first in ordered_.
  std::size_t n = tile_pos_.size();
  for (std::size_t half = tiles / 2, bucket = static_cast<std::size_t>(levels - tile_levels); half >= 1 && n > 0;
       half /= 2, --bucket) {
    reserve(n);
    std::size_t first = raw;
    n = analyze_sparse_level<C>(tile_pos_.data(), tile_value_.data(), n, kNone, [&](std::uint32_t q, const double* x) {
      sparse_index_[raw++] = static_cast<std::uint32_t>(half + q);
      for (int c = 0; c < C; ++c) co[c][half + q] = x[c];
    });
    add_segment(bucket, false, first, raw);
  }
  if (n > 0) {
    reserve(1);
    sparse_index_[raw++] = 0;
    for (int c = 0; c < C; ++c) co[c][0] = tile_value_[c];
    add_segment(0, false, raw - 1, raw);
  }

  // Segments in ascending index: by bucket (a stable counting sort), each bucket's in the order they were made.
  bucket_start_.assign(static_cast<std::size_t>(levels) + 2, 0);
  for (const Segment& segment : segments_) ++bucket_start_[segment.bucket + 1];
  for (std::size_t l = 1; l < bucket_start_.size(); ++l) bucket_start_[l] += bucket_start_[l - 1];
  ordered_.resize(segments_.size());
  for (const Segment& segment : segments_) ordered_[bucket_start_[segment.bucket]++] = segment;
  view_ = {count, true};
  support_built_ = false;

  for (const Segment& segment : ordered_) {  // the coefficients below `tiles`: lists from the rest levels
    if (segment.bucket > static_cast<std::size_t>(levels - tile_levels)) break;
    for (std::size_t r = segment.begin; r < segment.end; ++r)
      for (int c = 0; c < C; ++c) tail[c] += co[c][sparse_index_[r]] * co[c][sparse_index_[r]];
  }
  std::array<double, 3> total{};
  for (int c = 0; c < C; ++c) {  // as transform() combines them
    Double2 sum = (lanes[c][0] + lanes[c][1]) + (lanes[c][2] + lanes[c][3]);
    total[c] = (sum[0] + sum[1]) + tail[c];
  }
  return total;
}

// The sparse view's indices in ascending order (support_), from ordered_, when a selection needs them one by one.
void RowCompressor::build_support() {
  if (!view_.sparse || support_built_) return;
  if (support_.size() < view_.n) support_.resize(view_.n);
  std::size_t p = 0;
  for (const Segment& segment : ordered_) {
    if (segment.range) {
      for (std::size_t k = segment.begin; k < segment.end; ++k) support_[p++] = static_cast<std::uint32_t>(k);
    } else {
      std::memcpy(support_.data() + p, sparse_index_.data() + segment.begin,
                  (segment.end - segment.begin) * sizeof(std::uint32_t));
      p += segment.end - segment.begin;
    }
  }
  support_built_ = true;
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

  std::array<double, 3> total{};
  for (int ch = 0; ch < C; ++ch) {
    Double2 sum = (lanes[ch][0] + lanes[ch][1]) + (lanes[ch][2] + lanes[ch][3]);
    total[ch] = (sum[0] + sum[1]) + tail[ch];
  }

  if (stream_keep > 0) {
    // Index order is coarse to fine: the large coarse details come first, the bar rises at once, and few of the many
    // fine ones ever get in. Below `coarse` the levels have fewer than kBlock details per tile (no block maxima).
    std::size_t coarse = std::min(size_, kBlock * tiles);
    auto offer_all = [&](Entry bar) {  // a coefficient must rank above `bar` to enter; {0, 0} admits every nonzero
      entries_.clear();
      for (std::size_t k = 0; k < coarse; ++k) offer<C>(k, stream_keep, bar);
      for (std::size_t b = coarse / kBlock; b < size_ / kBlock; ++b) {
        if (block_max_[b] < bar.key || block_max_[b] == 0) continue;  // nothing in the block can enter
        for (std::size_t k = b * kBlock; k < (b + 1) * kBlock; ++k) offer<C>(k, stream_keep, bar);
      }
    };
    // Start the bar at half the previous row's K-th energy, relative to the row's total: neighbouring rows (a tile
    // of neighbouring pixels) share their shape, so most fine coefficients never become candidates. The result does
    // not depend on it: when at least K coefficients beat the starting bar, the K-th best does too, so every one of
    // the K best was offered; when fewer do, the selection runs again from {0, 0}.
    double energy = total[0] + total[1] + total[2];
    Entry start{kth_energy_fraction_ * energy, 0};
    offer_all(start);
    if (entries_.size() < stream_keep && start.key > 0) offer_all(Entry{0.0, 0});
    if (entries_.size() > stream_keep) cut_offers(stream_keep);
    kth_energy_fraction_ = entries_.size() == stream_keep && energy > 0 && std::isfinite(energy)
                               ? 0.5 * std::min_element(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
                                         return a.key < b.key;
                                       })->key / energy
                               : 0.0;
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
inline __attribute__((always_inline)) void RowCompressor::offer(std::size_t k, std::size_t keep, Entry& bar) {
  double e = coefficients(0)[k] * coefficients(0)[k];
  if constexpr (C > 1) e += coefficients(1)[k] * coefficients(1)[k];
  if constexpr (C > 2) e += coefficients(2)[k] * coefficients(2)[k];
  auto index = static_cast<std::uint32_t>(k);
  if (!(e > 0) || !ranks_above(e, index, bar.key, bar.index)) return;  // zeros never enter
  entries_.push_back({e, index});
  if (entries_.size() >= 2 * keep) bar = cut_offers(keep);
}

// Entries are offered in ascending index (coarse to fine, segment by segment), so entries_ holds them so; the cut
// keeps that order, and the kept set needs no sort afterwards. The keep-th largest key comes from nth_element over
// a copy of the keys (plain doubles: cheaper to move and compare than entries), then one branch-free pass takes
// every entry above it and, of those equal to it, the lowest indices: exactly the keep best by ranks_above. Returns
// the lowest ranked of them.
RowCompressor::Entry RowCompressor::cut_offers(std::size_t keep) {
  std::size_t n = entries_.size();
  cut_keys_.resize(n);
  for (std::size_t i = 0; i < n; ++i) cut_keys_[i] = entries_[i].key;
  auto nth = cut_keys_.begin() + static_cast<std::ptrdiff_t>(keep - 1);
  std::nth_element(cut_keys_.begin(), nth, cut_keys_.end(), std::greater<double>());
  const double v = *nth;
  std::size_t above = 0;
  for (auto it = cut_keys_.begin(); it != nth; ++it) above += *it > v;
  std::size_t ties = keep - above, kept = 0;  // ties: how many entries of key v still to take
  std::uint32_t last_tie = 0;
  for (std::size_t i = 0; i < n; ++i) {
    Entry e = entries_[i];
    bool tie = e.key == v, take = (e.key > v) | (tie & (ties > 0));
    ties -= tie & take;
    last_tie = tie & take ? e.index : last_tie;
    entries_[kept] = e;  // kept <= i
    kept += take;
  }
  entries_.resize(keep);
  return {v, last_tie};
}

void RowCompressor::select_all_nonzero() {
  for (std::size_t p = 0; p < view_.n; ++p) {
    std::uint32_t k = column(p);
    bool nonzero = false;
    for (int c = 0; c < channels_; ++c) nonzero = nonzero || coefficients(c)[k] * coefficients(c)[k] > 0;
    if (nonzero) kept_.push_back(k);
  }
}

// offer()'s buffered top K for the sparse path (the dense one streams inside transform()), over the segments in
// ascending index like the dense one: coarse first, so the bar rises early, and the blocks of a dense tile's levels
// whose largest energy (block_max_, from block_energies) cannot beat the bar are skipped.
template <int C>
void RowCompressor::select_top_sparse(std::size_t keep) {
  entries_.clear();
  Entry bar{0.0, 0};
  auto offer_range = [&](std::size_t a, std::size_t b) {
    for (std::size_t k = a; k < b; ++k) offer<C>(k, keep, bar);
  };
  for (const Segment& segment : ordered_) {
    if (!segment.range) {
      for (std::size_t r = segment.begin; r < segment.end; ++r) offer<C>(sparse_index_[r], keep, bar);
    } else if (segment.end - segment.begin < kBlock) {
      offer_range(segment.begin, segment.end);
    } else {  // whole blocks: a dense tile's level of >= kBlock details
      for (std::size_t b = segment.begin / kBlock; b < segment.end / kBlock; ++b) {
        if (block_max_[b] < bar.key || block_max_[b] == 0) continue;
        offer_range(b * kBlock, (b + 1) * kBlock);
      }
    }
  }
  if (entries_.size() > keep) cut_offers(keep);
  for (const Entry& entry : entries_) kept_.push_back(entry.index);
}

void RowCompressor::select_top_nth_element(std::size_t keep) {
  entries_.clear();
  for (std::size_t p = 0; p < view_.n; ++p) {
    std::uint32_t k = column(p);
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
    std::size_t k = 0, n = size_;
    if (view_.sparse) {  // the support only, the same keys and tests one at a time, in the lanes k mod 2 as below
      for (std::size_t p = 0; p < view_.n; ++p) {
        std::uint32_t j = support_[p];
        double key = key_of(j);
        if (key < floor || !(key > 0)) {
          for (int c = 0; c < C; ++c) lanes[c][j % 2] += energy(c, j);
        } else {
          entry[candidates++] = {key, j};
        }
      }
      n = 0;
    }
    for (; k + 2 <= n; k += 2) {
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
    for (; k < n; ++k) {  // size_ == 1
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

// Puts kept_ in ascending order: a sort for a few, a pass over a bitmap of the view's coefficients for many.
void RowCompressor::sort_kept() {
  if (std::is_sorted(kept_.begin(), kept_.end())) return;  // the top-K selections keep the offers' order
  if (kept_.size() < view_.n / 64) {
    std::sort(kept_.begin(), kept_.end());
    return;
  }
  build_support();
  for (std::uint32_t k : kept_) kept_mask_[k] = 1;
  std::size_t n = 0;
  for (std::size_t p = 0; p < view_.n; ++p) {
    std::uint32_t k = column(p);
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
      if (view_.sparse) build_support();
      dropped = view_.sparse
                    ? sum_squares_unmasked_sparse(coefficients(c), support_.data(), kept_mask_.data(), view_.n)
                    : sum_squares_unmasked(coefficients(c), kept_mask_.data(), size_);
    }
    out.total_energy[c] = total[c];
    out.relative_error[c] = relative(dropped, total[c]);
    out.stored_error[c] = relative(dropped + rounding[c], total[c]);
  }
  if (masked)
    for (std::uint32_t k : kept_) kept_mask_[k] = 0;
}

}  // namespace icheat
