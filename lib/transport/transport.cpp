// Transport rows: evaluation, wavelet compression, products and file sections.
#include "transport/transport.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <stdexcept>

#include "core/error.h"
#include "core/math.h"
#include "core/vector_clones.h"
#include "core/hash.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rng.h"
#include "sampling/gather_columns.h"
#include "shading/bsdf_sampling.h"
#include "io/container.h"
#include "transport/packed_rows.h"
#include "shading/lighting.h"
#include "transport/cluster_visibility.h"
#include "wavelet/haar.h"

namespace icheat {
namespace {

using Clock = std::chrono::steady_clock;

struct RowCounters {
  std::uint64_t rays = 0, visible = 0;
};

}  // namespace

namespace {

constexpr int kLanes = 16;
constexpr float kInvPi = 0.318309886183790671f;

// Up to 16 receivers (view samples) in structure-of-arrays form. T's per-pair terms are
// evaluated for all lanes at once in branch-free code the compiler vectorises; lanes past
// `count` have n_dot_o = −1 and never contribute. The arithmetic is Bsdf::eval and the
// geometric term of DESIGN §3, term for term.
struct ReceiverLanes {
  bool any_specular = false;
  alignas(64) float px[kLanes], py[kLanes], pz[kLanes];     // position
  alignas(64) float nx[kLanes], ny[kLanes], nz[kLanes];     // shading normal
  alignas(64) float gx[kLanes], gy[kLanes], gz[kLanes];     // geometric normal
  alignas(64) float wx[kLanes], wy[kLanes], wz[kLanes];     // direction to the eye
  alignas(64) float n_dot_o[kLanes];
  alignas(64) float kd[3][kLanes];                          // diffuse_color / π
  alignas(64) float f0d[3][kLanes], f0m[3][kLanes];         // dielectric (×specular weight) and metal F0
  alignas(64) float spec_weight[kLanes], metallic[kLanes], alpha2[kLanes], g1_o[kLanes];

  ReceiverLanes() {
    for (int a = 0; a < kLanes; ++a) {
      px[a] = py[a] = pz[a] = nx[a] = ny[a] = gx[a] = gy[a] = wx[a] = wy[a] = 0.0f;
      nz[a] = gz[a] = wz[a] = 1.0f;
      n_dot_o[a] = -1.0f;
      for (int c = 0; c < 3; ++c) kd[c][a] = f0d[c][a] = f0m[c][a] = 0.0f;
      spec_weight[a] = metallic[a] = g1_o[a] = 0.0f;
      alpha2[a] = 1.0f;
    }
  }

  void set(int a, const ShadingPoint& p) {
    px[a] = p.surface.position.x, py[a] = p.surface.position.y, pz[a] = p.surface.position.z;
    nx[a] = p.n.x, ny[a] = p.n.y, nz[a] = p.n.z;
    gx[a] = p.ng.x, gy[a] = p.ng.y, gz[a] = p.ng.z;
    wx[a] = p.wo.x, wy[a] = p.wo.y, wz[a] = p.wo.z;
    const Bsdf& b = p.bsdf;
    n_dot_o[a] = glm::dot(p.n, p.wo);
    for (int c = 0; c < 3; ++c) kd[c][a] = b.diffuse_color[c] * kInvPi;
    if (b.has_specular()) {
      any_specular = true;
      for (int c = 0; c < 3; ++c) f0d[c][a] = b.f0_dielectric[c], f0m[c][a] = b.f0_metal[c];
      spec_weight[a] = b.specular_weight;
      metallic[a] = b.metallic;
      alpha2[a] = b.alpha * b.alpha;
      g1_o[a] = smith_g1(n_dot_o[a], b.alpha);
    }
  }

