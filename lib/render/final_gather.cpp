// Final gathering: record placement over a pixel lattice, hemisphere gathers with Ward–Heckbert
// gradients, per-pixel shading from the cache plus glossy gathering.
#include "render/final_gather.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cmath>
#include <limits>

#include "core/math.h"
#include "core/parallel.h"
#include "core/progress.h"
#include "core/rng.h"
#include "render/edit_field.h"
#include "render/irradiance_cache.h"
#include "shading/bsdf_sampling.h"
#include "shading/lighting.h"

namespace icheat {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();
// Random streams after every pixel's (stream = pixel index): records, then B(g) samples.
constexpr std::uint64_t kRecordStream = std::uint64_t(1) << 41;
constexpr std::uint64_t kGatherRadianceStream = std::uint64_t(5) << 40;
// The coarsest record lattice, pixels; finer lattices halve it down to every pixel.
constexpr int kTopSpacing = 16;
// Rows per task of the pixel pass: the records its uncovered samples gather are shared within it.
constexpr int kTileRows = 4;

bool finite3(glm::vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// M(μ) = ∫ (1 − ω_o·h)⁵ cosθ_i/π dω_i, ω_o at cosθ = μ: the cosine-weighted mean of Schlick's
// (1 − v·h)⁵. The diffuse lobe's weight (1 − s·F) averaged over uniform incident light is then
// 1 − s·(F0 + (1 − F0)·M(μ)), since Schlick's F is linear in F0.
float fresnel_moment(float mu) {
  constexpr int kNodes = 33;
  static const std::array<float, kNodes> table = [] {
    std::array<float, kNodes> t{};
    constexpr int kSide = 64;
    for (int k = 0; k < kNodes; ++k) {
      float m = std::max(1e-3f, float(k) / float(kNodes - 1));
      glm::vec3 wo(std::sqrt(1.0f - m * m), 0.0f, m);
      double sum = 0;
      for (int i = 0; i < kSide; ++i)
        for (int j = 0; j < kSide; ++j) {
          float u1 = (float(i) + 0.5f) / kSide, u2 = (float(j) + 0.5f) / kSide;
          float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
          glm::vec3 wi(r * std::cos(phi), r * std::sin(phi), std::sqrt(1.0f - u1));
          float v = std::clamp(1.0f - glm::dot(wo, glm::normalize(wo + wi)), 0.0f, 1.0f);
          sum += double(v * v * v * v * v);
        }
      t[std::size_t(k)] = float(sum / double(kSide * kSide));
    }
    return t;
  }();
  float x = std::clamp(mu, 0.0f, 1.0f) * float(kNodes - 1);
  int k = std::min(int(x), kNodes - 2);
  float t = x - float(k);
  return table[std::size_t(k)] * (1.0f - t) + table[std::size_t(k) + 1] * t;
}

// The GGX lobe's directional albedo with F = 1 (`one`) and with Schlick's F at F0 = 0 (`zero`):
// any F0's is F0·one + (1 − F0)·zero. Tabulated over roughness √α, so a roughness texture's
// variation is followed (the lookup interpolates between neighbouring nodes).
struct SpecularAlbedo {
  AlbedoTable one, zero;
};
constexpr int kRoughnessNodes = 33;

const std::array<SpecularAlbedo, kRoughnessNodes>& specular_albedo() {
  static const std::array<SpecularAlbedo, kRoughnessNodes> table = [] {
    std::array<SpecularAlbedo, kRoughnessNodes> t{};
    for (int k = 0; k < kRoughnessNodes; ++k) {
      float r = float(k) / float(kRoughnessNodes - 1);
      Bsdf lobe;
      lobe.diffuse_color = glm::vec3(0.0f);
      lobe.metallic = 1.0f;
      lobe.alpha = std::max(r * r, 0.02f * 0.02f);
      lobe.f0_metal = glm::vec3(1.0f);
      t[std::size_t(k)].one = directional_albedo(lobe);
      lobe.f0_metal = glm::vec3(0.0f);
      t[std::size_t(k)].zero = directional_albedo(lobe);
    }
    return t;
  }();
  return table;
}

struct GatherRay {
  glm::vec3 l{0.0f}, l_edit{0.0f};
  float distance = kInf;
  // With an edit: y's gather column g(y) and what leaves y with the gather offset, l + o^g,
  // which the receiver's S(v, g(y)) multiplies.
  std::uint32_t column = 0;
  glm::vec3 base{0.0f};
  bool edited = false;
};

class FinalGatherer {
 public:
  FinalGatherer(const SceneFrame& frame, const RenderOptions& o, const PhotonMap& photons)
      : frame_(frame), o_(o), photons_(photons) {
    int rays = std::max(8, o.fg.rays);
    theta_ = std::max(2, int(std::lround(std::sqrt(double(rays) / kPiD))));
    phi_ = std::max(3, int(std::lround(double(rays) / theta_)));
  }

  // The light leaving y toward y.wo, its emission excluded: direct light by next-event
  // estimation, the photon map for the rest, reflected as by a diffuse surface of y's albedo
  // (the photons' light has reflected at least once already).
  glm::vec3 leaving(const ShadingPoint& y, Rng& rng) const {
    DirectOptions d;
    d.emitter_samples = 1;
    glm::vec3 l = direct_lighting_with(frame_, y.surface.position, y.ng, rng, d, [&](glm::vec3 wi) {
      return y.bsdf.eval(y.n, y.wo, wi) * std::max(0.0f, glm::dot(y.n, wi));
    });
    return l + irradiance_weight(y, true) * photons_.irradiance(y.surface.position, y.ng);
  }

  GatherRay trace(const ShadingPoint& x, glm::vec3 dir, const EditReceiver& receiver, Rng& rng) const {
    GatherRay g;
    if (glm::dot(dir, x.ng) <= 0.0f) return g;
    Ray ray;
    ray.origin = x.surface.position + x.ng * (1e-5f * frame_.scene_scale);
    ray.direction = dir;
    auto hit = frame_.intersect(ray, 0.0f, kInf);
    if (!hit) return g;
    g.distance = hit->t;
    ShadingPoint y = make_shading_point(frame_, frame_.surface(hit->triangle, hit->b1, hit->b2), -dir);
    glm::vec3 l = leaving(y, rng);
    if (!finite3(l)) return g;  // guarded: counts as no light, never written
    g.l = g.l_edit = l;
    if (o_.edit && o_.edit->transfers(receiver)) {
      // As the path tracer's second vertex: S(v, g(y)) ∘ s^g on what leaves y, plus o^g.
      std::uint32_t j = o_.edit->gather_column(y.surface.position, y.surface.shading_normal);
      g.column = j;
      g.base = l + o_.edit->gather_offset(j);
      g.edited = true;
      g.l_edit = o_.edit->transfer_scale(receiver, j) * g.base;
    }
    return g;
  }

  // Irradiance at x about its shading normal from θ × φ cosine-stratified gather rays, with the
  // rotational and translational gradients of Ward and Heckbert and the harmonic mean distance.
  IrradianceRecord gather(const ShadingPoint& x, const EditReceiver& receiver, Rng& rng, float& harmonic,
                          std::vector<GatherRay>& ray) const {
    const int M = theta_, N = phi_;
    glm::vec3 t, b;
    orthonormal_basis(x.n, t, b);
    ray.assign(std::size_t(M * N), GatherRay{});
    std::vector<float> tan_theta(std::size_t(M * N));
    double inverse_distance = 0;
    int hits = 0;
    for (int j = 0; j < M; ++j)
      for (int k = 0; k < N; ++k) {
        float u1 = (float(j) + rng.next_float()) / float(M);
        float phi = 2.0f * kPi * (float(k) + rng.next_float()) / float(N);
        float s = std::sqrt(u1), c = std::sqrt(std::max(0.0f, 1.0f - u1));
        glm::vec3 dir = glm::normalize(t * (s * std::cos(phi)) + b * (s * std::sin(phi)) + x.n * c);
        GatherRay& g = ray[std::size_t(j * N + k)];
        g = trace(x, dir, receiver, rng);
        tan_theta[std::size_t(j * N + k)] = s / std::max(c, 1e-3f);
        if (std::isfinite(g.distance)) {
          inverse_distance += 1.0 / std::max(double(g.distance), 1e-9);
          ++hits;
        }
      }
    // Over the rays that hit: a miss is not a far surface but an opening, where the irradiance
    // changes as fast as the nearest hits' distances allow (counting misses as infinitely far
    // would widen exactly the records beside an opening).
    harmonic = inverse_distance > 0 ? float(double(hits) / inverse_distance) : kInf;
    IrradianceRecord r;
    r.position = x.surface.position;
    r.normal = x.n;
    float cell = kPi / float(M * N);
    for (const auto& g : ray) {
      r.e += g.l * cell;
      r.e_edit += g.l_edit * cell;
    }
    auto at = [&](int j, int k) -> const GatherRay& { return ray[std::size_t(j * N + ((k + N) % N))]; };
    for (int k = 0; k < N; ++k) {
      float phi_c = 2.0f * kPi * (float(k) + 0.5f) / float(N), phi_m = 2.0f * kPi * float(k) / float(N);
      glm::vec3 u_k = t * std::cos(phi_c) + b * std::sin(phi_c);
      glm::vec3 v_c = -t * std::sin(phi_c) + b * std::cos(phi_c);
      glm::vec3 v_m = -t * std::sin(phi_m) + b * std::cos(phi_m);
      glm::vec3 rot(0.0f), rot_e(0.0f), radial(0.0f), radial_e(0.0f), side(0.0f), side_e(0.0f);
      for (int j = 0; j < M; ++j) {
        const GatherRay& g = at(j, k);
        rot += tan_theta[std::size_t(j * N + k)] * g.l;
        rot_e += tan_theta[std::size_t(j * N + k)] * g.l_edit;
        float sin_m = std::sqrt(float(j) / float(M)), sin_p = std::sqrt(float(j + 1) / float(M));
        if (j > 0) {
          // The ring boundary at θ_j⁻ moves as x moves along u_k.
          const GatherRay& h = at(j - 1, k);
          float cos_m2 = 1.0f - sin_m * sin_m;
          float w = sin_m * cos_m2 / std::min(g.distance, h.distance);
          if (std::isfinite(w)) {
            radial += w * (g.l - h.l);
            radial_e += w * (g.l_edit - h.l_edit);
          }
        }
        // The wall at φ_k⁻ between cells k − 1 and k moves as x moves along v_k⁻.
        const GatherRay& h = at(j, k - 1);
        float w = (sin_p - sin_m) / std::min(g.distance, h.distance);
        if (std::isfinite(w)) {
          side += w * (g.l - h.l);
          side_e += w * (g.l_edit - h.l_edit);
        }
      }
      for (int c = 0; c < 3; ++c) {
        std::size_t cc = std::size_t(c);
        r.grad_r[cc] += v_c * (rot[c] * cell);
        r.grad_r_edit[cc] += v_c * (rot_e[c] * cell);
        r.grad_t[cc] += u_k * (radial[c] * 2.0f * kPi / float(N)) + v_m * side[c];
        r.grad_t_edit[cc] += u_k * (radial_e[c] * 2.0f * kPi / float(N)) + v_m * side_e[c];
      }
    }
    return r;
  }

  // The edited irradiance also changes as x moves because the receiver's rows S(v(x), ·) do (a
  // falloff or a directional edit varies with the receiver's position): a central difference of
  // the receiver over half the record's radius along each tangent, applied to the same rays.
  void receiver_gradient(const ShadingPoint& x, const std::vector<GatherRay>& rays, IrradianceRecord& r) const {
    if (!o_.edit) return;
    glm::vec3 t, b;
    orthonormal_basis(x.n, t, b);
    float h = 0.5f * r.radius;
    if (!(h > 0.0f) || !std::isfinite(h)) return;
    float cell = kPi / float(rays.size());
    for (glm::vec3 dir : {t, b}) {
      SurfacePoint plus = x.surface, minus = x.surface;
      plus.position += dir * h;
      minus.position -= dir * h;
      EditReceiver rp = o_.edit->receiver(plus), rm = o_.edit->receiver(minus);
      if (rp.count == 0 || rm.count == 0) continue;
      glm::vec3 change(0.0f);
      for (const GatherRay& g : rays)
        if (g.edited) change += (o_.edit->transfer_scale(rp, g.column) - o_.edit->transfer_scale(rm, g.column)) * g.base;
      change *= cell / (2.0f * h);
      for (int c = 0; c < 3; ++c) r.grad_t_edit[std::size_t(c)] += dir * change[c];
    }
  }

  // Gradient limiting: within its radius a record's extrapolation changes no channel by more
  // than the channel's value (a near contact makes the translational gradient's 1/r huge), and
  // over the normal tolerance (sin 20° ≈ 0.34 of rotation) likewise.
  static void limit_gradients(IrradianceRecord& r) {
    auto limit = [](glm::vec3& g, float value, float reach) {
      float len = glm::length(g) * reach;
      if (len > value) g *= value / len;
    };
    for (int c = 0; c < 3; ++c) {
      std::size_t cc = std::size_t(c);
      limit(r.grad_t[cc], r.e[c], r.radius);
      limit(r.grad_t_edit[cc], r.e_edit[c], r.radius);
      limit(r.grad_r[cc], r.e[c], 0.34f);
      limit(r.grad_r_edit[cc], r.e_edit[c], 0.34f);
    }
  }

  // The diffuse-equivalent weight on irradiance at x: the diffuse lobe, plus, where the material
  // is not glossy or `all_lobes`, its specular lobe (both exact for uniform incident light).
  glm::vec3 irradiance_weight(const ShadingPoint& x, bool all_lobes) const {
    const Bsdf& f = x.bsdf;
    float mu = std::max(0.0f, glm::dot(x.n, x.wo));
    glm::vec3 one(1.0f);
    glm::vec3 w = f.diffuse_color / kPi *
                  (one - f.specular_weight * (f.f0_dielectric + (one - f.f0_dielectric) * fresnel_moment(mu)));
    if (f.has_specular() && (all_lobes || !f.glossy())) {
      const auto& table = specular_albedo();
      float u = std::clamp(std::sqrt(f.alpha), 0.0f, 1.0f) * float(kRoughnessNodes - 1);
      int k = std::min(int(u), kRoughnessNodes - 2);
      float t = u - float(k);
      const SpecularAlbedo &lo = table[std::size_t(k)], &hi = table[std::size_t(k) + 1];
      glm::vec3 a1 = lo.one.at(mu) * (1.0f - t) + hi.one.at(mu) * t;
      glm::vec3 a0 = lo.zero.at(mu) * (1.0f - t) + hi.zero.at(mu) * t;
      glm::vec3 dielectric = f.f0_dielectric * a1 + (one - f.f0_dielectric) * a0;
      glm::vec3 metal = f.f0_metal * a1 + (one - f.f0_metal) * a0;
      w += ((1.0f - f.metallic) * f.specular_weight * dielectric + f.metallic * metal) / kPi;
    }
    return w;
  }

  // The glossy lobe of a glossy material at x by `rays` BRDF-sampled gather rays.
  void glossy(const ShadingPoint& x, const EditReceiver& receiver, int rays, Rng& rng, glm::vec3& l,
              glm::vec3& l_edit) const {
    const Bsdf& f = x.bsdf;
    glm::vec3 sum(0.0f), sum_e(0.0f);
    for (int i = 0; i < rays; ++i) {
      BsdfSample s = sample_bsdf(f, x.n, x.wo, rng.next_float(), rng.next_float(), rng.next_float());
      if (s.pdf <= 0.0f) continue;
      glm::vec3 h = glm::normalize(x.wo + s.wi);
      glm::vec3 diffuse = f.diffuse_color / kPi *
                          (glm::vec3(1.0f) - f.specular_weight * schlick_fresnel(f.f0_dielectric, std::max(glm::dot(x.wo, h), 0.0f)));
      glm::vec3 weight = (s.f - diffuse) * (std::max(0.0f, glm::dot(x.n, s.wi)) / s.pdf);
      if (!finite3(weight)) continue;  // a near-mirror lobe's f overflowing at its peak: guarded as no light
      GatherRay g = trace(x, s.wi, receiver, rng);
      sum += weight * g.l;
      sum_e += weight * g.l_edit;
    }
    l = sum / float(std::max(rays, 1));
    l_edit = sum_e / float(std::max(rays, 1));
  }

  EditSignature signature(const EditReceiver& r) const {
    EditSignature s;
    if (!o_.edit) return s;
    for (int k = 0; k < r.count; ++k)
      if (r.row[std::size_t(k)] >= 0) s.edited_weight += r.weight[std::size_t(k)];
    s.mean_scale = o_.edit->mean_scale(r);
    return s;
  }

  float record_radius(float harmonic, float footprint) const {
    float lo = o_.fg.min_spacing * footprint, hi = o_.fg.max_spacing * footprint;
    return std::clamp(o_.fg.accuracy * harmonic, lo, std::max(lo, hi));
  }

  // A record at x, seen through pixel (px, py) where a pixel spans `footprint`.
  IrradianceRecord record(const ShadingPoint& x, const EditReceiver& receiver, const EditSignature& sig,
                          float footprint, int px, int py, Rng& rng) const {
    float harmonic = 0;
    std::vector<GatherRay> rays;
    IrradianceRecord r = gather(x, receiver, rng, harmonic, rays);
    r.footprint = footprint;
    r.radius = record_radius(harmonic, footprint);
    receiver_gradient(x, rays, r);
    limit_gradients(r);
    r.px = px;
    r.py = py;
    r.signature = sig;
    return r;
  }

 private:
  const SceneFrame& frame_;
  const RenderOptions& o_;
  const PhotonMap& photons_;
  int theta_ = 0, phi_ = 0;
};

// A pixel's n emitter samples (u_pick, u1, u2) of sample_emitter: a jittered grid over (pick, u2)
// in a random cell order, u1 the pick's remainder within the chosen emitter's share of the power,
// so each emitter triangle's samples are stratified over its area as well.
void stratified_emitter_samples(const SceneFrame& frame, int n, Rng& rng, std::vector<glm::vec3>& out) {
  out.resize(std::size_t(n));
  if (frame.emitters.empty() || n <= 0) return;
  int side = int(std::ceil(std::sqrt(double(n))));
  std::vector<int> cell(std::size_t(side * side));
  for (std::size_t c = 0; c < cell.size(); ++c) cell[c] = int(c);
  for (std::size_t c = cell.size(); c > 1; --c) std::swap(cell[c - 1], cell[rng.next_u32() % c]);
  for (int i = 0; i < n; ++i) {
    int c = cell[std::size_t(i)];
    float a = (float(c % side) + rng.next_float()) / float(side);
    float b = (float(c / side) + rng.next_float()) / float(side);
    auto [index, p] = frame.pick_emitter(a);
    float lo = frame.emitter_cdf[index] - p;
    float u1 = p > 0 ? std::clamp((a - lo) / p, 0.0f, 1.0f) : a;
    out[std::size_t(i)] = glm::vec3(a, u1, b);
  }
}

// The width a pixel covers at distance t across the view direction.
float pixel_footprint(const Camera& camera, int height, float t) {
  return t * 2.0f * std::tan(0.5f * camera.yfov) / float(height);
}

// The pixels a camera ray may see an emissive triangle through: each emissive triangle's
// screen bounding box, a pixel wider on every side for rounding. Every pixel where a triangle
// reaches behind the camera plane, or where the boxes together would cover more than the image
// a few times over (then marking all is as cheap).
std::vector<std::uint8_t> emitter_pixels(const SceneFrame& frame, const Camera& camera, int width, int height) {
  std::size_t n = std::size_t(width) * std::size_t(height);
  std::vector<std::uint8_t> mask(n, 0);
  const SceneAsset& asset = frame.asset();
  glm::mat4 to_camera = glm::inverse(camera.camera_to_world);
  float tan_half = std::tan(0.5f * camera.yfov), aspect = float(width) / float(height);
  std::vector<std::array<int, 4>> boxes;
  double covered = 0;
  for (std::size_t t = 0; t < frame.triangles.size(); ++t) {
    if (!asset.material(asset.shapes[frame.triangle_shape[t]].material).emissive()) continue;
    float x0 = kInf, y0 = kInf, x1 = -kInf, y1 = -kInf;
    bool behind = false;
    for (int v = 0; v < 3; ++v) {
      glm::vec3 c = glm::vec3(to_camera * glm::vec4(frame.positions[frame.triangles[t][v]], 1.0f));
      if (!(c.z < -1e-6f * frame.scene_scale)) {
        behind = true;
        break;
      }
      float x = (c.x / -c.z / (tan_half * aspect) + 1.0f) * 0.5f * float(width);
      float y = (1.0f - c.y / -c.z / tan_half) * 0.5f * float(height);
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
    if (behind || !std::isfinite(x0 + x1 + y0 + y1)) {
      std::fill(mask.begin(), mask.end(), std::uint8_t(1));
      return mask;
    }
    int a0 = std::max(0, int(std::floor(x0)) - 1), a1 = std::min(width - 1, int(std::floor(x1)) + 1);
    int b0 = std::max(0, int(std::floor(y0)) - 1), b1 = std::min(height - 1, int(std::floor(y1)) + 1);
    if (a0 > a1 || b0 > b1) continue;  // off screen
    boxes.push_back({a0, b0, a1, b1});
    covered += double(a1 - a0 + 1) * double(b1 - b0 + 1);
    if (covered > 4.0 * double(n)) {
      std::fill(mask.begin(), mask.end(), std::uint8_t(1));
      return mask;
    }
  }
  for (const auto& b : boxes)
    for (int y = b[1]; y <= b[3]; ++y)
      std::fill(mask.begin() + std::ptrdiff_t(y) * width + b[0], mask.begin() + std::ptrdiff_t(y) * width + b[2] + 1,
                std::uint8_t(1));
  return mask;
}

}  // namespace

PhotonMapOptions photon_map_options(const RenderOptions& o) {
  PhotonMapOptions p;
  p.photons = o.fg.photons;
  p.k = o.fg.photon_k;
  p.max_bounces = o.max_bounces;
  p.roulette_start = o.roulette_start;
  p.seed = o.seed;
  return p;
}

RenderResult render_final_gather(const SceneFrame& frame, const Camera& camera, int width, int height,
                                 const RenderOptions& o, const PhotonMap& photons) {
  using Clock = std::chrono::steady_clock;
  RenderResult r(width, height, o.edit != nullptr);
  std::size_t n = std::size_t(width) * std::size_t(height);
  r.records.assign(n, 0.0f);
  bool indirect_light = o.max_bounces != 0;
  FinalGatherer fg(frame, o, photons);
  IrradianceCache cache(width, height, o.fg.max_spacing);

  // Records: a fixed order of lattices, coarse to fine; on each, the points no record covers yet
  // gather in parallel (read-only cache), then are added in lattice order unless one added before
  // them on the same lattice covers them.
  auto t0 = Clock::now();
  std::size_t record_gathers = 0;
  if (indirect_light) {
    struct Candidate {
      int px, py;
      bool make = false;
      IrradianceRecord record;
    };
    std::vector<std::array<int, 3>> passes;  // spacing, x parity, y parity
    for (int s = kTopSpacing; s >= 1; s /= 2)
      for (int p = 0; p < 4; ++p)
        if (s == kTopSpacing || p != 0) passes.push_back({s, p % 2, p / 2});
    Progress progress("irradiance cache", passes.size());
    for (const auto& pass : passes) {
      int s = pass[0], step = 2 * s;
      std::vector<Candidate> cand;
      for (int py = pass[2] * s; py < height; py += step)
        for (int px = pass[1] * s; px < width; px += step) cand.push_back({px, py, false, {}});
      parallel_chunks(cand.size(), 16, [&](std::size_t c0, std::size_t c1) {
        for (std::size_t c = c0; c < c1; ++c) {
          Candidate& cd = cand[c];
          Ray ray = camera.generate_ray(float(cd.px) + 0.5f, float(cd.py) + 0.5f, width, height);
          auto hit = frame.intersect(ray, 0.0f, kInf);
          if (!hit) continue;
          ShadingPoint x = make_shading_point(frame, frame.surface(hit->triangle, hit->b1, hit->b2), -ray.direction);
          EditReceiver receiver = o.edit ? o.edit->receiver(x.surface) : EditReceiver{};
          EditSignature sig = fg.signature(receiver);
          if (cache.lookup(x.surface.position, x.n, float(cd.px) + 0.5f, float(cd.py) + 0.5f, sig).weight > 0) continue;
          Rng rng(o.seed, kRecordStream + std::uint64_t(cd.py) * std::uint64_t(width) + std::uint64_t(cd.px));
          cd.record = fg.record(x, receiver, sig, pixel_footprint(camera, height, hit->t), cd.px, cd.py, rng);
          cd.make = true;
        }
      });
      for (auto& cd : cand) {
        if (!cd.make) continue;
        ++record_gathers;
        const IrradianceRecord& rec = cd.record;
        if (cache.lookup(rec.position, rec.normal, float(cd.px) + 0.5f, float(cd.py) + 0.5f, rec.signature).weight > 0)
          continue;
        cache.add(rec);
      }
      progress.advance(1);
    }
    progress.finish();
  }
  auto t1 = Clock::now();

  int spp = std::max(1, o.spp);
  int glossy_rays = std::max(1, (std::max(1, o.fg.glossy_rays) + spp - 1) / spp);
  int light_samples = std::max(1, o.fg.light_samples);
  int emission_samples = std::max(1, o.fg.emission_samples);
  // The light seen directly has its own camera rays only where an emitter can be seen.
  std::vector<std::uint8_t> sees_emitter;
  if (emission_samples > 1) sees_emitter = emitter_pixels(frame, camera, width, height);
  std::atomic<std::uint64_t> nonfinite{0}, fallback{0};
  Progress progress("final gathering", std::uint64_t(height));
  parallel_chunks(n, std::size_t(width) * std::size_t(kTileRows), [&](std::size_t begin, std::size_t end) {
    std::vector<glm::vec3> emitter_u;
    // Records gathered in this band of rows (one task, its pixels in order, so deterministic)
    // for sub-pixel samples no cached record covers; the band's later samples interpolate them.
    std::vector<IrradianceRecord> band_records;
    for (std::size_t pix = begin; pix < end; ++pix) {
      int px = int(pix % std::size_t(width)), py = int(pix / std::size_t(width));
      Rng rng(o.seed, pix);
      stratified_emitter_samples(frame, spp * light_samples, rng, emitter_u);
      write_first_hit_layers(frame, camera, width, height, pix, r);
      glm::vec3 emitted(0.0f), direct(0.0f), indirect(0.0f), edited(0.0f);
      std::uint64_t dropped = 0, fallbacks = 0;
      for (int s = 0; s < spp; ++s) {
        glm::vec2 off = stratified_pixel_offset(s, spp, rng);
        float sx = float(px) + off.x, sy = float(py) + off.y;
        Ray ray = camera.generate_ray(sx, sy, width, height);
        auto hit = frame.intersect(ray, 0.0f, kInf);
        if (!hit) continue;
        ShadingPoint x = make_shading_point(frame, frame.surface(hit->triangle, hit->b1, hit->b2), -ray.direction);
        glm::vec3 le = emission_samples == 1 ? emitted_radiance(frame, x) : glm::vec3(0.0f);
        DirectOptions d;
        d.emitter_samples = light_samples;
        d.emitter_u = emitter_u.data() + std::size_t(s) * std::size_t(light_samples);
        glm::vec3 ld = direct_lighting_with(frame, x.surface.position, x.ng, rng, d, [&](glm::vec3 wi) {
          return x.bsdf.eval(x.n, x.wo, wi) * std::max(0.0f, glm::dot(x.n, wi));
        });
        glm::vec3 li(0.0f), le_edit(0.0f);
        if (indirect_light) {
          EditReceiver receiver = o.edit ? o.edit->receiver(x.surface) : EditReceiver{};
          EditSignature sig = fg.signature(receiver);
          CacheLookup c = cache.lookup(x.surface.position, x.n, sx, sy, sig);
          if (c.weight <= 0) c = cache.lookup(x.surface.position, x.n, sx, sy, sig, 2.0f);
          if (c.weight <= 0) c = IrradianceCache::interpolate(band_records, x.surface.position, x.n, sig);
          if (c.weight <= 0) {
            // No record covers this sub-pixel point even at twice the radii: a gather of its own,
            // kept for the rest of the band only.
            band_records.push_back(fg.record(x, receiver, sig, pixel_footprint(camera, height, hit->t), px, py, rng));
            c.e = band_records.back().e;
            c.e_edit = band_records.back().e_edit;
            ++fallbacks;
          }
          glm::vec3 w = fg.irradiance_weight(x, false);
          li = w * c.e;
          le_edit = w * c.e_edit;
          if (x.bsdf.glossy()) {
            glm::vec3 g, ge;
            fg.glossy(x, receiver, glossy_rays, rng, g, ge);
            li += g;
            le_edit += ge;
          }
          if (o.edit && receiver.count > 0)
            le_edit = o.edit->view_scale(receiver) * (le_edit + o.edit->offset_term(receiver)) + o.edit->view_offset(receiver);
        }
        if (!finite3(le) || !finite3(ld) || !finite3(li) || !finite3(le_edit)) {
          ++dropped;
          continue;
        }
        emitted += le;
        direct += ld;
        indirect += li;
        edited += le_edit;
      }
      if (emission_samples > 1 && sees_emitter[pix]) {
        // The light seen directly needs only the camera ray: its own, denser stratified set.
        int m = spp * emission_samples;
        for (int s = 0; s < m; ++s) {
          glm::vec2 off = stratified_pixel_offset(s, m, rng);
          Ray ray = camera.generate_ray(float(px) + off.x, float(py) + off.y, width, height);
          auto hit = frame.intersect(ray, 0.0f, kInf);
          if (!hit) continue;
          const SceneAsset& asset = frame.asset();
          if (!asset.material(asset.shapes[frame.triangle_shape[hit->triangle]].material).emissive()) continue;
          glm::vec3 le = emitted_radiance(frame, make_shading_point(frame, frame.surface(hit->triangle, hit->b1, hit->b2), -ray.direction));
          if (finite3(le)) emitted += le / float(emission_samples);
          else ++dropped;
        }
      }
      float inv = 1.0f / float(spp);
      emitted *= inv;
      direct *= inv;
      indirect *= inv;
      edited *= inv;
      glm::vec3 shown = o.edit ? edited : indirect;
      if (o.edit) r.edit_effect[pix] = edited - indirect;
      r.direct[pix] = direct;
      r.indirect[pix] = shown;
      r.beauty[pix] = emitted + direct + shown;
      nonfinite += dropped;
      fallback += fallbacks;
    }
    progress.advance((end - begin) / std::size_t(width));
  });
  progress.finish();
  auto t2 = Clock::now();
  for (const auto& rec : cache.records()) r.records[std::size_t(rec.py) * std::size_t(width) + std::size_t(rec.px)] = 1.0f;
  r.nonfinite_samples = nonfinite;
  r.primary_rays = std::uint64_t(n) * std::uint64_t(spp);
  r.fg.cache_seconds = std::chrono::duration<double>(t1 - t0).count();
  r.fg.gather_seconds = std::chrono::duration<double>(t2 - t1).count();
  r.fg.photons = photons.size();
  r.fg.photon_bytes = photons.bytes();
  r.fg.records = cache.records().size();
  r.fg.record_gathers = record_gathers;
  r.fg.fallback_gathers = fallback;
  r.fg.cache_bytes = cache.bytes();
  return r;
}

std::vector<glm::vec3> gather_final_gather_radiance(const SceneFrame& frame, const GatherSet& gather,
                                                    const RenderOptions& o, const PhotonMap& photons, int samples) {
  std::size_t m = gather.size();
  std::vector<glm::vec3> b(m, glm::vec3(0.0f));
  if (o.max_bounces == 0) return b;
  FinalGatherer fg(frame, o, photons);
  parallel_chunks(m, 64, [&](std::size_t j0, std::size_t j1) {
    for (std::size_t j = j0; j < j1; ++j) {
      Rng rng(o.seed, kGatherRadianceStream + j);
      Ray ray = ray_onto_gather_sample(frame, gather, j);
      auto hit = frame.intersect(ray, 0.0f, kInf);
      if (!hit) continue;
      ShadingPoint y = make_shading_point(frame, frame.surface(hit->triangle, hit->b1, hit->b2), -ray.direction);
      glm::vec3 sum(0.0f);
      for (int s = 0; s < std::max(1, samples); ++s) sum += fg.leaving(y, rng);
      glm::vec3 v = sum / float(std::max(1, samples));
      if (finite3(v)) b[j] = v;
    }
  });
  return b;
}

}  // namespace icheat
