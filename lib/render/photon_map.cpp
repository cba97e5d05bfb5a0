// Photon tracing and the k-nearest density estimate.
#include "render/photon_map.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/math.h"
#include "core/parallel.h"
#include "core/rng.h"
#include "sampling/point_tree.h"
#include "shading/bsdf_sampling.h"

namespace icheat {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
// A photon counts for a surface whose normal is within ~45° of its own (not the other wall of a corner).
constexpr float kPhotonNormalCosine = 0.7f;
// Streams after every pixel's and every gather record's.
constexpr std::uint64_t kPhotonStream = std::uint64_t(3) << 40;
constexpr std::uint64_t kCoverageStream = std::uint64_t(7) << 40;
// A disc less covered than this is taken as this (a lone photon on a sliver of surface).
constexpr float kMinCoverage = 0.25f;
// Half the thickness of the density estimate's disc and of the coverage probes' reach, × r.
constexpr float kDiscThickness = 0.1f;
// Probed only where another surface is within r or the photons' centroid is this far (× r)
// off x: a whole disc's is ≈ r/(2√k).
constexpr float kOffCentre = 0.1f;

// A light source photons leave from: a punctual light (index) or all emissive triangles (-1).
struct Source {
  int light = -1;
  float power = 0.0f;  // luminance of its emitted power (W), for the choice between sources
};

glm::vec3 uniform_sphere(float u1, float u2) {
  float z = 1.0f - 2.0f * u1, r = std::sqrt(std::max(0.0f, 1.0f - z * z)), phi = 2.0f * kPi * u2;
  return {r * std::cos(phi), r * std::sin(phi), z};
}

glm::vec3 cosine_around(glm::vec3 n, float u1, float u2) {
  glm::vec3 t, b;
  orthonormal_basis(n, t, b);
  float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
  return glm::normalize(t * (r * std::cos(phi)) + b * (r * std::sin(phi)) + n * std::sqrt(std::max(0.0f, 1.0f - u1)));
}

struct Stored {
  glm::vec3 position, power, normal;
  bool site;  // an estimate site, not a photon of the density estimate
};
// Every fourth emitted photon's hits are estimate sites, the others' the density estimate's
// photons. Kept apart, an estimate does not depend on where the sites lie: were the sites among
// the photons, the site nearest a lookup would more often be one with few photons around it (a
// larger Voronoi cell), and the lookups would favour low estimates.
constexpr std::size_t kEstimateEvery = 4;
constexpr std::size_t kEstimateCandidates = 8;

// The share of the cone filter's weight over the disc of radius r about x in x's tangent plane
// that a surface facing like ng covers, from fixed probes (equal-area rings, turned by `turn`):
// a probe counts if the tangent path to it is free and a compatible surface lies just under it.
// Past an edge or into a corner's other wall the disc holds no photons of x's surface, so the
// density estimate divides by this share of π r², not all of it.
constexpr int kCoverageRings = 4, kCoverageSpokes = 6;
float disc_coverage(const SceneFrame& frame, glm::vec3 x, glm::vec3 ng, float r, float turn) {
  glm::vec3 t, b;
  orthonormal_basis(ng, t, b);
  float lift = kDiscThickness * r;
  glm::vec3 origin = x + ng * lift;
  float covered = 0.0f, all = 0.0f;
  for (int i = 0; i < kCoverageRings; ++i) {
    float radius = r * std::sqrt((float(i) + 0.5f) / float(kCoverageRings));
    float w = 1.0f - radius / r;  // the cone filter's weight: equal-area rings, so the share is of ∫ w dA
    all += w * float(kCoverageSpokes);
    for (int k = 0; k < kCoverageSpokes; ++k) {
      float phi = 2.0f * kPi * (float(k) + 0.5f * float(i % 2) + turn) / float(kCoverageSpokes);
      glm::vec3 d = t * std::cos(phi) + b * std::sin(phi);
      if (frame.occluded(origin, d, 0.0f, radius)) continue;
      Ray down;
      down.origin = origin + d * radius;
      down.direction = -ng;
      auto hit = frame.intersect(down, 0.0f, 2.0f * lift);
      if (!hit) continue;
      glm::vec3 n = frame.surface(hit->triangle, hit->b1, hit->b2).geometric_normal;
      if (std::abs(glm::dot(n, ng)) >= kPhotonNormalCosine) covered += w;
    }
  }
  return covered / all;
}

}  // namespace

