// Skipped rows: the coarse lattice, the compatibility of neighbours and the interpolation of culled rows in the Haar
// basis (transport/skip.h).
#include "transport/skip.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <optional>

#include <malloc.h>

#include "core/error.h"
#include "core/parallel.h"
#include "wavelet/haar.h"

namespace icheat {
namespace {

// The finest level l ≤ levels whose lattice (every 2^l-th pixel in x and y) holds pixel (x, y).
int lattice_level(std::uint32_t x, std::uint32_t y, int levels) {
  int l = 0;
  while (l < levels && ((x | y) & ((2u << l) - 1)) == 0) ++l;
  return l;
}

glm::vec3 normal_to_eye(const ViewSample& v) {
  glm::vec3 n = v.surface.shading_normal;
  return glm::dot(n, v.wo) < 0.0f ? -n : n;
}

struct Neighbours {
  int count = 0;  // 0: the sample has no compatible set and is computed
  std::array<std::size_t, 4> sample{};
};

// The lattice neighbours a sample of level l < levels is interpolated from: the two (a row or column between two
// lattice points) or four (a cell centre) samples at distance 2^l on the lattice one level up. All must exist and be
// compatible (SkipOptions), else none.
Neighbours lattice_neighbours(const ViewSet& views, std::size_t i, int level, const SkipOptions& o) {
  Neighbours out;
  const ViewSample& v = views.samples[i];
  auto w = std::uint32_t(views.width), hgt = std::uint32_t(views.height);
  std::int64_t x = v.pixel % w, y = v.pixel / w, h = std::int64_t(1) << level;
  bool odd_x = (x >> level) & 1, odd_y = (y >> level) & 1;
  std::array<std::pair<std::int64_t, std::int64_t>, 4> at;
  int count = 0;
  if (odd_x && !odd_y) {
    at[0] = {x - h, y}, at[1] = {x + h, y}, count = 2;
  } else if (!odd_x && odd_y) {
    at[0] = {x, y - h}, at[1] = {x, y + h}, count = 2;
  } else {
    at[0] = {x - h, y - h}, at[1] = {x + h, y - h}, at[2] = {x - h, y + h}, at[3] = {x + h, y + h}, count = 4;
  }
  glm::vec3 n = normal_to_eye(v), p = v.surface.position;
  for (int k = 0; k < count; ++k) {
    auto [nx, ny] = at[std::size_t(k)];
    if (nx < 0 || ny < 0 || nx >= std::int64_t(w) || ny >= std::int64_t(hgt)) return {};
    std::int32_t s = views.pixel_sample[std::size_t(ny) * w + std::size_t(nx)];
    if (s < 0) return {};
    const ViewSample& u = views.samples[std::size_t(s)];
    if (u.surface.node != v.surface.node) return {};
    if (glm::dot(normal_to_eye(u), n) < float(o.normal_cos)) return {};
    glm::vec3 d = u.surface.position - p;
    if (std::abs(glm::dot(d, n)) > float(o.plane_slope) * glm::length(d)) return {};
    out.sample[std::size_t(k)] = std::size_t(s);
  }
  out.count = count;
  return out;
}

// Per-thread scratch of one interpolation: an M-sized accumulator touched only where some neighbour has a
// coefficient, so a row costs O(neighbours · K), not O(M).
struct Scratch {
  std::vector<glm::dvec3> acc;
  std::vector<char> used;
  std::vector<std::uint32_t> touched;
  std::vector<std::pair<double, std::uint32_t>> order;
  explicit Scratch(std::size_t haar) : acc(haar), used(haar, 0) {}
};

// The mean of the neighbours' culled rows, culled again as `cull` culls a computed row, into `out`; false (out
// untouched) when some neighbour's coarse coefficients differ from the mean by more than `budget` of its norm in a
// channel. out.relative_error estimates the row's error against its computed row: that spread, the neighbours'
// own culling errors and the error of culling the mean.
bool interpolate_row(const CulledRow* const* rows, int count, double budget, std::size_t coarse, const CullOptions& cull,
                     Scratch& s, CulledRow& out) {
  const double w = 1.0 / count;
  // The neighbours' indices merged in ascending order (each row's are ascending), each index's terms summed in
  // neighbour order.
  s.touched.clear();
  std::size_t at[4] = {0, 0, 0, 0};
  for (;;) {
    std::uint32_t ix = std::numeric_limits<std::uint32_t>::max();
    for (int k = 0; k < count; ++k)
      if (at[k] < rows[k]->index.size()) ix = std::min(ix, rows[k]->index[at[k]]);
    if (ix == std::numeric_limits<std::uint32_t>::max()) break;
    glm::dvec3 a(0.0);
    for (int k = 0; k < count; ++k) {
      const CulledRow& r = *rows[k];
      std::size_t e = at[k];
      if (e < r.index.size() && r.index[e] == ix) {
        a += w * glm::dvec3(r.value[3 * e], r.value[3 * e + 1], r.value[3 * e + 2]);
        ++at[k];
      }
    }
    s.used[ix] = 1, s.touched.push_back(ix), s.acc[ix] = a;
  }
  auto release = [&] {
    for (auto ix : s.touched) s.used[ix] = 0;
  };
  // Coarse agreement: ‖a_k − mean‖ over the coarse coefficients, against ‖mean‖ there.
  glm::dvec3 mean_norm2(0.0);
  for (auto ix : s.touched)
    if (ix < coarse) mean_norm2 += s.acc[ix] * s.acc[ix];
  glm::dvec3 spread(0.0);
  for (int k = 0; k < count; ++k) {
    const CulledRow& r = *rows[k];
    glm::dvec3 dev = mean_norm2;  // as if a_k were 0 everywhere, then corrected where it is not
    for (std::size_t e = 0; e < r.index.size() && r.index[e] < coarse; ++e) {
      const glm::dvec3& m = s.acc[r.index[e]];
      glm::dvec3 d = glm::dvec3(r.value[3 * e], r.value[3 * e + 1], r.value[3 * e + 2]) - m;
      dev += d * d - m * m;
    }
    for (int c = 0; c < 3; ++c) {
      double rel = mean_norm2[c] > 0.0 ? std::sqrt(std::max(dev[c], 0.0) / mean_norm2[c])
                                       : (dev[c] > 0.0 ? std::numeric_limits<double>::infinity() : 0.0);
      spread[c] = std::max(spread[c], rel);
    }
  }
  if (spread.x > budget || spread.y > budget || spread.z > budget) {
    release();
    return false;
  }
  // Cull the mean as a computed row is culled: by combined energy Σ_c coef², ties to the lower index.
  glm::dvec3 total(0.0);
  s.order.clear();
  for (auto ix : s.touched) {
    const glm::dvec3& a = s.acc[ix];
    glm::dvec3 e = a * a;
    total += e;
    if (e.x + e.y + e.z > 0.0) s.order.push_back({e.x + e.y + e.z, ix});
  }
  auto better = [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; };
  std::size_t kept = s.order.size();
  if (cull.max_error >= 0.0) {
    // As few as meet max_error in every channel, in order of Σ_c coef²/total_c.
    for (auto& [key, ix] : s.order) {
      glm::dvec3 e = s.acc[ix] * s.acc[ix];
      key = 0.0;
      for (int c = 0; c < 3; ++c) key += total[c] > 0.0 ? e[c] / total[c] : 0.0;
    }
    std::sort(s.order.begin(), s.order.end(), better);
    glm::dvec3 dropped = total;
    double e2 = cull.max_error * cull.max_error;
    kept = 0;
    while (kept < s.order.size() && (dropped.x > e2 * total.x || dropped.y > e2 * total.y || dropped.z > e2 * total.z)) {
      glm::dvec3 a = s.acc[s.order[kept].second];
      dropped -= a * a;
      ++kept;
    }
  } else if (cull.keep > 0 && cull.keep < s.order.size()) {
    kept = cull.keep;
    std::nth_element(s.order.begin(), s.order.begin() + std::ptrdiff_t(kept), s.order.end(), better);
  }
  s.order.resize(kept);
  for (auto& entry : s.order) s.used[entry.second] = 2;  // kept, output in ascending index order below
  out = CulledRow{};
  out.index.reserve(kept);
  out.value.reserve(3 * kept);
  glm::dvec3 kept_energy(0.0);
  for (auto ix : s.touched) {
    if (s.used[ix] != 2) continue;
    const glm::dvec3& a = s.acc[ix];
    out.index.push_back(ix);
    for (int c = 0; c < 3; ++c) out.value.push_back(float(a[c]));
    kept_energy += a * a;
  }
  for (int c = 0; c < 3; ++c) {
    auto ch = std::size_t(c);
    double recull = total[c] > 0.0 ? std::sqrt(std::max(total[c] - kept_energy[c], 0.0) / total[c]) : 0.0;
    double own = 0.0, root_energy = 0.0;
    for (int k = 0; k < count; ++k) {
      own += w * rows[k]->relative_error[ch];
      root_energy += w * std::sqrt(rows[k]->total_energy[ch]);
    }
    out.relative_error[ch] = out.stored_error[ch] = spread[c] + own + recull;
    out.total_energy[ch] = root_energy * root_energy;  // Σ T² of the mean row, from the neighbours' (sample domain)
    out.kept_energy[ch] = kept_energy[c];
  }
  release();
  return true;
}

// The culled rows of a skipping run before they are stored: rows[i] for every row of the shard [begin, end) (the
// others empty), and per row of the view set where it came from.
struct CulledTransport {
  std::size_t begin = 0, end = 0, gather_count = 0, haar_size = 0;
  std::vector<CulledRow> rows;
  std::vector<std::uint8_t> source;
  TransportStats stats;
  // The rows' common fields: sizes, the shard, its row sources and the statistics (pairs as compute_transport
  // counts them: the pairs the rows stand for).
  TransportRows shell() const {
    TransportRows out;
    out.gather_count = gather_count;
    out.haar_size = haar_size;
    out.row_begin = begin;
    out.row_source.assign(source.begin() + std::ptrdiff_t(begin), source.begin() + std::ptrdiff_t(end));
    out.stats = stats;
    out.stats.pairs = std::uint64_t(end - begin) * gather_count;
    return out;
  }
};

CulledTransport compute_culled_transport(const SceneFrame& frame, const ViewSet& views, const GatherSet& g,
                                         const TransportOptions& o, const SkipOptions& skip, SkipStats& stats) {
  std::size_t n = views.samples.size();
  std::size_t begin = std::min(o.row_begin, n), end = std::min(o.row_end, n);
  if (begin > end) throw UsageError("--rows: the first row is past the last");
  std::size_t m = g.size(), haar = haar_size(m);
  auto w = std::uint32_t(views.width);
  std::vector<std::int8_t> level(n);
  for (std::size_t i = 0; i < n; ++i)
    level[i] = std::int8_t(lattice_level(views.samples[i].pixel % w, views.samples[i].pixel / w, skip.levels));
  // Which rows exist and where they come from: the shard's rows, then, finest level first, the neighbours every
  // needed candidate would be interpolated from (whether or not it will be).
  std::vector<Neighbours> neighbours(n);
  std::vector<char> needed(n, 0);
  std::fill(needed.begin() + std::ptrdiff_t(begin), needed.begin() + std::ptrdiff_t(end), 1);
  for (int l = 0; l < skip.levels; ++l)
    for (std::size_t i = 0; i < n; ++i) {
      if (!needed[i] || level[i] != l) continue;
      neighbours[i] = lattice_neighbours(views, i, l, skip);
      for (int k = 0; k < neighbours[i].count; ++k) needed[neighbours[i].sample[std::size_t(k)]] = 1;
    }
  CullOptions cull;
  cull.keep = o.keep;
  cull.max_error = o.max_error;
  std::vector<CulledRow> rows(n);
  std::vector<std::uint8_t> source(n, std::uint8_t(RowSource::kComputed));
  TransportStats traced;
  PerThread<Scratch> scratch([&] { return Scratch(haar); });
  std::optional<GatherClusters> tree;
  ClusterVisibility visibility;
  if (skip.cluster_ratio > 0.0) {
    tree.emplace(g);
    visibility.clusters = &*tree;
    visibility.size_ratio = skip.cluster_ratio * skip.error;
    visibility.probes = skip.cluster_probes;
    visibility.min_samples = skip.cluster_min_samples;
  }
  std::vector<ClusterCounts> cluster_counts;
  for (int l = skip.levels; l >= 0; --l) {
    std::vector<std::size_t> candidates;
    for (std::size_t i = 0; i < n; ++i)
      if (needed[i] && level[i] == l) candidates.push_back(i);
    std::vector<char> interpolated(candidates.size(), 0);
    parallel_chunks(candidates.size(), 64, [&](std::size_t c0, std::size_t c1) {
      Scratch& s = scratch.local();
      for (std::size_t c = c0; c < c1; ++c) {
        const Neighbours& nb = neighbours[candidates[c]];
        if (nb.count == 0) continue;
        const CulledRow* from[4];
        for (int k = 0; k < nb.count; ++k) from[k] = &rows[nb.sample[std::size_t(k)]];
        interpolated[c] = interpolate_row(from, nb.count, skip.error, skip.coarse, cull, s, rows[candidates[c]]);
      }
    });
    std::vector<std::size_t> compute;
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      std::size_t i = candidates[c];
      if (interpolated[c]) {
        source[i] = std::uint8_t(RowSource::kInterpolated);
        if (i >= begin && i < end) ++stats.interpolated;
      } else {
        compute.push_back(i);
        if (l < skip.levels) ++(neighbours[i].count == 0 ? stats.refused_geometry : stats.refused_agreement);
      }
    }
    std::vector<CulledRow> computed(compute.size());
    cluster_counts.assign(visibility.clusters ? compute.size() : 0, ClusterCounts{});
    compute_culled_rows(frame, views, g, compute, cull, computed, traced, visibility.clusters ? &visibility : nullptr,
                        cluster_counts, o.near_field);
    for (std::size_t k = 0; k < compute.size(); ++k) rows[compute[k]] = std::move(computed[k]);
    for (std::size_t k = 0; k < cluster_counts.size(); ++k)
      if (compute[k] >= begin && compute[k] < end) stats.clusters += cluster_counts[k];
    stats.computed += compute.size();
  }
  // Rows outside the shard were only neighbours: free them before the output is assembled.
  for (std::size_t i = 0; i < n; ++i)
    if (i < begin || i >= end) rows[i] = CulledRow{};
  CulledTransport out;
  out.begin = begin, out.end = end, out.gather_count = m, out.haar_size = haar;
  out.rows = std::move(rows);
  out.source = std::move(source);
  out.stats = traced;
  return out;
}

}  // namespace

