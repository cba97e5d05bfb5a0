// Gather set sampling, cluster ordering, evaluation at a frame, and file sections.
#include "sampling/gather.h"

#include <algorithm>
#include <bit>
#include <cstring>
#include <type_traits>
#include <cmath>
#include <mutex>
#include <numeric>
#include <optional>

#include "core/error.h"
#include "core/math.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "io/container.h"
#include "shading/bsdf_sampling.h"
#include "shading/lighting.h"

namespace icheat {
namespace {

// Shadow rays to area lights per side when choosing sides; the decision needs only the
// order of magnitude of each object's light.
constexpr int kSideEmitterSamples = 4;
// Rays per side to the surfaces a sample sees, for objects no light reaches directly.
constexpr int kSideRays = 8;
// An object is taken to be wound the other way when its fronts receive less than this
// share of what its backs receive. Correctly wound walls lit on both sides (a room's wall
// with the sun outside and a lamp inside) stay far above it.
constexpr double kFlippedObjectFraction = 0.01;

double triangle_area(const SceneFrame& f, std::uint32_t t) {
  glm::dvec3 a = f.positions[f.triangles[t].x], b = f.positions[f.triangles[t].y], c = f.positions[f.triangles[t].z];
  return 0.5 * glm::length(glm::cross(b - a, c - a));
}

void resize(GatherSet& s, std::size_t m) {
  s.triangle.resize(m);
  s.bary.resize(m);
  s.position.resize(m);
  s.normal.resize(m);
  s.area.resize(m);
  s.albedo.resize(m);
  s.emission.resize(m);
  s.node.resize(m);
  s.material.resize(m);
  s.reflectance.resize(m);
  s.area_at_creation.resize(m);
  s.triangle_area.resize(m);
  s.side.resize(m, 1);
}

// Fills the frame-dependent fields of sample j; `area` is set by the caller. The sample is
// shaded on its reflecting side (GatherSet::side), as a view sample is on the side its ray
// arrives from: the normals point out of that side.
ShadingPoint evaluate_sample(GatherSet& s, std::size_t j, const SceneFrame& f) {
  SurfacePoint sp = f.surface(s.triangle[j], s.bary[j].x, s.bary[j].y);
  ShadingPoint p = make_shading_point(f, sp, float(s.side[j]) * sp.geometric_normal);
  s.position[j] = sp.position;
  s.normal[j] = p.n;
  s.emission[j] = material_emission(f.asset().material(sp.material), f.asset().textures, sp.uv);
  s.node[j] = sp.node;
  s.material[j] = sp.material;
  return p;
}

// The light each side of sample j's surface receives, summed over channels: the evidence for its reflecting side.
// Direct irradiance from the scene's lights and emitters, or with `bounced`, the light arriving from the directly
// lit surfaces it sees (radiance along kSideRays cosine-distributed rays per side), for objects that no light
// reaches directly.
std::pair<double, double> side_light(const SceneFrame& f, const GatherSet& s, std::size_t j, bool bounced) {
  SurfacePoint sp = f.surface(s.triangle[j], s.bary[j].x, s.bary[j].y);
  DirectOptions o;
  o.emitter_samples = kSideEmitterSamples;
  Bsdf lambert;
  lambert.diffuse_color = glm::vec3(1.0f);
  lambert.specular_weight = 0.0f;
  double e[2];
  for (int k = 0; k < 2; ++k) {
    glm::vec3 ng = (k == 0 ? 1.0f : -1.0f) * sp.geometric_normal;
    Rng rng(s.seed ^ 0x7369646573696465ull, 2 * j + std::size_t(k));  // "sideside": its own stream family
    glm::vec3 light(0.0f);
    if (!bounced) {
      light = direct_lighting_with(f, sp.position, ng, rng, o, [&](glm::vec3 wi) {
        return glm::vec3(std::max(0.0f, glm::dot(ng, wi)));
      });
    } else {
      for (int r = 0; r < kSideRays; ++r) {
        BsdfSample b = sample_bsdf(lambert, ng, ng, rng.next_float(), rng.next_float(), rng.next_float());
        if (b.pdf <= 0.0f) continue;
        Ray ray{sp.position + ng * (1e-5f * f.scene_scale), b.wi};
        auto hit = f.intersect(ray, 0.0f, INFINITY);
        if (!hit) continue;
        ShadingPoint seen = make_shading_point(f, f.surface(hit->triangle, hit->b1, hit->b2), -b.wi);
        light += direct_lighting(f, seen, rng, o);
      }
    }
    e[k] = double(light.x) + double(light.y) + double(light.z);
  }
  return {e[0], e[1]};
}

// Sets every sample's reflecting side (GatherSet::side): an object whose front faces receive under
// kFlippedObjectFraction of the direct light its back faces receive is taken to be wound the other way, and all
// its samples reflect on their back. Objects no light reaches directly on either side (a ceiling above its lamp)
// are judged the same way by the light arriving from the lit surfaces they see; objects dark at both orders keep
// their winding. Decided per object (glTF node), since winding is flipped per exported object, and because
// per-sample evidence would misjudge the shadowed parts: a thin wall lit by the sun outside and in shadow inside
// would turn its shadowed samples outward, away from every receiver in the room. Sums run in sample order, so
// the decision is the same for any thread count.
void choose_sides(GatherSet& s, const SceneFrame& f) {
  std::size_t m = s.size(), nodes = f.asset().nodes.size() + 1;
  std::vector<std::pair<double, double>> e(m);
  std::vector<int> flip(nodes, 0);  // per node + 1: 1 flip, 0 keep, -1 undecided
  for (bool bounced : {false, true}) {
    parallel_chunks(m, 256, [&](std::size_t begin, std::size_t end) {
      for (std::size_t j = begin; j < end; ++j)
        if (!bounced || flip[std::size_t(s.node[j] + 1)] < 0) e[j] = side_light(f, s, j, bounced);
    });
    std::vector<double> front(nodes, 0.0), back(nodes, 0.0);
    for (std::size_t j = 0; j < m; ++j) {
      std::size_t node = std::size_t(s.node[j] + 1);
      if (bounced && flip[node] >= 0) continue;
      front[node] += e[j].first;
      back[node] += e[j].second;
    }
    for (std::size_t node = 0; node < nodes; ++node) {
      if (bounced && flip[node] >= 0) continue;
      bool dark = !(front[node] > 0.0) && !(back[node] > 0.0);
      flip[node] = dark ? (bounced ? 0 : -1) : back[node] > 0.0 && front[node] <= kFlippedObjectFraction * back[node];
    }
  }
  for (std::size_t j = 0; j < m; ++j) s.side[j] = flip[std::size_t(s.node[j] + 1)] > 0 ? -1 : 1;
}

}  // namespace

GatherSet make_gather_set(const SceneFrame& frame, std::size_t m, std::uint64_t seed, double cluster_normal_weight) {
  std::vector<std::optional<AlbedoTable>> per_material(frame.asset().materials.size() + 1);
  std::mutex per_material_mutex;
  auto untextured_reflectance = [&](int material, const Bsdf& bsdf) {
    std::lock_guard<std::mutex> lock(per_material_mutex);
    auto& slot = per_material[std::size_t(material + 1)];
    if (!slot) slot = directional_albedo(bsdf);
    return *slot;
  };
  if (m == 0) throw UsageError("the gather set needs at least one sample");
  std::vector<double> cdf(frame.triangles.size());
  double total = 0;
  for (std::uint32_t t = 0; t < frame.triangles.size(); ++t) {
    total += triangle_area(frame, t);
    cdf[t] = total;
  }
  if (!(total > 0)) throw InputError(frame.asset().path, "has no surface area to place gather samples on");
  GatherSet s;
  resize(s, m);
  s.time = frame.time();
  s.total_area = total;
  s.r_min = std::sqrt(total / double(m));
  s.seed = seed;
  if (!(cluster_normal_weight >= 0 && std::isfinite(cluster_normal_weight)))
    throw UsageError("the cluster normal weight must be a finite number >= 0");
  s.cluster_normal_weight = cluster_normal_weight;
  parallel_chunks(m, 4096, [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      Rng rng(seed ^ 0x6761746865727365ull, k);  // "gatherse": its own stream family
      double u = (double(k) + rng.next_double()) / double(m) * total;
      auto t = std::uint32_t(std::min<std::size_t>(std::upper_bound(cdf.begin(), cdf.end(), u) - cdf.begin(),
                                                   cdf.size() - 1));
      float su = std::sqrt(rng.next_float());
      float b1 = 1.0f - su, b2 = rng.next_float() * su;
      s.triangle[k] = t;
      s.bary[k] = {b1, b2};
      s.area[k] = s.area_at_creation[k] = float(total / double(m));
      s.triangle_area[k] = float(triangle_area(frame, t));
      ShadingPoint p = evaluate_sample(s, k, frame);
      // Materials without BRDF textures share one table; textured ones vary per sample.
      const Material& mat = frame.asset().material(p.surface.material);
      s.reflectance[k] = !mat.textured_bsdf() ? untextured_reflectance(p.surface.material, p.bsdf)
                                              : directional_albedo(p.bsdf);
      s.albedo[k] = s.reflectance[k].hemispherical();
    }
  });
  // The sides change normals, and the cluster tree splits over normals: sides first.
  choose_sides(s, frame);
  for (std::size_t k = 0; k < m; ++k)
    if (s.side[k] < 0) evaluate_sample(s, k, frame);
  order_by_cluster_tree(s);
  return s;
}