  // Gather sample j as a receiver, on its reflecting side: a white Lambertian f_r = 1/π (the caller scales each pair
  // by the sample's own lobe). GatherSet keeps one normal, the shading normal, so it also stands for the geometric.
  void set_gather(int a, const GatherSet& g, std::size_t j) {
    glm::vec3 p = g.position[j], n = g.normal[j];
    px[a] = p.x, py[a] = p.y, pz[a] = p.z;
    nx[a] = gx[a] = wx[a] = n.x;
    ny[a] = gy[a] = wy[a] = n.y;
    nz[a] = gz[a] = wz[a] = n.z;
    n_dot_o[a] = 1.0f;
    for (int c = 0; c < 3; ++c) kd[c][a] = kInvPi;
  }
};

// Gather sample j as the kernel reads it.
struct GatherPoint {
  float x, y, z, nx, ny, nz, area;
};

inline GatherPoint gather_point(const GatherSet& g, std::size_t j) {
  return {g.position[j].x, g.position[j].y, g.position[j].z, g.normal[j].x, g.normal[j].y, g.normal[j].z, g.area[j]};
}

// Per lane: T_c (RGB, unoccluded), whether the pair can contribute, the distance and the
// direction to the gather sample.
struct PairLanes {
  alignas(64) float t[3][kLanes];
  alignas(64) float r[kLanes], dx[kLanes], dy[kLanes], dz[kLanes];
  alignas(64) int valid[kLanes];
};

// The single definition of T (DESIGN §3) for one gather sample against every lane.
// Branch-free (selects only) so that it vectorises; the clamps of tiny denominators to
// 1e-30 only matter on lanes that are then masked out.
template <bool kSpecular>
inline void pair_lanes(const ReceiverLanes& L, const GatherPoint& q, float r_min2, float cut2, PairLanes& out) {
#pragma omp simd
  for (int a = 0; a < kLanes; ++a) {
    float dx = q.x - L.px[a], dy = q.y - L.py[a], dz = q.z - L.pz[a];
    float r2 = dx * dx + dy * dy + dz * dz;
    float r = std::sqrt(r2);
    float inv_r = 1.0f / std::max(r, 1e-30f);  // r = 0: a gather sample exactly at the view sample, masked below
    dx *= inv_r, dy *= inv_r, dz *= inv_r;
    float cos_i = L.nx[a] * dx + L.ny[a] * dy + L.nz[a] * dz;
    float cos_g = L.gx[a] * dx + L.gy[a] * dy + L.gz[a] * dz;
    float cos_j = -(q.nx * dx + q.ny * dy + q.nz * dz);  // B(g) leaves the gather sample's reflecting side
    float geometric = cos_i * cos_j * q.area / std::max(r2, r_min2);  // 1/r² bounded at r_min
    float fr = L.kd[0][a], fg = L.kd[1][a], fb = L.kd[2][a];
    if constexpr (kSpecular) {
      float hx = L.wx[a] + dx, hy = L.wy[a] + dy, hz = L.wz[a] + dz;
      float inv_hl = 1.0f / std::max(std::sqrt(hx * hx + hy * hy + hz * hz), 1e-30f);
      hx *= inv_hl, hy *= inv_hl, hz *= inv_hl;
      float v_dot_h = std::max(L.wx[a] * hx + L.wy[a] * hy + L.wz[a] * hz, 0.0f);
      float n_dot_h = L.nx[a] * hx + L.ny[a] * hy + L.nz[a] * hz;
      float a2 = L.alpha2[a];
      float dd = n_dot_h * n_dot_h * (a2 - 1.0f) + 1.0f;
      float ggx = n_dot_h > 0.0f ? a2 / (kPi * dd * dd) : 0.0f;
      float ci = std::max(cos_i, 1e-30f);
      float g1_i = 2.0f * ci / (ci + std::sqrt(a2 + (1.0f - a2) * ci * ci));
      float no = std::max(L.n_dot_o[a], 1e-30f);
      float spec = ggx * L.g1_o[a] * g1_i / (4.0f * no * ci);
      float m = std::min(std::max(1.0f - v_dot_h, 0.0f), 1.0f);
      float m5 = m * m * m * m * m;
      float sw = L.spec_weight[a], mt = L.metallic[a];
      auto layer = [&](float kd, float f0d, float f0m) {
        float fd = sw * (f0d + (1.0f - f0d) * m5);
        float fm = f0m + (1.0f - f0m) * m5;
        return kd * (1.0f - fd) + ((1.0f - mt) * fd + mt * fm) * spec;
      };
      fr = layer(fr, L.f0d[0][a], L.f0m[0][a]);
      fg = layer(fg, L.f0d[1][a], L.f0m[1][a]);
      fb = layer(fb, L.f0d[2][a], L.f0m[2][a]);
    }
    bool ok = (r2 > 0.0f) & (r2 >= cut2) & (cos_i > 0.0f) & (cos_g > 0.0f) & (cos_j > 0.0f) & (L.n_dot_o[a] > 0.0f) &
              ((fr > 0.0f) | (fg > 0.0f) | (fb > 0.0f));
    out.valid[a] = ok ? -1 : 0;
    out.t[0][a] = ok ? fr * geometric : 0.0f;
    out.t[1][a] = ok ? fg * geometric : 0.0f;
    out.t[2][a] = ok ? fb * geometric : 0.0f;
    out.r[a] = r, out.dx[a] = dx, out.dy[a] = dy, out.dz[a] = dz;
  }
}

// One clone per vector width (core/vector_clones.h): every lane computes the same IEEE
// operations in the same order, so all clones give identical bytes.

ICHEAT_VECTOR_CLONES void specular_pair_lanes(const ReceiverLanes& L, const GatherPoint& q, float r_min2,
                                              float cut2, PairLanes& out) {
  pair_lanes<true>(L, q, r_min2, cut2, out);
}

ICHEAT_VECTOR_CLONES void diffuse_pair_lanes(const ReceiverLanes& L, const GatherPoint& q, float r_min2,
                                             float cut2, PairLanes& out) {
  pair_lanes<false>(L, q, r_min2, cut2, out);
}

// Pairs closer than sqrt(cut2) do not contribute (the near field, integrated by rays instead); the others have 1/r²
// bounded at r_min.
inline void pair_lanes(const ReceiverLanes& L, const GatherPoint& q, float r_min2, float cut2, PairLanes& out) {
  if (L.any_specular)
    specular_pair_lanes(L, q, r_min2, cut2, out);
  else
    diffuse_pair_lanes(L, q, r_min2, cut2, out);
}

}  // namespace

bool unoccluded_pair_transport(const ShadingPoint& p, const GatherSet& g, std::size_t j, glm::dvec3& t, float& r,
                               glm::vec3& wi) {
  ReceiverLanes lanes;
  lanes.set(0, p);
  PairLanes out;
  pair_lanes(lanes, gather_point(g, j), float(g.r_min * g.r_min), 0.0f, out);
  if (!out.valid[0]) return false;
  t = glm::dvec3(out.t[0][0], out.t[1][0], out.t[2][0]);
  r = out.r[0];
  wi = {out.dx[0], out.dy[0], out.dz[0]};
  return true;
}

namespace {

// A packet whose lanes start at the receivers, each offset along its geometric normal by
// eps (SceneFrame::visibility_segment's offset); directions and lengths are the caller's.
ShadowPacket16 lane_origins(const ReceiverLanes& lanes, int count, float eps) {
  ShadowPacket16 packet;
  for (int a = 0; a < count; ++a) {
    packet.ox[a] = lanes.px[a] + lanes.gx[a] * eps;
    packet.oy[a] = lanes.py[a] + lanes.gy[a] * eps;
    packet.oz[a] = lanes.pz[a] + lanes.gz[a] * eps;
  }
  return packet;
}

// T_c(i, j) for up to 16 view samples (a tile of neighbouring pixels) against every
// gather sample. Pairs that cannot contribute (either end facing away, zero BRDF) are
// skipped before any ray; the rest of one gather sample's column is traced as one
// coherent 16-ray packet (shared end point), DESIGN §9. The visibility segment is
// SceneFrame::visibility_segment's: each end offset along its normal to the side the
// segment leaves from, which for a contributing pair is the side each end is shaded on.
// sink(lane, j, t) receives every pair of lanes [0, count) in increasing j, t = 0 for
// those that do not contribute or are occluded: the caller's dense rows need no clearing
// (zeroing 16 rows of 3·m doubles per tile was 8% of the run).
template <class Sink>
void evaluate_lanes(const SceneFrame& frame, const ReceiverLanes& lanes, int count, const GatherSet& g, float cut2,
                    RowCounters& counters, const Sink& sink) {
  const float eps = 1e-5f * frame.scene_scale;
  const float r_min2 = float(g.r_min * g.r_min);
  ShadowPacket16 packet = lane_origins(lanes, count, eps);
  PairLanes pairs;
  for (std::size_t j = 0; j < g.size(); ++j) {
    GatherPoint q = gather_point(g, j);
    pair_lanes(lanes, q, r_min2, cut2, pairs);
    float bx = q.x + q.nx * eps, by = q.y + q.ny * eps, bz = q.z + q.nz * eps;
    int any = 0, rays = 0;
    alignas(64) int touching[kLanes];
#pragma omp simd reduction(| : any) reduction(+ : rays)
    for (int a = 0; a < kLanes; ++a) {
      float sx = bx - packet.ox[a], sy = by - packet.oy[a], sz = bz - packet.oz[a];
      float len = std::sqrt(sx * sx + sy * sy + sz * sz);
      bool ray = (pairs.valid[a] != 0) & (len > 2.0f * eps);  // touching points: nothing fits between them
      float inv = 1.0f / std::max(len, 1e-30f);
      packet.dx[a] = sx * inv, packet.dy[a] = sy * inv, packet.dz[a] = ray ? sz * inv : 1.0f;
      packet.tmax[a] = ray ? len - eps : 0.0f;
      packet.valid[a] = ray ? -1 : 0;
      touching[a] = (pairs.valid[a] != 0) & !ray;
      any |= pairs.valid[a];
      rays += ray ? 1 : 0;
    }
    if (!any) {
      for (int a = 0; a < count; ++a) sink(a, j, 0.0f, 0.0f, 0.0f);
      continue;
    }
    if (rays) {
      counters.rays += std::uint64_t(rays);
      frame.occluded16(packet);
    }
    for (int a = 0; a < count; ++a) {
      bool unblocked = pairs.valid[a] && (touching[a] || !packet.occluded[a]);
      counters.visible += pairs.valid[a] && !touching[a] && !packet.occluded[a];
      if (unblocked)
        sink(a, j, pairs.t[0][a], pairs.t[1][a], pairs.t[2][a]);
      else
        sink(a, j, 0.0f, 0.0f, 0.0f);
    }
  }
}

// Cluster visibility (transport/cluster_visibility.h) for one tile of lanes. Every decision is made per lane, from
// that lane's receiver and rays alone, so a row does not depend on the receivers traced beside it; the lanes share
// the traversal and their probes share packets.
constexpr std::uint8_t kTrace = 0, kVisible = 1, kHidden = 2;

struct ClusterScratch {
  std::vector<std::uint8_t> state;  // per gather sample 16 lanes: trace, visible or hidden (or never contributes)
  std::vector<std::pair<std::uint32_t, std::uint32_t>> stack;  // (node, lane mask)
};

// The segment of a pair as evaluate_lanes traces it: from the lane's offset origin to the offset gather sample.
struct Segment {
  alignas(64) int ray[kLanes];
  alignas(64) int touching[kLanes];
};

inline void pair_segments(const ShadowPacket16& origins, const PairLanes& pairs, const GatherPoint& q, float eps,
                          unsigned mask, ShadowPacket16& packet, Segment& seg) {
  float bx = q.x + q.nx * eps, by = q.y + q.ny * eps, bz = q.z + q.nz * eps;
  for (int a = 0; a < kLanes; ++a) {
    float sx = bx - origins.ox[a], sy = by - origins.oy[a], sz = bz - origins.oz[a];
    float len = std::sqrt(sx * sx + sy * sy + sz * sz);
    bool on = (mask >> a) & 1u;
    bool ray = on & (pairs.valid[a] != 0) & (len > 2.0f * eps);
    float inv = 1.0f / std::max(len, 1e-30f);
    packet.dx[a] = sx * inv, packet.dy[a] = sy * inv, packet.dz[a] = ray ? sz * inv : 1.0f;
    packet.tmax[a] = ray ? len - eps : 0.0f;
    packet.valid[a] = ray ? -1 : 0;
    seg.ray[a] = ray;
    seg.touching[a] = on & (pairs.valid[a] != 0) & !ray;
  }
}

// Fills s.state: for each lane, the clusters its probes decided, every other sample left to be traced.
void decide_clusters(const SceneFrame& frame, const ReceiverLanes& lanes, int count, const GatherSet& g,
                     const ClusterVisibility& cv, const ShadowPacket16& origins, float eps, float r_min2,
                     float cut2, ClusterScratch& s, RowCounters& counters, ClusterCounts* lane_counts) {
  const GatherClusters& tree = *cv.clusters;
  std::size_t m = g.size();
  unsigned live = 0;
  for (int a = 0; a < count; ++a)
    if (lanes.n_dot_o[a] > 0.0f) live |= 1u << a;
  alignas(16) std::uint8_t pattern[kLanes];
  for (int a = 0; a < kLanes; ++a) pattern[a] = (live >> a) & 1u ? kTrace : kHidden;
  s.state.resize(kLanes * m);
  for (std::size_t j = 0; j < m; ++j) std::memcpy(&s.state[kLanes * j], pattern, kLanes);
  s.stack.clear();
  if (live) s.stack.push_back({1u, live});
  const float ratio2 = float(cv.size_ratio * cv.size_ratio);
  ShadowPacket16 packet = origins;
  PairLanes pairs;
  Segment seg;
  while (!s.stack.empty()) {
    auto [node, mask] = s.stack.back();
    s.stack.pop_back();
    std::size_t first, last;
    tree.range(node, first, last);
    if (last - first < cv.min_samples) continue;
    glm::vec3 c = tree.center[node];
    float rad2 = tree.radius[node] * tree.radius[node];
    unsigned far = 0;
    for (int a = 0; a < kLanes; ++a) {
      if (!((mask >> a) & 1u)) continue;
      float dx = c.x - lanes.px[a], dy = c.y - lanes.py[a], dz = c.z - lanes.pz[a];
      if (rad2 <= ratio2 * (dx * dx + dy * dy + dz * dz)) far |= 1u << a;
    }
    unsigned split = mask & ~far;
    if (far) {
      int visible[kLanes] = {}, hidden[kLanes] = {};
      std::size_t size = last - first, probes = std::size_t(cv.probes);
      for (std::size_t k = 0; k < probes; ++k) {
        GatherPoint q = gather_point(g, first + (2 * k + 1) * size / (2 * probes));
        pair_lanes(lanes, q, r_min2, cut2, pairs);
        pair_segments(origins, pairs, q, eps, far, packet, seg);
        int rays = 0;
        for (int a = 0; a < kLanes; ++a) rays += seg.ray[a];
        if (rays) {
          frame.occluded16(packet);
          counters.rays += std::uint64_t(rays);
        }
        for (int a = 0; a < kLanes; ++a) {
          if (seg.ray[a] && lane_counts) ++lane_counts[a].probe_rays;
          visible[a] += seg.touching[a] | (seg.ray[a] & !packet.occluded[a]);
          hidden[a] += seg.ray[a] & packet.occluded[a];
        }
      }
      for (int a = 0; a < kLanes; ++a) {
        if (!((far >> a) & 1u)) continue;
        if (visible[a] + hidden[a] < 2 || (visible[a] && hidden[a])) {
          split |= 1u << a;
          continue;
        }
        std::uint8_t decided = visible[a] ? kVisible : kHidden;
        for (std::size_t j = first; j < last; ++j) s.state[kLanes * j + std::size_t(a)] = decided;
        if (lane_counts) {
          ++(visible[a] ? lane_counts[a].visible : lane_counts[a].occluded);
          lane_counts[a].pairs_decided += last - first;
        }
      }
    }
    if (split)
      for (std::uint32_t child : {2 * node + 1, 2 * node}) {
        std::size_t f, l;
        tree.range(child, f, l);
        if (l > f) s.stack.push_back({child, split});
      }
  }
}

// evaluate_lanes with visibility decided per cluster where it can be: pairs of a decided cluster take its decision
// instead of a ray, and a gather sample hidden from every lane is not evaluated at all.
template <class Sink>
void evaluate_lanes_clustered(const SceneFrame& frame, const ReceiverLanes& lanes, int count, const GatherSet& g,
                              float cut2, const ClusterVisibility& cv, ClusterScratch& scratch, RowCounters& counters,
                              ClusterCounts* lane_counts, const Sink& sink) {
  const float eps = 1e-5f * frame.scene_scale;
  const float r_min2 = float(g.r_min * g.r_min);
  const ShadowPacket16 origins = lane_origins(lanes, count, eps);
  decide_clusters(frame, lanes, count, g, cv, origins, eps, r_min2, cut2, scratch, counters, lane_counts);
  alignas(16) std::uint8_t all_hidden[kLanes];
  std::memset(all_hidden, kHidden, kLanes);
  ShadowPacket16 packet = origins;
  PairLanes pairs;
  Segment seg;
  for (std::size_t j = 0; j < g.size(); ++j) {
    const std::uint8_t* state = &scratch.state[kLanes * j];
    if (std::memcmp(state, all_hidden, kLanes) == 0) {
      for (int a = 0; a < count; ++a) sink(a, j, 0.0f, 0.0f, 0.0f);
      continue;
    }
    GatherPoint q = gather_point(g, j);
    pair_lanes(lanes, q, r_min2, cut2, pairs);
    unsigned trace = 0;
    for (int a = 0; a < kLanes; ++a) trace |= unsigned(state[a] == kTrace) << a;
    pair_segments(origins, pairs, q, eps, trace, packet, seg);
    int rays = 0;
    for (int a = 0; a < kLanes; ++a) rays += seg.ray[a];
    if (rays) {
      counters.rays += std::uint64_t(rays);
      frame.occluded16(packet);
    }
    for (int a = 0; a < count; ++a) {
      bool unblocked = pairs.valid[a] && (state[a] == kVisible || (state[a] == kTrace && (seg.touching[a] || !packet.occluded[a])));
      counters.visible += seg.ray[a] && !packet.occluded[a];
      if (unblocked)
        sink(a, j, pairs.t[0][a], pairs.t[1][a], pairs.t[2][a]);
      else
        sink(a, j, 0.0f, 0.0f, 0.0f);
    }
  }
}

// The same for view samples: their receivers are shaded on the side they are seen from.
}  // namespace

double near_field_radius(const GatherSet& g, const NearField& near) { return near.radius * g.r_min; }

void add_near_field(const SceneFrame& frame, const ShadingPoint& p, std::uint32_t pixel, const GatherSet& g,
                    const NearField& near, const GatherColumns& columns, double* row) {
  const int rays = near.rays;
  double rc = near_field_radius(g, near);
  if (rc <= 0.0 || rays <= 0 || !(glm::dot(p.n, p.wo) > 0.0f)) return;
  std::size_t m = g.size();
  const float rc2 = float(rc * rc);
  const float eps = 1e-5f * frame.scene_scale;
  const glm::vec3 x = p.surface.position, origin = x + p.ng * eps;
  const double weight = 1.0 / double(rays);
  Rng rng(kNearFieldSeed, pixel);
  for (int k = 0; k < rays; ++k) {
    float u_lobe = rng.next_float(), u1 = (float(k) + rng.next_float()) / float(rays), u2 = rng.next_float();
    BsdfSample s = sample_bsdf(p.bsdf, p.n, p.wo, u_lobe, std::min(u1, 0x1.fffffep-1f), u2);
    if (!(s.pdf > 0.0f) || glm::dot(s.wi, p.ng) <= 0.0f || glm::dot(s.wi, p.n) <= 0.0f) continue;
    auto hit = frame.intersect({origin, s.wi}, 0.0f, float(rc) + 2.0f * eps);
    if (!hit) continue;
    SurfacePoint y = frame.surface(hit->triangle, hit->b1, hit->b2);
    glm::vec3 d = y.position - x;
    if (!(glm::dot(d, d) < rc2)) continue;
    std::uint32_t j = columns.column(y.position, y.shading_normal);
    if (!(glm::dot(g.normal[j], s.wi) < 0.0f)) continue;  // B(g_j) leaves the side facing away: T carries none of it
    glm::dvec3 c = glm::dvec3(s.f) * (double(glm::dot(p.n, s.wi)) / double(s.pdf) * weight);
    row[j] += c.x;
    row[m + j] += c.y;
    row[2 * m + j] += c.z;
  }
}

namespace {

// The gather-column locator the near field needs, none when it is off.
std::unique_ptr<GatherColumns> near_field_columns(const GatherSet& g, const NearField& near) {
  if (near_field_radius(g, near) <= 0.0 || near.rays <= 0) return nullptr;
  return std::make_unique<GatherColumns>(g);
}

// Dense rows of a tile: lane a's channel c at rows[(3a + c)·m + j], every entry written. The far field from the gather
// samples, then each receiver's near field added (DESIGN §3); with `clusters`, the far field's visibility decided per
// cluster where it can be.
void evaluate_tile_rows(const SceneFrame& frame, const ViewSample* const* views, int count, const GatherSet& g,
                        const NearField& near, const GatherColumns* columns, RowCounters& counters, double* rows,
                        const ClusterVisibility* clusters = nullptr, ClusterScratch* scratch = nullptr,
                        ClusterCounts* lane_counts = nullptr) {
  std::size_t m = g.size();
  ShadingPoint points[kLanes];
  ReceiverLanes lanes;
  for (int a = 0; a < count; ++a) {
    points[a] = make_shading_point(frame, views[a]->surface, views[a]->wo);
    lanes.set(a, points[a]);
  }
  double rc = columns ? near_field_radius(g, near) : 0.0;
  float cut2 = float(rc * rc);
  auto sink = [&](int a, std::size_t j, float r, float gr, float b) {
    double* row = rows + std::size_t(a) * 3 * m;
    row[j] = r;
    row[m + j] = gr;
    row[2 * m + j] = b;
  };
  if (clusters)
    evaluate_lanes_clustered(frame, lanes, count, g, cut2, *clusters, *scratch, counters, lane_counts, sink);
  else
    evaluate_lanes(frame, lanes, count, g, cut2, counters, sink);
  if (rc > 0.0)
    for (int a = 0; a < count; ++a)
      add_near_field(frame, points[a], views[a]->pixel, g, near, *columns, rows + std::size_t(a) * 3 * m);
}

// Groups rows [begin, end) into tiles of up to 4×4 neighbouring pixels, in tile order.
std::vector<std::vector<std::size_t>> make_tiles(const ViewSet& views, std::size_t begin, std::size_t end) {
  int tiles_x = (views.width + 3) / 4;
  std::vector<std::pair<std::size_t, std::size_t>> keyed;  // (tile id, sample)
  for (std::size_t i = begin; i < end; ++i) {
    std::size_t x = views.samples[i].pixel % std::size_t(views.width), y = views.samples[i].pixel / std::size_t(views.width);
    keyed.push_back({(y / 4) * std::size_t(tiles_x) + x / 4, i});
  }
  std::sort(keyed.begin(), keyed.end());
  std::vector<std::vector<std::size_t>> tiles;
  for (std::size_t k = 0; k < keyed.size(); ++k) {
    if (k == 0 || keyed[k].first != keyed[k - 1].first) tiles.emplace_back();
    tiles.back().push_back(keyed[k].second);
  }
  return tiles;
}

}  // namespace

std::vector<glm::dvec3> transport_row_dense(const SceneFrame& frame, const ViewSample& view, const GatherSet& g,
                                            const NearField& near) {
  std::size_t m = g.size();
  std::vector<double> dense(3 * m);
  RowCounters counters;
  const ViewSample* one[1] = {&view};
  std::unique_ptr<GatherColumns> columns = near_field_columns(g, near);
  evaluate_tile_rows(frame, one, 1, g, near, columns.get(), counters, dense.data());
  std::vector<glm::dvec3> row(m);
  for (std::size_t j = 0; j < m; ++j) row[j] = glm::dvec3(dense[j], dense[m + j], dense[2 * m + j]);
  return row;
}

void append_culled_row(TransportRows& rows, CulledRow& row) {
  rows.index.insert(rows.index.end(), row.index.begin(), row.index.end());
  rows.value.insert(rows.value.end(), row.value.begin(), row.value.end());
  rows.row_offset.push_back(rows.index.size());
  for (int ch = 0; ch < 3; ++ch) {
    rows.row_error.push_back(float(row.relative_error[std::size_t(ch)]));
    rows.row_energy.push_back(float(row.total_energy[std::size_t(ch)]));
  }
  row = CulledRow{};
}

TransportRows assemble_culled_rows(std::vector<CulledRow>& culled, std::size_t gather_count, std::size_t haar_size) {
  TransportRows out;
  out.gather_count = gather_count;
  out.haar_size = haar_size;
  out.row_offset.reserve(culled.size() + 1);
  std::size_t total = 0;
  for (const auto& c : culled) total += c.index.size();
  out.index.reserve(total);
  out.value.reserve(3 * total);
  for (auto& c : culled) append_culled_row(out, c);
  return out;
}

void gather_transfer_rows(const SceneFrame& frame, const GatherSet& g, std::size_t first, int count, double* rows) {
  std::size_t m = g.size();
  if (count < 0 || count > kLanes || first > m || std::size_t(count) > m - first)
    throw std::invalid_argument("gather_transfer_rows: receivers outside the gather set or more than 16");
  ReceiverLanes lanes;
  for (int a = 0; a < count; ++a)
    if (g.albedo[first + std::size_t(a)] != glm::vec3(0.0f)) lanes.set_gather(a, g, first + std::size_t(a));
  RowCounters counters;
  evaluate_lanes(frame, lanes, count, g, 0.0f, counters, [&](int a, std::size_t l, float t, float, float) {
    double* row = rows + std::size_t(a) * 3 * m;
    glm::dvec3 f(0.0);
    if (t != 0.0f) {
      // T's receiver lobe was 1/π; the sample's is a_j(cosθ_j)/π.
      std::size_t j = first + std::size_t(a);
      glm::vec3 d = g.position[l] - g.position[j];
      float cos_j = glm::dot(g.normal[j], d) / glm::length(d);
      f = glm::dvec3(g.reflectance[j].at(cos_j)) * double(t);
    }
    row[l] = f.x;
    row[m + l] = f.y;
    row[2 * m + l] = f.z;
  });
}

TransportRows compute_transport(const SceneFrame& frame, const ViewSet& views, const GatherSet& g,
                                const TransportOptions& o) {
  std::size_t n = views.samples.size();
  std::size_t begin = std::min(o.row_begin, n), end = std::min(o.row_end, n);
  if (begin > end) throw UsageError("--rows: the first row is past the last");
  std::size_t rows = end - begin, m = g.size();
  TransportRows out;
  out.gather_count = m;
  out.haar_size = haar_size(m);
  out.row_begin = begin;
  std::vector<CulledRow> culled(rows);
  auto tiles = make_tiles(views, begin, end);
  std::vector<RowCounters> counters(tiles.size());
  std::vector<double> seconds_rows(tiles.size()), seconds_compress(tiles.size());
  CullOptions cull;
  cull.keep = o.keep;
  cull.max_error = o.max_error;
  // Rows join the output in row order as soon as every earlier row is done. Tiles finish nearly in order, so culled
  // rows wait only in a window of a few tile rows and are freed as they join: the coefficients are never held twice
  // (at 640x480 × 65536 they are gigabytes). With --keep the output's size is bounded up front and reserved, so it
  // never reallocates (which would hold it twice); the untouched part of the reservation is address space, not
  // memory. Bounds beyond kMaxReservationBytes (an address-space request the kernel may refuse) grow instead.
  constexpr std::size_t kMaxReservationBytes = std::size_t{16} << 30;
  out.row_offset.reserve(rows + 1);
  if (o.max_error < 0 && o.keep > 0) {
    std::size_t keep = std::min<std::size_t>(o.keep, out.haar_size);
    if (rows <= kMaxReservationBytes / 16 / keep) {
      out.index.reserve(rows * keep);
      out.value.reserve(3 * rows * keep);
    }
  }
  std::mutex output_mutex;
  std::vector<char> row_done(rows, 0);
  std::size_t next_row = 0;
  auto join_rows = [&](const std::vector<std::size_t>& tile) {
    std::lock_guard lock(output_mutex);
    for (std::size_t v : tile) row_done[v - begin] = 1;
    for (; next_row < rows && row_done[next_row]; ++next_row) {
      append_culled_row(out, culled[next_row]);
    }
  };
  std::unique_ptr<GatherColumns> columns = near_field_columns(g, o.near_field);
  Progress progress("transport rows", rows);
  // Per thread, not per tile: the dense rows are 6 MiB at m = 16384, and a fresh allocation per tile is page
  // faults on every touch.
  struct Worker {
    RowCompressor compressor;
    std::vector<double> dense;
  };
  PerThread<Worker> workers([&] { return Worker{RowCompressor(m, 3), std::vector<double>(16 * 3 * m)}; });
  parallel_chunks(tiles.size(), 1, [&](std::size_t t0, std::size_t t1) {
    Worker& worker = workers.local();
    RowCompressor& compressor = worker.compressor;
    std::vector<double>& dense = worker.dense;
    for (std::size_t t = t0; t < t1; ++t) {
      const auto& tile = tiles[t];
      int count = int(tile.size());
      auto start = Clock::now();
      const ViewSample* members[16];
      for (int a = 0; a < count; ++a) members[a] = &views.samples[tile[std::size_t(a)]];
      evaluate_tile_rows(frame, members, count, g, o.near_field, columns.get(), counters[t], dense.data());
      auto traced = Clock::now();
      for (int a = 0; a < count; ++a) {
        double* row = dense.data() + std::size_t(a) * 3 * m;
        const double* channels[3] = {row, row + m, row + 2 * m};
        compressor.compress(channels, cull, culled[tile[std::size_t(a)] - begin]);
      }
      seconds_rows[t] = std::chrono::duration<double>(traced - start).count();
      seconds_compress[t] = std::chrono::duration<double>(Clock::now() - traced).count();
      join_rows(tile);
      progress.advance(std::uint64_t(count));
    }
  });
  progress.finish();
  if (next_row != rows) throw std::logic_error("compute_transport: a row was not computed");
  for (std::size_t t = 0; t < tiles.size(); ++t) {
    out.stats.rays += counters[t].rays;
    out.stats.visible += counters[t].visible;
    out.stats.seconds_rows += seconds_rows[t];
    out.stats.seconds_compress += seconds_compress[t];
  }
  out.stats.pairs = std::uint64_t(rows) * m;
  return out;
}

void compute_culled_rows(const SceneFrame& frame, const ViewSet& views, const GatherSet& g,
                         std::span<const std::size_t> samples, const CullOptions& cull, std::span<CulledRow> out,
                         TransportStats& stats, const ClusterVisibility* clusters, std::span<ClusterCounts> counts,
                         const NearField& near) {
  if (out.size() != samples.size()) throw std::invalid_argument("compute_culled_rows: one output row per sample");
  if (clusters && counts.size() != samples.size())
    throw std::invalid_argument("compute_culled_rows: one cluster count per sample");
  std::size_t m = g.size();
  // Any subset of the view samples, in Morton order of their pixels and cut into runs of 16: on a full image these
  // are the 4×4 tiles, on a lattice of every s-th pixel its 4×4 tiles, and on scattered samples runs of near ones.
  auto morton = [](std::uint32_t x, std::uint32_t y) {
    std::uint64_t code = 0;
    for (int b = 0; b < 32; ++b) code |= (std::uint64_t(x >> b & 1) << (2 * b)) | (std::uint64_t(y >> b & 1) << (2 * b + 1));
    return code;
  };
  std::vector<std::pair<std::uint64_t, std::size_t>> keyed(samples.size());
  for (std::size_t k = 0; k < samples.size(); ++k) {
    std::uint32_t pixel = views.samples[samples[k]].pixel, w = std::uint32_t(views.width);
    keyed[k] = {morton(pixel % w, pixel / w), k};
  }
  std::sort(keyed.begin(), keyed.end());
  std::size_t tiles = (keyed.size() + kLanes - 1) / kLanes;
  std::unique_ptr<GatherColumns> columns = near_field_columns(g, near);
  std::vector<RowCounters> counters(tiles);
  std::vector<double> seconds_rows(tiles), seconds_compress(tiles);
  struct Worker {
    RowCompressor compressor;
    std::vector<double> dense;
    ClusterScratch clusters;
  };
  PerThread<Worker> workers([&] { return Worker{RowCompressor(m, 3), std::vector<double>(16 * 3 * m), {}}; });
  parallel_chunks(tiles, 1, [&](std::size_t t0, std::size_t t1) {
    Worker& worker = workers.local();
    for (std::size_t t = t0; t < t1; ++t) {
      std::size_t first = t * kLanes;
      int count = int(std::min<std::size_t>(kLanes, keyed.size() - first));
      auto start = Clock::now();
      const ViewSample* members[kLanes];
      for (int a = 0; a < count; ++a) members[a] = &views.samples[samples[keyed[first + std::size_t(a)].second]];
      if (clusters) {
        ClusterCounts lane_counts[kLanes];
        evaluate_tile_rows(frame, members, count, g, near, columns.get(), counters[t], worker.dense.data(), clusters,
                           &worker.clusters, lane_counts);
        for (int a = 0; a < count; ++a) counts[keyed[first + std::size_t(a)].second] = lane_counts[a];
      } else {
        evaluate_tile_rows(frame, members, count, g, near, columns.get(), counters[t], worker.dense.data());
      }
      auto traced = Clock::now();
      for (int a = 0; a < count; ++a) {
        double* row = worker.dense.data() + std::size_t(a) * 3 * m;
        const double* channels[3] = {row, row + m, row + 2 * m};
        worker.compressor.compress(channels, cull, out[keyed[first + std::size_t(a)].second]);
      }
      seconds_rows[t] = std::chrono::duration<double>(traced - start).count();
      seconds_compress[t] = std::chrono::duration<double>(Clock::now() - traced).count();
    }
  });
  for (std::size_t t = 0; t < tiles; ++t) {
    stats.rays += counters[t].rays;
    stats.visible += counters[t].visible;
    stats.seconds_rows += seconds_rows[t];
    stats.seconds_compress += seconds_compress[t];
  }
  stats.pairs += std::uint64_t(samples.size()) * m;
}

std::vector<glm::dvec3> gather_vector_coefficients(std::span<const glm::vec3> values, std::size_t haar_size_) {
  std::vector<glm::dvec3> out(haar_size_, glm::dvec3(0.0));
  std::vector<double> channel(haar_size_);
  for (int c = 0; c < 3; ++c) {
    std::fill(channel.begin(), channel.end(), 0.0);
    for (std::size_t j = 0; j < values.size(); ++j) channel[j] = values[j][c];
    haar_forward(channel);
    for (std::size_t k = 0; k < haar_size_; ++k) out[k][c] = channel[k];
  }
  return out;
}

std::vector<glm::vec3> multiply_rows(const TransportRows& rows, std::span<const glm::dvec3> coefficients) {
  std::vector<glm::vec3> out(rows.rows());
  parallel_chunks(rows.rows(), 256, [&](std::size_t r0, std::size_t r1) {
    for (std::size_t r = r0; r < r1; ++r) {
      glm::dvec3 sum(0.0);
      for (std::uint64_t k = rows.row_offset[r]; k < rows.row_offset[r + 1]; ++k) {
        const glm::dvec3& b = coefficients[rows.index[k]];
        sum += glm::dvec3(rows.value[3 * k], rows.value[3 * k + 1], rows.value[3 * k + 2]) * b;
      }
      out[r] = glm::vec3(sum);
    }
  });
  return out;
}

// ------------------------------------------------------------------ file I/O

namespace {

template <class T>
std::span<const float> as_floats(const std::vector<T>& v) {
  return {reinterpret_cast<const float*>(v.data()), v.size() * sizeof(T) / sizeof(float)};
}

}  // namespace

namespace {

void add_view_sections(ContainerWriter& w, const ViewSet& views) {
  std::uint64_t n = views.samples.size();
  std::vector<std::uint32_t> pixel(n), triangle(n);
  std::vector<glm::vec2> bary(n);
  std::vector<glm::vec3> position(n), wo(n);
  for (std::size_t i = 0; i < n; ++i) {
    const ViewSample& v = views.samples[i];
    pixel[i] = v.pixel;
    triangle[i] = v.surface.triangle;
    bary[i] = v.bary;
    position[i] = v.surface.position;
    wo[i] = v.wo;
  }
  w.add("view_pixel", pixel);
  w.add("view_triangle", triangle);
  w.add("view_bary", std::vector<float>(as_floats(bary).begin(), as_floats(bary).end()), {n, 2});
  w.add("view_position", std::vector<float>(as_floats(position).begin(), as_floats(position).end()), {n, 3});
  w.add("view_wo", std::vector<float>(as_floats(wo).begin(), as_floats(wo).end()), {n, 3});
}

void fill_row_header(nlohmann::json& header, const ViewSet& views, std::size_t gather_count, std::size_t haar_size,
                     std::size_t row_begin, std::size_t rows, std::uint64_t coefficients,
                     std::span<const std::uint8_t> row_source) {
  header["width"] = views.width;
  header["height"] = views.height;
  header["view_count"] = views.samples.size();
  header["gather_count"] = gather_count;
  header["haar_size"] = haar_size;
  header["rows"] = {row_begin, row_begin + rows};
  header["coefficients"] = coefficients;
  if (!row_source.empty()) {
    if (row_source.size() != rows) throw std::logic_error("write_transport_file: row_source per row");
    header["rows_interpolated"] = std::count_if(row_source.begin(), row_source.end(), [](auto s) { return s != 0; });
  }
}

}  // namespace

void write_transport_file(const std::string& path, const ViewSet& views, const TransportRows& rows,
                          nlohmann::json header, RowEncoding encoding, const PackOptions& pack) {
  if (encoding == RowEncoding::Packed && rows.haar_size <= kPackedMaxHaarSize) {
    header["row_tolerance"] = pack.tolerance;
    write_transport_file(path, views, pack_rows(rows, pack), std::move(header));
    return;
  }
  header.erase("row_encoding");
  header.erase("row_tolerance");
  fill_row_header(header, views, rows.gather_count, rows.haar_size, rows.row_begin, rows.rows(), rows.index.size(),
                  rows.row_source);
  ContainerWriter w("transport", std::move(header));
  add_view_sections(w, views);
  w.add_borrowed("row_offset", std::span<const std::uint64_t>(rows.row_offset));
  w.add_borrowed("coef_index", std::span<const std::uint32_t>(rows.index));
  w.add_borrowed("coef_value", std::span<const float>(rows.value), {rows.index.size(), 3});
  w.add("row_error", rows.row_error, {rows.rows(), 3});
  w.add("row_energy", rows.row_energy, {rows.rows(), 3});
  if (!rows.row_source.empty()) w.add("row_source", rows.row_source);
  w.write(path);
}

void write_transport_file(const std::string& path, const ViewSet& views, const PackedRows& rows,
                          nlohmann::json header) {
  fill_row_header(header, views, rows.gather_count, rows.haar_size, rows.row_begin, rows.rows(), rows.coefficients(),
                  rows.row_source.span());
  header["row_encoding"] = kPackedEncodingName;
  ContainerWriter w("transport", std::move(header));
  add_view_sections(w, views);
  std::uint64_t n = rows.rows();
  w.add_borrowed("row_offset", rows.row_offset.span());
  w.add_borrowed("coef_words", rows.words.span());
  w.add_borrowed("row_rank", rows.rank.span());
  w.add_borrowed("row_basis", rows.basis.span(), {n, 3, 3});
  w.add_borrowed("row_encode_error", rows.encode_error.span(), {n, 3});
  w.add_borrowed("row_error", rows.row_error.span(), {n, 3});
  w.add_borrowed("row_energy", rows.row_energy.span(), {n, 3});
  if (!rows.row_source.empty()) w.add_borrowed("row_source", rows.row_source.span());
  w.write(path);
}

RowSections read_row_sections(const Container& f, std::size_t rows) {
  RowSections s{f.view<std::uint64_t>("row_offset", 1), f.view<float>("row_error", 2), f.view<float>("row_energy", 2)};
  if (s.offset.size() != rows + 1 || s.offset[0] != 0 || s.error.size() != 3 * rows || s.energy.size() != 3 * rows)
    throw InputError(f.path(), "row sections disagree with the header's " + std::to_string(rows) + " rows");
  for (std::size_t k = 0; k < rows; ++k)
    if (s.offset[k + 1] < s.offset[k])
      throw InputError(f.path(), "row_offset is not monotonic at row " + std::to_string(k));
  return s;
}

void read_float_rows(const Container& f, const RowSections& sections, TransportRows& out) {
  auto index = f.view<std::uint32_t>("coef_index", 1);
  auto value = f.view<float>("coef_value", 2);
  if (sections.offset.back() != index.size() || value.size() != 3 * index.size())
    throw InputError(f.path(), "coef_index and coef_value disagree with row_offset");
  for (auto ix : index)
    if (ix >= out.haar_size)
      throw InputError(f.path(), "coefficient index " + std::to_string(ix) + " exceeds the basis size " +
                                     std::to_string(out.haar_size));
  out.row_offset.assign(sections.offset.begin(), sections.offset.end());
  out.index.assign(index.begin(), index.end());
  out.value.assign(value.begin(), value.end());
  out.row_error.assign(sections.error.begin(), sections.error.end());
  out.row_energy.assign(sections.energy.begin(), sections.energy.end());
}

TransportFile read_transport_file(const Container& f, TransportRead read) {
  TransportFile t;
  t.header = f.header();
  t.views.width = f.header_field("width").get<int>();
  t.views.height = f.header_field("height").get<int>();
  auto pixel = f.view<std::uint32_t>("view_pixel", 1);
  auto triangle = f.view<std::uint32_t>("view_triangle", 1);
  auto position = f.view<float>("view_position", 2);
  auto bary = f.view<float>("view_bary", 2);
  auto wo = f.view<float>("view_wo", 2);
  std::size_t n = pixel.size();
  if (triangle.size() != n || position.size() != 3 * n || wo.size() != 3 * n || bary.size() != 2 * n)
    throw InputError(f.path(), "view sample sections disagree in length");
  std::size_t pixels = std::size_t(t.views.width) * std::size_t(t.views.height);
  t.views.pixel_sample.assign(pixels, -1);
  t.views.samples.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (pixel[i] >= pixels) throw InputError(f.path(), "view sample " + std::to_string(i) + " lies outside the image");
    ViewSample& v = t.views.samples[i];
    v.pixel = pixel[i];
    v.surface.triangle = triangle[i];
    v.bary = {bary[2 * i], bary[2 * i + 1]};
    v.surface.position = {position[3 * i], position[3 * i + 1], position[3 * i + 2]};
    v.wo = {wo[3 * i], wo[3 * i + 1], wo[3 * i + 2]};
    t.views.pixel_sample[pixel[i]] = std::int32_t(i);
  }
  if (read == TransportRead::ViewsOnly) return t;
  auto range = f.header_field("rows").get<std::vector<std::size_t>>();
  if (range.size() != 2 || range[0] > range[1] || range[1] > n) throw InputError(f.path(), "header 'rows' is not a valid range");
  std::size_t rows = range[0] <= range[1] ? range[1] - range[0] : 0;
  auto gather_count = f.header_field("gather_count").get<std::size_t>();
  auto haar_size = f.header_field("haar_size").get<std::size_t>();
  RowSections sections = read_row_sections(f, rows);
  std::span<const std::uint64_t> offset = sections.offset;
  std::span<const float> err = sections.error, energy = sections.energy;
  std::span<const std::uint8_t> source;
  if (f.find("row_source")) {
    source = f.view<std::uint8_t>("row_source", 1);
    if (source.size() != rows) throw InputError(f.path(), "row_source disagrees with the header's row range");
  }

