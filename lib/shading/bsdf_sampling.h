// Importance sampling of the shared BRDF (shading/bsdf.h): cosine-weighted diffuse and
// GGX visible-normal sampling (Heitz 2018), mixed by an estimate of each lobe's weight.
#pragma once

#include <glm/glm.hpp>

#include "shading/bsdf.h"

namespace icheat {

struct BsdfSample {
  glm::vec3 wi{0.0f};
  glm::vec3 f{0.0f};  // f_r(wo, wi)
  float pdf = 0.0f;   // solid angle
};

// Samples wi given wo and the shading normal n; pdf 0 means no valid sample.
BsdfSample sample_bsdf(const Bsdf& bsdf, glm::vec3 n, glm::vec3 wo, float u_lobe, float u1, float u2);
// The density sample_bsdf has for wi (for multiple importance sampling).
float bsdf_pdf(const Bsdf& bsdf, glm::vec3 n, glm::vec3 wo, glm::vec3 wi);

// The directional albedo table of a BRDF, by importance sampling with a fixed stratified
// pattern (deterministic). Exact ρ for a pure Lambert lobe.
AlbedoTable directional_albedo(const Bsdf& bsdf);

// An orthonormal basis with n as its third axis (Duff et al. 2017).
void orthonormal_basis(glm::vec3 n, glm::vec3& t, glm::vec3& b);

}  // namespace icheat