void evaluate_gather_set(GatherSet& s, const SceneFrame& frame) {
  // ΔA_j scales with its triangle's area, so a deforming or scaled object keeps its
  // share of the sampling density it had when the set was made.
  for (std::size_t j = 0; j < s.size(); ++j) {
    if (s.triangle[j] >= frame.triangles.size())
      throw InputError(frame.asset().path, "gather sample " + std::to_string(j) + " names triangle " +
                                               std::to_string(s.triangle[j]) + ", the scene has " +
                                               std::to_string(frame.triangles.size()));
    evaluate_sample(s, j, frame);
    double now = triangle_area(frame, s.triangle[j]), then = s.triangle_area[j];
    s.area[j] = float(double(s.area_at_creation[j]) * (then > 0 ? now / then : 0.0));
  }
  s.time = frame.time();
}

void order_by_cluster_tree(GatherSet& s) {
  std::size_t m = s.size();
  std::vector<std::uint32_t> order(m);
  std::iota(order.begin(), order.end(), 0u);
  glm::vec3 all_lo(INFINITY), all_hi(-INFINITY);
  for (const auto& p : s.position) { all_lo = glm::min(all_lo, p); all_hi = glm::max(all_hi, p); }
  float normal_weight = float(s.cluster_normal_weight) * glm::length(all_hi - all_lo);
  auto key = [&](std::uint32_t j, int axis) {
    return axis < 3 ? s.position[j][axis] : normal_weight * s.normal[j][axis - 3];
  };
  // Every node is one support of the padded Haar basis over the index (M = haar_size(m), the power of two at or
  // above m; sampling sits below the wavelet module, so M is computed here the same way): the range
  // [lo, lo + size) for a power-of-two size, cut at m. A node splits where the basis does, at lo + size/2: the left
  // child gets exactly size/2 samples, those lowest along the split axis, and the right child the rest. A node whose
  // samples all lie in the left half is its own left child, unsplit. So every Haar support holds exactly the samples
  // of one cluster; for m a power of two these are the balanced median splits.
  struct Range { std::size_t lo, size; };
  std::vector<Range> stack = {{0, m <= 1 ? std::size_t{1} : std::bit_ceil(m)}};
  while (!stack.empty()) {
    Range r = stack.back();
    stack.pop_back();
    std::size_t hi = std::min(r.lo + r.size, m), half = r.size / 2, mid = r.lo + half;
    if (hi - r.lo <= 1) continue;
    if (mid >= hi) {
      stack.push_back({r.lo, half});
      continue;
    }
    float lo[6], hi_key[6];
    for (int a = 0; a < 6; ++a) lo[a] = INFINITY, hi_key[a] = -INFINITY;
    for (std::size_t k = r.lo; k < hi; ++k)
      for (int a = 0; a < 6; ++a) {
        float v = key(order[k], a);
        lo[a] = std::min(lo[a], v);
        hi_key[a] = std::max(hi_key[a], v);
      }
    int axis = 0, spatial = 0;
    for (int a = 1; a < 6; ++a)
      if (hi_key[a] - lo[a] > hi_key[axis] - lo[axis]) axis = a;
    for (int a = 1; a < 3; ++a)
      if (hi_key[a] - lo[a] > hi_key[spatial] - lo[spatial]) spatial = a;
    std::nth_element(order.begin() + std::ptrdiff_t(r.lo), order.begin() + std::ptrdiff_t(mid),
                     order.begin() + std::ptrdiff_t(hi), [&](std::uint32_t a, std::uint32_t b) {
                       float pa = key(a, axis), pb = key(b, axis);
                       if (pa != pb) return pa < pb;
                       float qa = key(a, spatial), qb = key(b, spatial);
                       return qa < qb || (qa == qb && a < b);
                     });
    stack.push_back({r.lo, half});
    stack.push_back({mid, half});
  }
  auto permute = [&](auto& v) {
    auto copy = v;
    for (std::size_t k = 0; k < m; ++k) v[k] = copy[order[k]];
  };
  permute(s.triangle);
  permute(s.bary);
  permute(s.position);
  permute(s.normal);
  permute(s.area);
  permute(s.albedo);
  permute(s.emission);
  permute(s.node);
  permute(s.material);
  permute(s.reflectance);
  permute(s.area_at_creation);
  permute(s.triangle_area);
  permute(s.side);
}

