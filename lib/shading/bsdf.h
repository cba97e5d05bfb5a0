// The BRDF every integrator shares (DESIGN §3): Lambert diffuse weighted by (1 − F) of the
// dielectric specular layer, GGX lobe with α = roughness²,
// F0 = mix(F0(ior)·specularColor·specularFactor, baseColor, metallic), F0(ior) = ((ior−1)/(ior+1))²
// (0.04 at glTF's default ior 1.5; KHR_materials_ior sets ior, Blender writes 1.45: 0.0337).
#pragma once

#include <array>
#include <glm/glm.hpp>

#include "scene/material.h"

namespace icheat {

// A material resolved at one surface point (texture looked up).
struct Bsdf {
  glm::vec3 diffuse_color{0.0f};  // baseColor·(1 − metallic)
  glm::vec3 f0_dielectric{0.04f};
  glm::vec3 f0_metal{0.0f};        // baseColor
  float metallic = 0.0f;
  float specular_weight = 1.0f;  // specularFactor
  float alpha = 1.0f;            // GGX α = roughness², clamped away from 0
  bool has_specular() const { return specular_weight > 0.0f || metallic > 0.0f; }
  // Whether the glossy lobe matters (DESIGN §3 "glossy"): roughness below ~0.6 with weight.
  bool glossy() const { return has_specular() && alpha < 0.36f; }
  // The albedo layer's value (a denoiser's guide): diffuse colour plus the specular F0 share.
  glm::vec3 layer_albedo() const {
    return diffuse_color + (1.0f - metallic) * specular_weight * f0_dielectric + metallic * f0_metal;
  }

  // f_r(wo, wi) for unit vectors in the local frame where n = (0,0,1) is NOT assumed:
  // the normal is passed explicitly. Zero when either direction is below the surface.
  glm::vec3 eval(glm::vec3 n, glm::vec3 wo, glm::vec3 wi) const;
};

// Directional albedo a(μ) = ∫ f_r(ω, ω_i) cosθ_i dω_i for a direction ω at cosθ = μ (by
// reciprocity also the fraction of light arriving from μ that leaves in all directions),
// tabulated at μ = k/(N−1), linear in between. B(g) uses it to turn the full BRDF into
// the energy-equivalent diffuse lobe a(μ_i)/π (DESIGN §3: B(g) is treated as diffuse).
struct AlbedoTable {
  static constexpr int kNodes = 8;
  std::array<glm::vec3, kNodes> a{};
  glm::vec3 at(float mu) const;
  glm::vec3 hemispherical() const;  // 2∫ a(μ) μ dμ: the fraction of uniform light reflected
};

// The BRDF of a material at a point whose textures have been looked up (material_inputs).
Bsdf resolve_bsdf(const Material& material, const MaterialInputs& inputs);
// Reflectance at normal incidence of a dielectric of index `ior` in air.
float dielectric_f0(float ior);

// GGX pieces shared by evaluation and sampling.
float ggx_d(float n_dot_h, float alpha);
float smith_g1(float n_dot_v, float alpha);
glm::vec3 schlick_fresnel(glm::vec3 f0, float v_dot_h);

}  // namespace icheat
