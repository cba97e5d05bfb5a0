// The gather-to-gather transfer, traced in tiles of 16 receivers and culled row by row.
#include "relight/gather_transfer.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <span>

#include "core/cli.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/error.h"
#include "core/stopwatch.h"
#include "io/container.h"
#include "wavelet/haar.h"

namespace icheat {

TransportRows compute_gather_transfer(const SceneFrame& frame, const GatherSet& g, std::size_t keep) {
  std::size_t m = g.size();
  std::size_t tiles = (m + 15) / 16;
  std::vector<CulledRow> culled(m);
  CullOptions cull;
  cull.keep = keep;
  Progress progress("gather-to-gather transfer", m);
  // Receivers in tiles of 16 consecutive gather samples: neighbours in the cluster order, so the 16 rays to one
  // sender are coherent (DESIGN §9).
  struct Worker {  // per thread, not per tile: gather_transfer_rows writes every entry
    RowCompressor compressor;
    std::vector<double> dense;
  };
  PerThread<Worker> workers([&] { return Worker{RowCompressor(m, 3), std::vector<double>(16 * 3 * m)}; });
  parallel_chunks(tiles, 1, [&](std::size_t t0, std::size_t t1) {
    RowCompressor& compressor = workers.local().compressor;
    std::vector<double>& dense = workers.local().dense;
    for (std::size_t t = t0; t < t1; ++t) {
      std::size_t first = 16 * t;
      int count = int(std::min<std::size_t>(16, m - first));
      gather_transfer_rows(frame, g, first, count, dense.data());
      for (int a = 0; a < count; ++a) {
        double* row = dense.data() + std::size_t(a) * 3 * m;
        const double* channels[3] = {row, row + m, row + 2 * m};
        compressor.compress(channels, cull, culled[first + std::size_t(a)]);
      }
      progress.advance(std::uint64_t(count));
    }
  });
  progress.finish();
  return assemble_culled_rows(culled, m, haar_size(m));
}

void write_gather_transfer_file(const std::string& path, const TransportRows& f, const nlohmann::json& key) {
  ContainerWriter w("gather_transfer", {{"key", key}, {"gather_count", f.gather_count}, {"haar_size", f.haar_size}});
  w.add_borrowed("row_offset", std::span<const std::uint64_t>(f.row_offset));
  w.add_borrowed("coef_index", std::span<const std::uint32_t>(f.index));
  w.add_borrowed("coef_value", std::span<const float>(f.value), {f.index.size(), 3});
  w.add("row_error", f.row_error, {f.rows(), 3});
  w.add("row_energy", f.row_energy, {f.rows(), 3});
  w.write(path);
}

std::optional<TransportRows> read_gather_transfer_file(const std::string& path, const nlohmann::json& key) {
  if (!std::filesystem::exists(path)) return std::nullopt;
  Container c = Container::open(path, "gather_transfer");
  if (c.header_field("key") != key) return std::nullopt;
  TransportRows f;
  f.gather_count = c.header_field("gather_count").get<std::size_t>();
  f.haar_size = c.header_field("haar_size").get<std::size_t>();
  if (f.haar_size != haar_size(f.gather_count))
    throw InputError(path, "its header's haar_size is not the basis of its gather_count " + std::to_string(f.gather_count));
  read_float_rows(c, read_row_sections(c, f.gather_count), f);
  return f;
}

nlohmann::json gather_transfer_key(const std::string& scene_hash, const std::string& gather_hash, double time,
                                   std::size_t keep) {
  return {{"scene_hash", scene_hash}, {"gather_hash", gather_hash}, {"time", time}, {"bounce_keep", keep},
          {"version", toolchain_version()}};
}

GatherBounces::GatherBounces(TransportRows transfer, bool compact) : transfer_(std::move(transfer)) {
  if (compact && transfer_.haar_size <= kCompactMaxHaarSize) compact_ = compact_rows(transfer_);
}

GatherBounces::GatherBounces(const SceneFrame& frame, const GatherSet& gather, std::size_t keep, bool compact) {
  auto start = Clock::now();
  transfer_ = compute_gather_transfer(frame, gather, keep);
  if (compact && transfer_.haar_size <= kCompactMaxHaarSize) compact_ = compact_rows(transfer_);
  seconds_ = seconds_since(start);
}

GatherBounces GatherBounces::cached(const SceneFrame& frame, const GatherSet& gather, std::size_t keep, bool compact,
                                    const std::string& cache, const nlohmann::json& key) {
  if (!cache.empty())
    if (std::optional<TransportRows> rows = read_gather_transfer_file(cache, key))
      return GatherBounces(std::move(*rows), compact);
  GatherBounces computed(frame, gather, keep, compact);
  if (!cache.empty()) write_gather_transfer_file(cache, computed.transfer(), key);
  return computed;
}

GatherBounces::Result GatherBounces::iterate(const std::vector<glm::vec3>& direct, int bounces) const {
  Result r;
  r.b = direct;
  std::size_t m = direct.size();
  int limit = bounces < 0 ? kMaxBounces : bounces;
  for (int k = 0; k < limit; ++k) {
    auto w = pack_coefficients(gather_vector_coefficients(r.b, transfer_.haar_size));
    auto fb = compact_ ? sparse_product(*compact_, w) : sparse_product(transfer_, w);
    double change = 0, total = 0;
    for (std::size_t j = 0; j < m; ++j) {
      glm::vec3 next = direct[j] + fb[j];
      for (int c = 0; c < 3; ++c) {
        change += std::abs(double(next[c]) - double(r.b[j][c]));
        total += std::abs(double(next[c]));
      }
      r.b[j] = next;
    }
    r.coefficients_read += transfer_.index.size();
    r.bounces = k + 1;
    if (bounces < 0 && change <= kBounceTolerance * total) break;
  }
  return r;
}

}  // namespace icheat