TransportRows compute_transport_skipping(const SceneFrame& frame, const ViewSet& views, const GatherSet& g,
                                         const TransportOptions& o, const SkipOptions& skip, SkipStats& stats) {
  if (skip.error <= 0.0 || skip.levels <= 0) return compute_transport(frame, views, g, o);
  CulledTransport culled = compute_culled_transport(frame, views, g, o, skip, stats);
  std::size_t begin = culled.begin, end = culled.end;
  std::vector<CulledRow>& rows = culled.rows;
  // Assembled as assemble_culled_rows does, each row released as it joins. The rows are many small blocks that
  // malloc keeps for reuse; handing their pages back as they go keeps the peak near one copy of the coefficients
  // (without it, room 320x240 × 16384 peaked 0.7 GiB, 43%, above computing every row).
  TransportRows out = culled.shell();
  std::size_t total = 0;
  for (std::size_t i = begin; i < end; ++i) total += rows[i].index.size();
  out.row_offset.reserve(end - begin + 1);
  out.index.reserve(total);
  out.value.reserve(3 * total);
  for (std::size_t i = begin; i < end; ++i) {
    append_culled_row(out, rows[i]);
    if ((i - begin) % 4096 == 4095) malloc_trim(0);
  }
  rows = {};
  malloc_trim(0);
  return out;
}

