// BRDF evaluation: the GGX pieces, Bsdf::eval and the directional-albedo table.
#include "shading/bsdf.h"

#include <algorithm>
#include <cmath>

#include "core/math.h"

namespace icheat {

Bsdf resolve_bsdf(const Material& m, const MaterialInputs& in) {
  Bsdf b;
  glm::vec3 base = in.base_color;
  b.metallic = std::clamp(in.metallic, 0.0f, 1.0f);
  b.diffuse_color = base * (1.0f - b.metallic);
  b.f0_dielectric = glm::min(glm::vec3(dielectric_f0(m.ior)) * m.specular_color, glm::vec3(1.0f));
  b.f0_metal = base;
  b.specular_weight = std::clamp(m.specular_factor, 0.0f, 1.0f);
  float r = std::clamp(in.roughness, 0.0f, 1.0f);
  // α below ~1e-3 makes D a near-delta the estimators cannot sample stably; 0.02 ≈ mirror.
  b.alpha = std::max(r * r, 0.02f * 0.02f);
  return b;
}

float dielectric_f0(float ior) {
  // In double, so glTF's default 1.5 gives exactly the float 0.04 the BRDF always used.
  double r = (double(ior) - 1.0) / (double(ior) + 1.0);
  return float(r * r);
}

float ggx_d(float n_dot_h, float alpha) {
  if (n_dot_h <= 0.0f) return 0.0f;
  float a2 = alpha * alpha;
  float d = n_dot_h * n_dot_h * (a2 - 1.0f) + 1.0f;
  return a2 / (kPi * d * d);
}

float smith_g1(float n_dot_v, float alpha) {
  if (n_dot_v <= 0.0f) return 0.0f;
  float a2 = alpha * alpha;
  float c2 = n_dot_v * n_dot_v;
  return 2.0f * n_dot_v / (n_dot_v + std::sqrt(a2 + (1.0f - a2) * c2));
}

glm::vec3 schlick_fresnel(glm::vec3 f0, float v_dot_h) {
  float m = std::clamp(1.0f - v_dot_h, 0.0f, 1.0f);
  float m2 = m * m;
  return f0 + (glm::vec3(1.0f) - f0) * (m2 * m2 * m);
}

glm::vec3 Bsdf::eval(glm::vec3 n, glm::vec3 wo, glm::vec3 wi) const {
  float n_dot_o = glm::dot(n, wo), n_dot_i = glm::dot(n, wi);
  if (n_dot_o <= 0.0f || n_dot_i <= 0.0f) return glm::vec3(0.0f);
  glm::vec3 diffuse = diffuse_color * (1.0f / kPi);
  if (!has_specular()) return diffuse;
  glm::vec3 h = glm::normalize(wo + wi);
  float v_dot_h = std::max(glm::dot(wo, h), 0.0f);
  float spec = ggx_d(glm::dot(n, h), alpha) * smith_g1(n_dot_o, alpha) * smith_g1(n_dot_i, alpha) /
               (4.0f * n_dot_o * n_dot_i);
  // glTF: material = mix(dielectric, metal, metallic) with dielectric = mix(diffuse,
  // specular, specularFactor·F) and metal = F_metal·specular. diffuse_color already
  // carries the (1 − metallic) factor.
  glm::vec3 f_dielectric = specular_weight * schlick_fresnel(f0_dielectric, v_dot_h);
  glm::vec3 f_metal = schlick_fresnel(f0_metal, v_dot_h);
  return diffuse * (glm::vec3(1.0f) - f_dielectric) + ((1.0f - metallic) * f_dielectric + metallic * f_metal) * spec;
}

glm::vec3 AlbedoTable::at(float mu) const {
  float x = std::clamp(mu, 0.0f, 1.0f) * float(kNodes - 1);
  int k = std::min(int(x), kNodes - 2);
  float t = x - float(k);
  return a[k] * (1.0f - t) + a[k + 1] * t;
}

glm::vec3 AlbedoTable::hemispherical() const {
  // Exact for the piecewise-linear a(μ): 2∫ a(μ) μ dμ, segment by segment.
  glm::vec3 sum(0.0f);
  float h = 1.0f / float(kNodes - 1);
  for (int k = 0; k + 1 < kNodes; ++k) {
    float m0 = float(k) * h, m1 = float(k + 1) * h;
    // ∫ over [m0,m1] of (a0 (m1−μ) + a1 (μ−m0))/h · μ dμ
    float w0 = (m1 * (m1 * m1 - m0 * m0) / 2 - (m1 * m1 * m1 - m0 * m0 * m0) / 3) / h;
    float w1 = ((m1 * m1 * m1 - m0 * m0 * m0) / 3 - m0 * (m1 * m1 - m0 * m0) / 2) / h;
    sum += a[k] * w0 + a[k + 1] * w1;
  }
  return 2.0f * sum;
}

}  // namespace icheat
