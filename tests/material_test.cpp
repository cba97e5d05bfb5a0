// The shared BRDF (scene/material.h) against the glTF 2.0 metallic-roughness model written out independently here,
// in double: Schlick's Fresnel, the GGX distribution, separable Smith masking, and the layering of
// KHR_materials_specular's dielectric over Lambert and the metal lobe.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "shading/bsdf.h"

using namespace icheat;

namespace {

constexpr double kPi = 3.14159265358979323846;
using D3 = glm::dvec3;

// F = F0 + (1 − F0)(1 − v·h)^5.
D3 fresnel(D3 f0, double v_dot_h) { return f0 + (D3(1.0) - f0) * std::pow(1.0 - v_dot_h, 5.0); }

// glTF 2.0 Appendix B: f = mix(dielectric, metal, metallic), dielectric = mix(Lambert(c_diff), specular,
// specularFactor·F_d) with F0_d = min(((ior−1)/(ior+1))²·specularColor, 1) (KHR_materials_ior) and c_diff = baseColor; metal = F_m·specular with
// F0_m = baseColor; specular = D·G/(4 n·l n·v), D the GGX distribution and G the separable Smith masking, α = r².
D3 gltf_brdf(const Material& m, D3 n, D3 v, D3 l) {
  double nv = glm::dot(n, v), nl = glm::dot(n, l);
  if (nv <= 0 || nl <= 0) return D3(0.0);
  D3 base(m.base_color);
  double alpha = std::max(double(m.roughness) * m.roughness, 0.02 * 0.02), a2 = alpha * alpha;
  D3 h = glm::normalize(v + l);
  double nh = glm::dot(n, h), vh = glm::dot(v, h);
  double d = a2 / (kPi * std::pow(nh * nh * (a2 - 1.0) + 1.0, 2.0));
  auto g1 = [&](double c) { return 2.0 * c / (c + std::sqrt(a2 + (1.0 - a2) * c * c)); };
  double specular = d * g1(nv) * g1(nl) / (4.0 * nv * nl);
  double f0 = std::pow((double(m.ior) - 1.0) / (double(m.ior) + 1.0), 2.0);
  D3 f_d = double(m.specular_factor) * fresnel(glm::min(f0 * D3(m.specular_color), D3(1.0)), vh);
  D3 dielectric = base / kPi * (D3(1.0) - f_d) + f_d * specular;
  D3 metal = fresnel(base, vh) * specular;
  return (1.0 - m.metallic) * dielectric + double(m.metallic) * metal;
}

D3 direction(double theta, double phi, D3 n, D3 t) {
  D3 b = glm::cross(n, t);
  return std::cos(theta) * n + std::sin(theta) * (std::cos(phi) * t + std::sin(phi) * b);
}

}  // namespace

TEST(Material, SchlickFresnelIsF0PlusOneMinusF0TimesTheFifthPower) {
  for (glm::vec3 f0 : {glm::vec3(0.04f), glm::vec3(0.9f, 0.6f, 0.1f), glm::vec3(0.0f), glm::vec3(1.0f)})
    for (double c : {1.0, 0.9, 0.7, 0.5, 0.3, 0.1, 0.0}) {
      D3 want = fresnel(D3(f0), c);
      glm::vec3 got = schlick_fresnel(f0, float(c));
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(got[k], want[k], 1e-6) << "f0 " << f0[k] << " v.h " << c;
    }
  // Out of range cosines clamp: normal incidence gives F0, grazing gives 1.
  EXPECT_NEAR(schlick_fresnel(glm::vec3(0.04f), 1.5f).x, 0.04f, 1e-7f);
  EXPECT_NEAR(schlick_fresnel(glm::vec3(0.04f), -0.5f).x, 1.0f, 1e-6f);
}

TEST(Material, DielectricF0FollowsTheIndexOfRefraction) {
  EXPECT_EQ(dielectric_f0(1.5f), 0.04f);  // glTF's fixed value, to the bit: default materials shade as before
  EXPECT_NEAR(dielectric_f0(1.45f), 0.0337359f, 1e-6f);
  EXPECT_EQ(dielectric_f0(1.0f), 0.0f);
  Material m;
  m.ior = 1.45f;
  m.specular_color = glm::vec3(1.0f, 2.0f, 100.0f);
  Bsdf b = resolve_bsdf(m, material_inputs(m, {}, {}));
  EXPECT_NEAR(b.f0_dielectric.x, 0.0337359f, 1e-6f);
  EXPECT_NEAR(b.f0_dielectric.y, 2.0f * 0.0337359f, 2e-6f);
  EXPECT_EQ(b.f0_dielectric.z, 1.0f);  // clamped
}