void add_gather_sections(ContainerWriter& w, const GatherSet& s) {
  std::uint64_t m = s.size();
  auto flat3 = [](const std::vector<glm::vec3>& v) {
    return std::vector<float>(reinterpret_cast<const float*>(v.data()), reinterpret_cast<const float*>(v.data()) + 3 * v.size());
  };
  w.add("triangle", s.triangle);
  w.add("bary", std::vector<float>(reinterpret_cast<const float*>(s.bary.data()),
                                   reinterpret_cast<const float*>(s.bary.data()) + 2 * m),
        {m, 2});
  w.add("position", flat3(s.position), {m, 3});
  w.add("normal", flat3(s.normal), {m, 3});
  w.add("area", s.area);
  w.add("area_at_creation", s.area_at_creation);
  w.add("triangle_area", s.triangle_area);
  w.add("albedo", flat3(s.albedo), {m, 3});
  w.add("reflectance", std::vector<float>(reinterpret_cast<const float*>(s.reflectance.data()),
                                          reinterpret_cast<const float*>(s.reflectance.data()) + m * 3 * AlbedoTable::kNodes),
        {m, std::uint64_t(AlbedoTable::kNodes), 3});
  w.add("emission", flat3(s.emission), {m, 3});
  w.add("node", s.node);
  w.add("material", s.material);
  w.add("side", s.side);
  w.header()["count"] = m;
  w.header()["total_area"] = s.total_area;
  w.header()["r_min"] = s.r_min;
  w.header()["time"] = s.time;
  w.header()["seed"] = std::to_string(s.seed);
  w.header()["cluster_normal_weight"] = s.cluster_normal_weight;
}