struct PhotonMap::Tree {
  PointCloud points;
  PointKdTree tree;
  explicit Tree(const std::vector<glm::vec3>& p) : points{&p}, tree(3, points, {16}) {}
};

PhotonMap::PhotonMap(const SceneFrame& frame, const PhotonMapOptions& o) : k_(std::max(1, o.k)) {
  std::vector<Source> sources;
  glm::vec3 centre = 0.5f * (frame.bounds_min + frame.bounds_max);
  float radius = 0.5f * glm::length(frame.bounds_max - frame.bounds_min);
  for (std::size_t l = 0; l < frame.lights.size(); ++l) {
    const PunctualLight& light = frame.lights[l];
    float i = luminance(light.color * light.intensity);
    float power = light.type == LightType::Directional ? i * kPi * radius * radius : 4.0f * kPi * i;
    if (power > 0) sources.push_back({int(l), power});
  }
  float emitter_power = 0.0f;
  for (const auto& e : frame.emitters) emitter_power += kPi * luminance(e.radiance) * e.area * (e.double_sided ? 2.0f : 1.0f);
  if (emitter_power > 0) sources.push_back({-1, emitter_power});
  double total = 0;
  for (auto& s : sources) total += s.power;
  std::vector<float> cdf;
  double run = 0;
  for (auto& s : sources) cdf.push_back(float((run += s.power) / total));
  if (!cdf.empty()) cdf.back() = 1.0f;
  // max_bounces indirect bounces allow max_bounces + 1 reflections on a camera path: a photon
  // stored at its h-th surface reflects there for the (h + 1)-th time counting the camera's x.
  int max_hits = o.max_bounces < 0 ? std::numeric_limits<int>::max() : o.max_bounces;
  std::size_t n = sources.empty() || max_hits < 2 ? 0 : o.photons;
  // The sites' photons carry no power: the density photons are the other emitted photons, a
  // fixed share of them, so each stands for 1/(their count) of the emitted power.
  std::size_t density_photons = n - (n + kEstimateEvery - 1) / kEstimateEvery;
  float inv_n = density_photons ? 1.0f / float(density_photons) : 0.0f;
  constexpr std::size_t kChunk = 1024;
  std::vector<std::vector<Stored>> chunks((n + kChunk - 1) / kChunk);
  parallel_chunks(n, kChunk, [&](std::size_t i0, std::size_t i1) {
    std::vector<Stored>& out = chunks[i0 / kChunk];
    for (std::size_t i = i0; i < i1; ++i) {
      Rng rng(o.seed, kPhotonStream + i);
      bool site = i % kEstimateEvery == 0;
      float u = rng.next_float();
      std::size_t si = std::size_t(std::lower_bound(cdf.begin(), cdf.end(), u) - cdf.begin());
      si = std::min(si, sources.size() - 1);
      const Source& src = sources[si];
      float p_source = si == 0 ? cdf[0] : cdf[si] - cdf[si - 1];
      Ray ray;
      glm::vec3 power(0.0f);
      bool punctual = false;
      const PunctualLight* light = nullptr;
      float u1 = rng.next_float(), u2 = rng.next_float(), u3 = rng.next_float(), u4 = rng.next_float();
      if (src.light >= 0) {
        light = &frame.lights[std::size_t(src.light)];
        if (light->type == LightType::Directional) {
          // A disk across the scene's bounding sphere, facing the light.
          glm::vec3 d = glm::normalize(light->direction), t, b;
          orthonormal_basis(d, t, b);
          float r = radius * std::sqrt(u1), phi = 2.0f * kPi * u2;
          ray.origin = centre - d * (2.0f * radius) + t * (r * std::cos(phi)) + b * (r * std::sin(phi));
          ray.direction = d;
          power = light->color * light->intensity * (kPi * radius * radius / p_source);
        } else {
          ray.origin = light->position;
          ray.direction = uniform_sphere(u1, u2);
          punctual = true;  // its power follows from punctual_incidence at the first hit
        }
      } else {
        EmitterSample s = sample_emitter(frame, u3, u1, u2);
        if (!(s.pdf_area > 0)) continue;
        glm::vec3 nrm = s.normal;
        float sides = 1.0f;
        if (frame.emitters[s.emitter].double_sided) {
          sides = 2.0f;
          if (u4 < 0.5f) nrm = -nrm;
        }
        ray.direction = cosine_around(nrm, rng.next_float(), rng.next_float());
        ray.origin = s.position + nrm * (1e-5f * frame.scene_scale);
        power = s.radiance * (kPi * sides / (s.pdf_area * p_source));
      }
      glm::vec3 throughput(1.0f);
      for (int hit_count = 1;; ++hit_count) {
        auto hit = frame.intersect(ray, 0.0f, kInf);
        if (!hit) break;
        ShadingPoint p = make_shading_point(frame, frame.surface(hit->triangle, hit->b1, hit->b2), -ray.direction);
        if (punctual) {
          // Φ = 4π r² E⊥ / p_source: the spot cone, range window and 1/r² of the one
          // definition in punctual_incidence.
          PunctualIncidence inc = punctual_incidence(frame, *light, p.surface.position, p.ng);
          power = inc.radiance * (4.0f * kPi * inc.distance * inc.distance / p_source);
          punctual = false;
          if (power == glm::vec3(0.0f)) break;
        }
        bool diffuse = luminance(p.bsdf.diffuse_color) > 0.0f || !p.bsdf.glossy();
        if (hit_count >= 2 && diffuse)
          out.push_back({p.surface.position, power * throughput * inv_n, p.ng, site});
        if (hit_count >= max_hits) break;
        BsdfSample bs = sample_bsdf(p.bsdf, p.n, p.wo, rng.next_float(), rng.next_float(), rng.next_float());
        if (bs.pdf <= 0.0f || glm::dot(bs.wi, p.ng) <= 0.0f) break;
        throughput *= bs.f * (std::max(0.0f, glm::dot(p.n, bs.wi)) / bs.pdf);
        if (hit_count >= o.roulette_start) {
          float q = std::min(0.95f, std::max({throughput.x, throughput.y, throughput.z}));
          if (rng.next_float() >= q) break;
          throughput /= q;
        }
        glm::vec3 check = throughput * power;
        if (!std::isfinite(check.x + check.y + check.z) || throughput == glm::vec3(0.0f)) break;
        ray.origin = p.surface.position + p.ng * (1e-5f * frame.scene_scale);
        ray.direction = bs.wi;
      }
    }
  });
  for (auto& c : chunks)
    for (auto& s : c) {
      if (s.site) {
        estimate_position_.push_back(s.position);
        estimate_normal_.push_back(s.normal);
        continue;
      }
      position_.push_back(s.position);
      power_.push_back(s.power);
      normal_.push_back(s.normal);
    }
  if (position_.empty()) estimate_position_.clear(), estimate_normal_.clear();
  tree_ = std::make_unique<Tree>(position_);
  std::size_t e = estimate_position_.size();
  estimate_e_.resize(e);
  parallel_chunks(e, 256, [&](std::size_t i0, std::size_t i1) {
    for (std::size_t i = i0; i < i1; ++i) {
      float r = 0.0f;
      bool cut = false;
      glm::vec3 e = estimate(estimate_position_[i], estimate_normal_[i], r, cut);
      if (cut && r > 0.0f && e != glm::vec3(0.0f)) {
        Rng turn(o.seed, kCoverageStream + i);
        float cov = disc_coverage(frame, estimate_position_[i], estimate_normal_[i], r, turn.next_float());
        e /= std::max(kMinCoverage, cov);
      }
      estimate_e_[i] = e;
    }
  });
  estimate_tree_ = std::make_unique<Tree>(estimate_position_);
}