  if (f.find("coef_words")) {
    // The packed encoding: borrowed from the mapping, checked, and decoded to float rows only when asked to.
    if (f.header().value("row_encoding", std::string()) != kPackedEncodingName)
      throw InputError(f.path(), "has packed rows (coef_words) but its header's row_encoding is not '" +
                                     std::string(kPackedEncodingName) + "'");
    if (haar_size > kPackedMaxHaarSize)
      throw InputError(f.path(), "packed rows need a basis of at most " + std::to_string(kPackedMaxHaarSize) +
                                     ", the header says " + std::to_string(haar_size));
    auto keep = f.storage();
    PackedRows p;
    p.gather_count = gather_count;
    p.haar_size = haar_size;
    p.row_begin = range[0];
    p.row_offset = SharedArray<std::uint64_t>::borrow(offset, keep);
    p.words = SharedArray<std::uint16_t>::borrow(f.view<std::uint16_t>("coef_words", 1), keep);
    p.rank = SharedArray<std::uint8_t>::borrow(f.view<std::uint8_t>("row_rank", 1), keep);
    p.basis = SharedArray<float>::borrow(f.view<float>("row_basis", 3), keep);
    p.encode_error = SharedArray<float>::borrow(f.view<float>("row_encode_error", 2), keep);
    p.row_error = SharedArray<float>::borrow(err, keep);
    p.row_energy = SharedArray<float>::borrow(energy, keep);
    p.row_source = SharedArray<std::uint8_t>::borrow(source, keep);
    if (p.rank.size() != rows || p.basis.size() != 9 * rows || p.encode_error.size() != 3 * rows)
      throw InputError(f.path(), "packed row sections disagree with the header's row range");
    if (!p.derive_word_offsets())
      throw InputError(f.path(), "coef_words disagrees with row_offset and row_rank (a rank outside 1..3, or " +
                                     std::to_string(p.words.size()) + " words for the rows' coefficients)");
    // Indices are not checked against the basis here (a pass over every word, as long as the checksum's): the
    // packed product reads a vector padded to kPackedMaxHaarSize, where an index past M finds zeros, and decoding
    // (unpack_rows) refuses such an index.
    if (read == TransportRead::Everything) {
      try {
        t.rows = unpack_rows(p);
      } catch (const std::out_of_range& e) {
        throw InputError(f.path(), e.what());
      }
    } else {
      t.rows = TransportRows{};
      t.rows.gather_count = gather_count;
      t.rows.haar_size = haar_size;
      t.rows.row_begin = range[0];
      t.rows.row_offset.assign(offset.begin(), offset.end());
      t.rows.row_error.assign(err.begin(), err.end());
      t.rows.row_energy.assign(energy.begin(), energy.end());
      t.rows.row_source.assign(source.begin(), source.end());
    }
    t.packed = std::move(p);
    return t;
  }