GatherSet read_gather_set(const Container& f) {
  GatherSet s;
  auto tri = f.view<std::uint32_t>("triangle", 1);
  std::size_t m = tri.size();
  auto need = [&](const char* name, std::size_t cols) {
    const auto& info = f.section(name);
    std::vector<std::uint64_t> want = cols ? std::vector<std::uint64_t>{m, cols} : std::vector<std::uint64_t>{m};
    if (info.shape != want)
      throw InputError(f.path(), std::string("section '") + name + "' does not have one entry per gather sample");
  };
  for (auto [name, cols] : {std::pair{"bary", 2}, {"position", 3}, {"normal", 3}, {"albedo", 3}, {"emission", 3},
                            {"area", 0}, {"area_at_creation", 0}, {"triangle_area", 0}, {"node", 0}, {"material", 0}})
    need(name, std::size_t(cols));
  resize(s, m);
  std::copy(tri.begin(), tri.end(), s.triangle.begin());
  auto copy3 = [&](const char* name, std::vector<glm::vec3>& dst) {
    auto v = f.view<float>(name, 2);
    std::memcpy(dst.data(), v.data(), v.size() * sizeof(float));
  };
  const auto& refl = f.section("reflectance");
  if (refl.shape != std::vector<std::uint64_t>{m, std::uint64_t(AlbedoTable::kNodes), 3})
    throw InputError(f.path(), "section 'reflectance' is not [m, " + std::to_string(AlbedoTable::kNodes) + ", 3]");
  auto rv = f.view<float>("reflectance", 3);
  static_assert(std::is_trivially_copyable_v<AlbedoTable> && sizeof(AlbedoTable) == AlbedoTable::kNodes * 3 * sizeof(float));
  std::memcpy(static_cast<void*>(s.reflectance.data()), rv.data(), rv.size() * sizeof(float));
  auto b = f.view<float>("bary", 2);
  std::memcpy(s.bary.data(), b.data(), b.size() * sizeof(float));
  copy3("position", s.position);
  copy3("normal", s.normal);
  copy3("albedo", s.albedo);
  copy3("emission", s.emission);
  auto area = f.view<float>("area", 1);
  std::copy(area.begin(), area.end(), s.area.begin());
  auto created = f.view<float>("area_at_creation", 1);
  std::copy(created.begin(), created.end(), s.area_at_creation.begin());
  auto tri_area = f.view<float>("triangle_area", 1);
  std::copy(tri_area.begin(), tri_area.end(), s.triangle_area.begin());
  auto node = f.view<std::int32_t>("node", 1);
  std::copy(node.begin(), node.end(), s.node.begin());
  auto mat = f.view<std::int32_t>("material", 1);
  std::copy(mat.begin(), mat.end(), s.material.begin());
  s.total_area = f.header_field("total_area").get<double>();
  s.r_min = f.header_field("r_min").get<double>();
  s.time = f.header_field("time").get<double>();
  s.seed = std::stoull(f.header_field("seed").get<std::string>());
  s.cluster_normal_weight = f.header_field("cluster_normal_weight").get<double>();
  // Sets written before sides were recorded reflect on the front by winding, as they were made.
  if (f.find("side")) {
    need("side", 0);
    auto side = f.view<std::int8_t>("side", 1);
    for (std::size_t j = 0; j < m; ++j) {
      if (side[j] != 1 && side[j] != -1)
        throw InputError(f.path(), "gather sample " + std::to_string(j) + " has side " + std::to_string(int(side[j])) +
                                       " (1 = front, -1 = back)");
      s.side[j] = side[j];
    }
  }
  for (std::size_t j = 0; j < m; ++j)
    if (!(std::isfinite(s.area[j]) && s.area[j] >= 0))
      throw InputError(f.path(), "gather sample " + std::to_string(j) + " has an invalid area");
  return s;
}

std::vector<glm::vec3> gather_direct_radiance(const SceneFrame& frame, const GatherSet& s, int samples,
                                              std::uint64_t seed, bool punctual) {
  std::vector<glm::vec3> b(s.size());
  parallel_chunks(s.size(), 1024, [&](std::size_t begin, std::size_t end) {
    for (std::size_t j = begin; j < end; ++j) {
      Rng rng(seed ^ 0x42676174686572ull, j);
      glm::vec3 n = s.normal[j];
      const AlbedoTable& table = s.reflectance[j];
      DirectOptions o;
      o.emitter_samples = samples;
      o.include_punctual = punctual;
      b[j] = direct_lighting_with(frame, s.position[j], n, rng, o, [&](glm::vec3 wi) {
        float cos_i = std::max(0.0f, glm::dot(n, wi));
        return table.at(cos_i) * (cos_i / kPi);
      });
    }
  });
  return b;
}

}  // namespace icheat