PhotonMap::~PhotonMap() = default;

std::size_t PhotonMap::bytes() const {
  // Four vec3 per photon plus the tree's index (one uint32 per photon and its nodes).
  return position_.size() * (3 * sizeof(glm::vec3) + sizeof(std::uint32_t)) + tree_->tree.usedMemory(tree_->tree) +
         estimate_position_.size() * (3 * sizeof(glm::vec3) + sizeof(std::uint32_t)) +
         estimate_tree_->tree.usedMemory(estimate_tree_->tree);
}

glm::vec3 PhotonMap::estimate(glm::vec3 x, glm::vec3 ng) const {
  float r = 0.0f;
  bool cut = false;
  return estimate(x, ng, r, cut);
}

glm::vec3 PhotonMap::estimate(glm::vec3 x, glm::vec3 ng, float& r, bool& maybe_cut) const {
  r = 0.0f;
  maybe_cut = false;
  if (position_.empty()) return glm::vec3(0.0f);
  constexpr int kMaxK = 513;
  std::uint32_t index[kMaxK];
  float dist2[kMaxK];
  std::size_t k = std::min<std::size_t>({std::size_t(k_), std::size_t(kMaxK), position_.size()});
  float q[3] = {x.x, x.y, x.z};
  std::size_t found = tree_->tree.knnSearch(q, k, index, dist2);
  float r2 = 0.0f;
  for (std::size_t i = 0; i < found; ++i) r2 = std::max(r2, dist2[i]);
  if (!(r2 > 0.0f)) return glm::vec3(0.0f);
  r = std::sqrt(r2);
  glm::vec3 sum(0.0f), centroid(0.0f);
  std::size_t kept = 0;
  for (std::size_t i = 0; i < found; ++i) {
    std::uint32_t j = index[i];
    // A disc, not a ball: photons off x's tangent plane lie on another surface (the next step).
    glm::vec3 d = position_[j] - x;
    float h = glm::dot(d, ng);
    if (glm::dot(normal_[j], ng) < kPhotonNormalCosine || std::abs(h) > kDiscThickness * r) {
      maybe_cut = true;  // another surface within r
      continue;
    }
    centroid += d - h * ng;
    ++kept;
    sum += power_[j] * (1.0f - std::sqrt(dist2[i]) / r);
  }
  // A disc the surface ends in (an edge) holds its photons off centre.
  if (kept && glm::length(centroid) > kOffCentre * r * float(kept)) maybe_cut = true;
  // The cone filter's normalisation (1 − 2/(3k)) with k = 1: ∫ w over the disc is π r²/3.
  return sum * (3.0f / (kPi * r2));
}

glm::vec3 PhotonMap::irradiance(glm::vec3 x, glm::vec3 ng) const {
  if (estimate_position_.empty()) return glm::vec3(0.0f);
  std::uint32_t index[kEstimateCandidates];
  float dist2[kEstimateCandidates];
  float q[3] = {x.x, x.y, x.z};
  std::size_t found =
      estimate_tree_->tree.knnSearch(q, std::min(kEstimateCandidates, estimate_position_.size()), index, dist2);
  for (std::size_t i = 0; i < found; ++i)
    if (glm::dot(estimate_normal_[index[i]], ng) >= kPhotonNormalCosine) return estimate_e_[index[i]];
  return glm::vec3(0.0f);
}

}  // namespace icheat
