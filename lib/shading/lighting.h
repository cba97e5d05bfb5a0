// Direct lighting: punctual lights (exact, one shadow ray each) and emissive triangles
// (area sampling by power), the next-event estimation every integrator shares.
#pragma once

#include <algorithm>
#include <cmath>
#include <glm/glm.hpp>

#include "core/rng.h"
#include "shading/bsdf.h"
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
  // When set, emitter sample k uses emitter_u[k] = (u_pick, u1, u2) of sample_emitter instead
  // of drawing them (a caller's stratified set); the rng is then not drawn from.
  const glm::vec3* emitter_u = nullptr;
};

// Direct light reflected at x: Σ over punctual lights and `emitter_samples` area-light
// samples of reflect(wi)·Li, where reflect(wi) = f_r(wi)·cosθ_i is supplied by the
// caller (a full BRDF at view samples, a diffuse-equivalent lobe at gather samples).
template <class Reflect>
glm::vec3 direct_lighting_with(const SceneFrame& frame, glm::vec3 x, glm::vec3 ng, Rng& rng, const DirectOptions& options,
                               const Reflect& reflect) {
  glm::vec3 total(0.0f);
  if (options.include_punctual) {
    for (const auto& light : frame.lights) {
      PunctualIncidence inc = punctual_incidence(frame, light, x, ng);
      if (inc.radiance == glm::vec3(0.0f)) continue;
      total += reflect(inc.wi) * inc.radiance;
    }
  }
  if (options.include_emitters && !frame.emitters.empty() && options.emitter_samples > 0) {
    glm::vec3 sum(0.0f);
    // Up to 16 samples at a time: their shadow rays share the origin x, so they are traced as one coherent packet.
    // Each sample's numbers are drawn, and the unoccluded ones summed, in sample order, as one ray at a time would.
    glm::vec3 contribution[16];
    bool live[16];
    for (int k0 = 0; k0 < options.emitter_samples; k0 += 16) {
      int count = std::min(16, options.emitter_samples - k0);
      ShadowPacket16 packet;
      int rays = 0;
      for (int a = 0; a < count; ++a) {
        int k = k0 + a;
        live[a] = false;
        float u_pick, u1, u2;
        if (options.emitter_u) {
          u_pick = options.emitter_u[k].x, u1 = options.emitter_u[k].y, u2 = options.emitter_u[k].z;
        } else {
          // Stratify the pick across the samples of this call.
          u_pick = (float(k) + rng.next_float()) / float(options.emitter_samples);
          u1 = rng.next_float(), u2 = rng.next_float();
        }
        EmitterSample s = sample_emitter(frame, u_pick, u1, u2);
        glm::vec3 d = s.position - x;
        float r2 = glm::dot(d, d);
        if (!(r2 > 0)) continue;
        glm::vec3 wi = d / std::sqrt(r2);
        float cos_e = -glm::dot(s.normal, wi);
        if (glm::dot(ng, wi) <= 0) continue;
        if (cos_e <= 0 && !frame.emitters[s.emitter].double_sided) continue;
        live[a] = true;
        contribution[a] = reflect(wi) * s.radiance * (std::abs(cos_e) / (r2 * s.pdf_area));
        glm::vec3 origin, direction;
        float length;
        // Touching points (no segment) see each other, as SceneFrame::visible has it.
        if (frame.visibility_segment(x, ng, s.position, s.normal, origin, direction, length)) {
          if (count == 1) {
            live[a] = !frame.occluded(origin, direction, 0.0f, length);
          } else {
            packet.set(a, origin, direction, length);
            ++rays;
          }
        }
      }
      if (rays) frame.occluded16(packet);
      for (int a = 0; a < count; ++a)
        if (live[a] && !packet.occluded[a]) sum += contribution[a];
    }
    total += sum / float(options.emitter_samples);
  }
  return total;
}

// Outgoing radiance at p toward wo from direct light only, estimated with light
// sampling alone (no MIS): the direct preview.
glm::vec3 direct_lighting(const SceneFrame& frame, const ShadingPoint& p, Rng& rng, const DirectOptions& options);

}  // namespace icheat