SkippedTransport compute_transport_skipping(const SceneFrame& frame, const ViewSet& views, const GatherSet& g,
                                            const TransportOptions& o, const SkipOptions& skip, SkipStats& stats,
                                            const std::optional<PackOptions>& pack) {
  SkippedTransport out;
  if (!pack || haar_size(g.size()) > kPackedMaxHaarSize) {
    out.rows = compute_transport_skipping(frame, views, g, o, skip, stats);
    return out;
  }
  if (skip.error <= 0.0 || skip.levels <= 0) {
    out.rows = compute_transport(frame, views, g, o);
    out.packed = pack_rows(out.rows, *pack);
    out.rows.index = {}, out.rows.value = {};
    return out;
  }
  CulledTransport culled = compute_culled_transport(frame, views, g, o, skip, stats);
  std::size_t begin = culled.begin, rows = culled.end - culled.begin;
  out.rows = culled.shell();
  out.rows.row_error.resize(3 * rows);
  out.rows.row_energy.resize(3 * rows);
  for (std::size_t r = 0; r < rows; ++r) {
    const CulledRow& c = culled.rows[begin + r];
    for (std::size_t ch = 0; ch < 3; ++ch) {
      out.rows.row_error[3 * r + ch] = float(c.relative_error[ch]);
      out.rows.row_energy[3 * r + ch] = float(c.total_energy[ch]);
    }
  }
  // Straight from the culled rows, each freed once packed (the coefficients are still held about once).
  PackedRows packed = pack_rows(culled.haar_size, rows, [&](std::size_t r) {
    const CulledRow& c = culled.rows[begin + r];
    return RowCoefficients{c.index.data(), c.value.data(), c.index.size()};
  }, [&](std::size_t r) { culled.rows[begin + r] = CulledRow{}; }, *pack);
  culled.rows = {};
  packed.gather_count = out.rows.gather_count;
  packed.row_begin = out.rows.row_begin;
  packed.row_error = std::vector<float>(out.rows.row_error);
  packed.row_energy = std::vector<float>(out.rows.row_energy);
  packed.row_source = std::vector<std::uint8_t>(out.rows.row_source);
  out.rows.row_offset.assign(packed.row_offset.begin(), packed.row_offset.end());
  out.packed = std::move(packed);
  return out;
}

}  // namespace icheat
