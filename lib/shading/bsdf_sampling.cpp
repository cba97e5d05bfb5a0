// BRDF sampling.
#include "shading/bsdf_sampling.h"

#include <algorithm>
#include <cmath>

#include "core/math.h"

namespace icheat {
namespace {

// Probability of choosing the specular lobe: its Fresnel-weighted share at normal-ish
// incidence, kept away from 0 and 1 when both lobes exist so neither is starved.
float specular_probability(const Bsdf& b, float n_dot_o) {
  if (!b.has_specular()) return 0.0f;
  glm::vec3 fd = b.specular_weight * schlick_fresnel(b.f0_dielectric, n_dot_o);
  glm::vec3 fm = schlick_fresnel(b.f0_metal, n_dot_o);
  float ws = luminance((1.0f - b.metallic) * fd + b.metallic * fm);
  float wd = luminance(b.diffuse_color * (glm::vec3(1.0f) - fd));
  if (wd <= 0.0f) return 1.0f;
  if (ws <= 0.0f) return 0.0f;
  return std::clamp(ws / (ws + wd), 0.1f, 0.9f);
}

float vndf_pdf(const Bsdf& b, glm::vec3 n, glm::vec3 wo, glm::vec3 wi) {
  float n_dot_o = glm::dot(n, wo);
  if (n_dot_o <= 0.0f) return 0.0f;
  glm::vec3 h = wo + wi;
  float len = glm::length(h);
  if (!(len > 0.0f)) return 0.0f;
  h /= len;
  return smith_g1(n_dot_o, b.alpha) * ggx_d(glm::dot(n, h), b.alpha) / (4.0f * n_dot_o);
}
}  // namespace

void orthonormal_basis(glm::vec3 n, glm::vec3& t, glm::vec3& b) {
  float sign = std::copysign(1.0f, n.z);
  float a = -1.0f / (sign + n.z);
  float c = n.x * n.y * a;
  t = glm::vec3(1.0f + sign * n.x * n.x * a, sign * c, -sign * n.x);
  b = glm::vec3(c, sign + n.y * n.y * a, -n.y);
}

float bsdf_pdf(const Bsdf& bsdf, glm::vec3 n, glm::vec3 wo, glm::vec3 wi) {
  float n_dot_o = glm::dot(n, wo), n_dot_i = glm::dot(n, wi);
  if (n_dot_o <= 0.0f || n_dot_i <= 0.0f) return 0.0f;
  float ps = specular_probability(bsdf, n_dot_o);
  float pdf = (1.0f - ps) * n_dot_i / kPi;
  if (ps > 0.0f) pdf += ps * vndf_pdf(bsdf, n, wo, wi);
  return pdf;
}

BsdfSample sample_bsdf(const Bsdf& bsdf, glm::vec3 n, glm::vec3 wo, float u_lobe, float u1, float u2) {
  BsdfSample s;
  float n_dot_o = glm::dot(n, wo);
  if (n_dot_o <= 0.0f) return s;
  glm::vec3 t, b;
  orthonormal_basis(n, t, b);
  float ps = specular_probability(bsdf, n_dot_o);
  if (u_lobe < ps) {
    // Visible normals: stretch wo, sample the projected disk, unstretch.
    glm::vec3 v_local(glm::dot(wo, t), glm::dot(wo, b), n_dot_o);
    glm::vec3 vh = glm::normalize(glm::vec3(bsdf.alpha * v_local.x, bsdf.alpha * v_local.y, v_local.z));
    float lensq = vh.x * vh.x + vh.y * vh.y;
    glm::vec3 t1 = lensq > 0 ? glm::vec3(-vh.y, vh.x, 0.0f) / std::sqrt(lensq) : glm::vec3(1, 0, 0);
    glm::vec3 t2 = glm::cross(vh, t1);
    float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
    float p1 = r * std::cos(phi), p2 = r * std::sin(phi);
    float sh = 0.5f * (1.0f + vh.z);
    p2 = (1.0f - sh) * std::sqrt(std::max(0.0f, 1.0f - p1 * p1)) + sh * p2;
    glm::vec3 nh = p1 * t1 + p2 * t2 + std::sqrt(std::max(0.0f, 1.0f - p1 * p1 - p2 * p2)) * vh;
    glm::vec3 h_local = glm::normalize(glm::vec3(bsdf.alpha * nh.x, bsdf.alpha * nh.y, std::max(1e-6f, nh.z)));
    glm::vec3 h = h_local.x * t + h_local.y * b + h_local.z * n;
    s.wi = glm::reflect(-wo, h);
  } else {
    float r = std::sqrt(u1), phi = 2.0f * kPi * u2;
    float x = r * std::cos(phi), y = r * std::sin(phi), z = std::sqrt(std::max(0.0f, 1.0f - u1));
    s.wi = x * t + y * b + z * n;
  }
  s.pdf = bsdf_pdf(bsdf, n, wo, s.wi);
  if (!(s.pdf > 0.0f) || !std::isfinite(s.pdf)) return BsdfSample{};
  s.f = bsdf.eval(n, wo, s.wi);
  return s;
}

AlbedoTable directional_albedo(const Bsdf& bsdf) {
  AlbedoTable table;
  if (!bsdf.has_specular()) {
    table.a.fill(bsdf.diffuse_color);
    return table;
  }
  // Both lobes sampled on a fixed 16×16 stratified pattern each, combined with the
  // multi-sample balance heuristic: deterministic, and good for sharp and broad lobes.
  constexpr int kSide = 16;
  glm::vec3 n(0.0f, 0.0f, 1.0f);
  for (int k = 0; k < AlbedoTable::kNodes; ++k) {
    float mu = std::max(0.02f, float(k) / float(AlbedoTable::kNodes - 1));
    glm::vec3 wo(std::sqrt(std::max(0.0f, 1.0f - mu * mu)), 0.0f, mu);
    float ps = specular_probability(bsdf, mu);
    bool lobe_active[2] = {ps > 0.0f, ps < 1.0f};  // specular, diffuse
    glm::dvec3 sum(0.0);
    for (int lobe = 0; lobe < 2; ++lobe) {
      if (!lobe_active[lobe]) continue;
      for (int i = 0; i < kSide; ++i)
        for (int j = 0; j < kSide; ++j) {
          float u1 = (float(i) + 0.5f) / kSide, u2 = (float(j) + 0.5f) / kSide;
          BsdfSample s = sample_bsdf(bsdf, n, wo, lobe == 0 ? 0.0f : 0.99999f, u1, u2);
          if (!(s.pdf > 0)) continue;
          double pdf_d = lobe_active[1] ? double(s.wi.z) / kPi : 0.0;
          double pdf_s = lobe_active[0] ? double(vndf_pdf(bsdf, n, wo, s.wi)) : 0.0;
          double denominator = double(kSide * kSide) * (pdf_d + pdf_s);
          if (denominator > 0) sum += glm::dvec3(s.f * s.wi.z) / denominator;
        }
    }
    table.a[k] = glm::min(glm::vec3(sum), glm::vec3(1.0f));
  }
  return table;
}

}  // namespace icheat
