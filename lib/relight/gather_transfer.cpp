// The gather-to-gather transfer, traced in tiles of 16 receivers and culled row by row.
#include "relight/gather_transfer.h"

#include <algorithm>
#include <cmath>

#include "core/math.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "wavelet/haar.h"

namespace icheat {
TransportRows compute_gather_transfer(const SceneFrame& frame, const GatherSet& g, std::size_t keep) {
  std::size_t m = g.size();
  std::size_t tiles = (m + 15) / 16;
  std::vector<CulledRow> culled(m);
  CullOptions cull;
  cull.keep = keep;
  double r_min2 = g.r_min * g.r_min;
  constexpr double kInvPi = 1.0 / kPiD;
  Progress progress("gather-to-gather transfer", m);
  // Receivers in tiles of 16 consecutive gather samples: neighbours in the cluster order, so the 16 rays to one
  // sender are coherent (DESIGN §9).
  struct Worker {  // per thread, not per tile (cleared per tile below)
    RowCompressor compressor;
    std::vector<double> dense;
  };
  PerThread<Worker> workers([&] { return Worker{RowCompressor(m, 3), std::vector<double>(16 * 3 * m)}; });
  parallel_chunks(tiles, 1, [&](std::size_t t0, std::size_t t1) {
    RowCompressor& compressor = workers.local().compressor;
    std::vector<double>& dense = workers.local().dense;
    ShadowPacket16 packet;
    glm::dvec3 value[16];
    for (std::size_t t = t0; t < t1; ++t) {
      std::size_t first = 16 * t;
      int count = int(std::min<std::size_t>(16, m - first));
      std::fill(dense.begin(), dense.end(), 0.0);
      auto store = [&](int a, std::size_t l, glm::dvec3 v) {
        double* row = dense.data() + std::size_t(a) * 3 * m;
        row[l] = v.x;
        row[m + l] = v.y;
        row[2 * m + l] = v.z;
      };
      for (std::size_t l = 0; l < m; ++l) {
        int active = 0;
        for (int a = 0; a < 16; ++a) {
          packet.valid[a] = 0;
          if (a >= count) continue;
          std::size_t j = first + std::size_t(a);
          glm::vec3 d = g.position[l] - g.position[j];
          float r2 = glm::dot(d, d);
          if (!(r2 > 0.0f)) continue;
          glm::vec3 wi = d / std::sqrt(r2);
          float cos_j = glm::dot(g.normal[j], wi), cos_l = -glm::dot(g.normal[l], wi);
          if (cos_j <= 0.0f || cos_l <= 0.0f) continue;  // B(g) leaves and arrives at front faces
          glm::vec3 albedo = g.reflectance[j].at(cos_j);
          if (albedo == glm::vec3(0.0f)) continue;
          value[a] = glm::dvec3(albedo) * (kInvPi * double(cos_j) * double(cos_l) * double(g.area[l]) /
                                           std::max(double(r2), r_min2));
          glm::vec3 origin, direction;
          float length;
          if (!frame.visibility_segment(g.position[j], g.normal[j], g.position[l], g.normal[l], origin, direction,
                                        length)) {
            store(a, l, value[a]);
            continue;
          }
          packet.set(a, origin, direction, length);
          ++active;
        }
        if (!active) continue;
        frame.occluded16(packet);
        for (int a = 0; a < count; ++a)
          if (packet.valid[a] && !packet.occluded[a]) store(a, l, value[a]);
      }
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

}  // namespace icheat
