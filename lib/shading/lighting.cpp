// Direct lighting estimators.
#include "shading/lighting.h"

#include <algorithm>
#include <cmath>

namespace icheat {

ShadingPoint make_shading_point(const SceneFrame& frame, const SurfacePoint& sp, glm::vec3 wo) {
  ShadingPoint p;
  p.surface = sp;
  p.wo = wo;
  p.front_face = glm::dot(sp.geometric_normal, wo) >= 0;
  float flip = p.front_face ? 1.0f : -1.0f;
  p.ng = sp.geometric_normal * flip;
  p.n = sp.shading_normal * flip;
  const Material& mat = frame.asset().material(sp.material);
  p.bsdf = resolve_bsdf(mat, material_inputs(mat, frame.asset().textures, sp.uv));
  return p;
}

glm::vec3 emitted_radiance(const SceneFrame& frame, const ShadingPoint& p) {
  const Material& mat = frame.asset().material(p.surface.material);
  if (!mat.emissive() || (!p.front_face && !mat.double_sided)) return glm::vec3(0.0f);
  return material_emission(mat, frame.asset().textures, p.surface.uv);
}

PunctualIncidence punctual_incidence(const SceneFrame& frame, const PunctualLight& light, glm::vec3 x, glm::vec3 ng) {
  PunctualIncidence out;
  glm::vec3 li = light.color * light.intensity;
  if (light.type == LightType::Directional) {
    out.wi = -light.direction;
    out.distance = std::numeric_limits<float>::infinity();
    if (glm::dot(out.wi, ng) <= 0) return out;
    glm::vec3 origin = x + ng * (1e-5f * frame.scene_scale);
    if (frame.occluded(origin, out.wi, 0.0f, std::numeric_limits<float>::infinity())) return out;
    out.radiance = li;
    return out;
  }
  glm::vec3 d = light.position - x;
  float r2 = glm::dot(d, d);
  if (!(r2 > 0)) return out;
  float r = std::sqrt(r2);
  out.wi = d / r;
  out.distance = r;
  if (glm::dot(out.wi, ng) <= 0) return out;
  float attenuation = 1.0f / r2;
  if (light.range > 0) {
    // glTF's recommended smooth window: clamp(1 − (r/range)⁴, 0, 1)².
    float q = r / light.range;
    float w = std::clamp(1.0f - q * q * q * q, 0.0f, 1.0f);
    attenuation *= w * w;
  }
  if (light.type == LightType::Spot) {
    // KHR_lights_punctual reference cone falloff.
    float cos_outer = std::cos(light.outer_cone), cos_inner = std::cos(light.inner_cone);
    float scale = 1.0f / std::max(0.001f, cos_inner - cos_outer);
    float cd = glm::dot(light.direction, -out.wi);
    float a = std::clamp((cd - cos_outer) * scale, 0.0f, 1.0f);
    attenuation *= a * a;
  }
  if (attenuation <= 0) return out;
  if (!frame.visible(x, ng, light.position, -out.wi)) return out;
  out.radiance = li * attenuation;
  return out;
}

EmitterSample sample_emitter(const SceneFrame& frame, float u_pick, float u1, float u2) {
  EmitterSample s;
  if (frame.emitters.empty()) return s;
  auto [index, p_pick] = frame.pick_emitter(u_pick);
  const EmissiveTriangle& e = frame.emitters[index];
  const glm::uvec3& tri = frame.triangles[e.triangle];
  glm::vec3 a = frame.positions[tri.x], b = frame.positions[tri.y], c = frame.positions[tri.z];
  float su = std::sqrt(u1);
  float b1 = 1.0f - su, b2 = u2 * su;  // uniform over the triangle's area
  s.position = a + b1 * (b - a) + b2 * (c - a);
  s.normal = glm::normalize(glm::cross(b - a, c - a));
  s.radiance = e.radiance;
  if (e.textured) {
    const Material& mat = frame.asset().material(frame.asset().shapes[frame.triangle_shape[e.triangle]].material);
    s.radiance = material_emission(mat, frame.asset().textures, frame.texcoords_at(e.triangle, b1, b2));
  }
  s.pdf_area = p_pick / e.area;
  s.emitter = index;
  return s;
}

float emitter_pdf_area(const SceneFrame& frame, std::uint32_t triangle) {
  auto it = std::lower_bound(frame.emitters.begin(), frame.emitters.end(), triangle,
                             [](const EmissiveTriangle& e, std::uint32_t t) { return e.triangle < t; });
  if (it == frame.emitters.end() || it->triangle != triangle) return 0.0f;
  std::size_t i = std::size_t(it - frame.emitters.begin());
  float prev = i ? frame.emitter_cdf[i - 1] : 0.0f;
  return (frame.emitter_cdf[i] - prev) / it->area;
}

glm::vec3 direct_lighting(const SceneFrame& frame, const ShadingPoint& p, Rng& rng, const DirectOptions& options) {
  return direct_lighting_with(frame, p.surface.position, p.ng, rng, options, [&](glm::vec3 wi) {
    return p.bsdf.eval(p.n, p.wo, wi) * std::max(0.0f, glm::dot(p.n, wi));
  });
}

}  // namespace icheat