  TransportRows& r = t.rows;
  r.gather_count = gather_count;
  r.haar_size = haar_size;
  r.row_begin = range[0];
  read_float_rows(f, sections, r);
  r.row_source.assign(source.begin(), source.end());
  return t;
}

TransportFile merge_transport_shards(const std::vector<Container>& shards) {
  if (shards.empty()) throw UsageError("--merge needs at least one shard");
  std::vector<TransportFile> parts;
  for (const auto& s : shards) parts.push_back(read_transport_file(s, TransportRead::Packed));
  std::vector<std::size_t> order(parts.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::sort(order.begin(), order.end(), [&](auto a, auto b) { return parts[a].rows.row_begin < parts[b].rows.row_begin; });
  // Counts of what each shard's own rows skipped add up to the single run's.
  static const char* const kSummed[] = {"cluster_decisions_visible", "cluster_decisions_hidden", "cluster_pairs_decided",
                                        "cluster_probe_rays"};
  auto identity = [](nlohmann::json h) {
    h.erase("rows");
    h.erase("coefficients");
    h.erase("rows_interpolated");
    for (const char* key : kSummed) h.erase(key);
    return h;
  };
  TransportFile out = parts[order[0]];
  std::size_t next = 0;
  std::vector<std::uint16_t> words;
  std::vector<std::uint8_t> rank;
  std::vector<float> basis, encode_error;
  out.packed.reset();
  out.rows = TransportRows{};
  out.rows.gather_count = parts[order[0]].rows.gather_count;
  out.rows.haar_size = parts[order[0]].rows.haar_size;
  for (auto k : order) {
    const TransportFile& p = parts[k];
    const std::string& name = shards[k].path();
    if (identity(p.header) != identity(parts[order[0]].header))
      throw InputError(name, "is a shard of a different run than " + shards[order[0]].path());
    if (p.rows.row_begin != next)
      throw InputError(name, "rows start at " + std::to_string(p.rows.row_begin) + ", expected " + std::to_string(next) +
                                 (p.rows.row_begin > next ? " (a gap)" : " (an overlap)"));
    if (p.packed.has_value() != parts[order[0]].packed.has_value())
      throw InputError(name, "is a shard of a different run than " + shards[order[0]].path() + " (row encoding)");
    std::uint64_t base = out.rows.row_offset.back();
    for (std::size_t r = 0; r < p.rows.rows(); ++r) out.rows.row_offset.push_back(base + p.rows.row_offset[r + 1]);
    out.rows.index.insert(out.rows.index.end(), p.rows.index.begin(), p.rows.index.end());
    out.rows.value.insert(out.rows.value.end(), p.rows.value.begin(), p.rows.value.end());
    if (p.packed) {
      words.insert(words.end(), p.packed->words.begin(), p.packed->words.end());
      rank.insert(rank.end(), p.packed->rank.begin(), p.packed->rank.end());
      basis.insert(basis.end(), p.packed->basis.begin(), p.packed->basis.end());
      encode_error.insert(encode_error.end(), p.packed->encode_error.begin(), p.packed->encode_error.end());
    }
    out.rows.row_error.insert(out.rows.row_error.end(), p.rows.row_error.begin(), p.rows.row_error.end());
    out.rows.row_energy.insert(out.rows.row_energy.end(), p.rows.row_energy.begin(), p.rows.row_energy.end());
    if (p.rows.row_source.empty() != parts[order[0]].rows.row_source.empty())
      throw InputError(name, "is a shard of a different run than " + shards[order[0]].path() + " (row_source)");
    out.rows.row_source.insert(out.rows.row_source.end(), p.rows.row_source.begin(), p.rows.row_source.end());
    next += p.rows.rows();
  }
  if (next != out.views.samples.size())
    throw InputError(shards[order.back()].path(), "shards end at row " + std::to_string(next) + " of " +
                                                      std::to_string(out.views.samples.size()));
  out.header = identity(out.header);
  for (const char* key : kSummed) {
    if (!parts[order[0]].header.contains(key)) continue;
    std::uint64_t total = 0;
    for (std::size_t k = 0; k < parts.size(); ++k) {
      if (!parts[k].header.contains(key) || !parts[k].header[key].is_number_unsigned())
        throw InputError(shards[k].path(), std::string("header '") + key + "' is missing or not a count");
      total += parts[k].header[key].get<std::uint64_t>();
    }
    out.header[key] = total;
  }
  if (parts[order[0]].packed) {
    PackedRows p;
    p.gather_count = out.rows.gather_count;
    p.haar_size = out.rows.haar_size;
    p.row_offset = out.rows.row_offset;
    p.words = std::move(words);
    p.rank = std::move(rank);
    p.basis = std::move(basis);
    p.encode_error = std::move(encode_error);
    p.row_error = out.rows.row_error;
    p.row_energy = out.rows.row_energy;
    p.row_source = out.rows.row_source;
    if (!p.derive_word_offsets()) throw std::logic_error("merge_transport_shards: packed rows disagree");
    out.packed = std::move(p);
  }
  return out;
}

}  // namespace icheat