TEST(Material, BsdfEvalMatchesTheGltfMetallicRoughnessModel) {
  Material plastic;
  plastic.name = "plastic";
  plastic.base_color = glm::vec3(0.8f, 0.4f, 0.2f);
  plastic.metallic = 0.0f;
  plastic.roughness = 0.5f;
  Material metal;
  metal.name = "metal";
  metal.base_color = glm::vec3(0.95f, 0.64f, 0.54f);
  metal.metallic = 1.0f;
  metal.roughness = 0.3f;
  Material mixed;  // half metal, a tinted and weakened dielectric layer (KHR_materials_specular)
  mixed.name = "mixed";
  mixed.base_color = glm::vec3(0.3f, 0.7f, 0.5f);
  mixed.metallic = 0.5f;
  mixed.roughness = 0.25f;
  mixed.specular_factor = 0.5f;
  mixed.specular_color = glm::vec3(1.0f, 0.5f, 2.0f);
  Material lambert;  // specularFactor 0 leaves pure Lambert
  lambert.name = "lambert";
  lambert.base_color = glm::vec3(0.5f);
  lambert.metallic = 0.0f;
  lambert.specular_factor = 0.0f;
  Material blender = plastic;  // Blender's exporter writes KHR_materials_ior 1.45 on every material
  blender.name = "blender";
  blender.ior = 1.45f;
  Material gem = mixed;  // a high index whose tinted F0 clamps at 1 in one channel
  gem.name = "gem";
  gem.ior = 2.42f;
  gem.specular_color = glm::vec3(1.0f, 0.5f, 8.0f);
  // A tilted normal, so nothing assumes n = +z.
  D3 n = glm::normalize(D3(0.3, 0.2, 0.93)), t = glm::normalize(glm::cross(n, D3(1, 0, 0)));
  struct Pair {
    double theta_o, phi_o, theta_i, phi_i;
  };
  const Pair pairs[] = {{0.0, 0.0, 0.3, 1.0},   {0.5, 0.0, 0.5, kPi},  // near the mirror direction
                        {0.7, 0.3, 0.2, 2.0},   {1.2, 0.0, 1.3, 3.0},  // grazing, near the mirror
                        {1.45, 1.0, 0.1, 4.0},  {0.9, 2.0, 0.9, 2.5}};
  for (const Material* m : {&plastic, &metal, &mixed, &lambert, &blender, &gem}) {
    Bsdf b = resolve_bsdf(*m, material_inputs(*m, {}, {}));
    for (const Pair& p : pairs) {
      // The reference takes the float directions eval sees: near the mirror direction the peak is steep enough
      // that rounding the inputs alone moves it by 1e-4.
      glm::vec3 nf(n), wo(direction(p.theta_o, p.phi_o, n, t)), wi(direction(p.theta_i, p.phi_i, n, t));
      D3 want = gltf_brdf(*m, D3(nf), D3(wo), D3(wi));
      glm::vec3 got = b.eval(nf, wo, wi);
      // eval runs in float: at the peak of a sharp lobe 1 − (n·h)² is a few float steps of n·h against α² = 0.004,
      // about 1e-4 relative. A Fresnel exponent of 4 instead of 5 moves these values by 0.4% or more.
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(got[k], want[k], 1e-4 * want[k] + 1e-7) << m->name << " channel " << k;
      // Reciprocity.
      glm::vec3 swapped = b.eval(nf, wi, wo);
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(swapped[k], got[k], 2e-5f * got[k] + 1e-7f);
    }
    // Below the surface on either side: zero.
    D3 below = direction(2.0, 0.5, n, t), above = direction(0.4, 0.0, n, t);
    EXPECT_EQ(b.eval(glm::vec3(n), glm::vec3(above), glm::vec3(below)), glm::vec3(0.0f));
    EXPECT_EQ(b.eval(glm::vec3(n), glm::vec3(below), glm::vec3(above)), glm::vec3(0.0f));
  }
}
