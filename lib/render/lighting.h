// Direct lighting: punctual lights (exact, one shadow ray each) and emissive triangles
// (area sampling by power), the next-event estimation every integrator shares.
#pragma once

#include <glm/glm.hpp>

#include "core/rng.h"
#include "scene/material.h"
#include "scene/scene.h"

namespace icheat {

// A surface point ready for shading: reflection is two-sided, so the normals are turned
// toward the outgoing direction; emission stays one-sided by winding (DESIGN §3).
struct ShadingPoint {
  SurfacePoint surface;
  glm::vec3 n{0.0f};   // shading normal on the side of wo
  glm::vec3 ng{0.0f};  // geometric normal on the side of wo
  glm::vec3 wo{0.0f};  // unit, toward the viewer
  Bsdf bsdf;
  bool front_face = true;  // wo is on the winding's front side
};

ShadingPoint make_shading_point(const SceneFrame& frame, const SurfacePoint& sp, glm::vec3 wo);

// Radiance emitted by the surface toward wo (zero from the back of a one-sided emitter).
glm::vec3 emitted_radiance(const SceneFrame& frame, const ShadingPoint& p);

// Incident radiance from one punctual light at x (zero if occluded): Li and direction.
struct PunctualIncidence {
  glm::vec3 radiance{0.0f};  // W/(m²·sr)·sr = irradiance at normal incidence
  glm::vec3 wi{0.0f};
  float distance = 0.0f;
};
PunctualIncidence punctual_incidence(const SceneFrame& frame, const PunctualLight& light, glm::vec3 x, glm::vec3 ng);

// A point sampled on the emissive triangles by power.
struct EmitterSample {
  glm::vec3 position{0.0f}, normal{0.0f}, radiance{0.0f};
  float pdf_area = 0.0f;  // probability density per unit area (pick · 1/area)
  std::size_t emitter = 0;
};
EmitterSample sample_emitter(const SceneFrame& frame, float u_pick, float u1, float u2);
// Area density with which sample_emitter would have produced a point on `triangle`.
float emitter_pdf_area(const SceneFrame& frame, std::uint32_t triangle);

struct DirectOptions {
  int emitter_samples = 1;  // shadow rays to area lights per call
  bool include_punctual = true;
  bool include_emitters = true;
};

// Outgoing radiance at p toward wo from direct light only, estimated with light
// sampling alone (no MIS): used for previews and for B(g) of gather samples.
glm::vec3 direct_lighting(const SceneFrame& frame, const ShadingPoint& p, Rng& rng, const DirectOptions& options);

}  // namespace icheat
