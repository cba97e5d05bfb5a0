// render-final's integrators over one frame: `direct` (direct light at the pixel-centre
// view samples, the preview of the foundation) and `path` (the unbiased reference:
// path tracing with next-event estimation and MIS, DESIGN §10).
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sampling/gather.h"
#include "scene/scene.h"

namespace icheat {

class EditField;

enum class Integrator { Direct, Path };

struct RenderOptions {
  Integrator integrator = Integrator::Path;
  int spp = 16;            // samples per pixel (path) / emitter samples per pixel (direct)
  int max_bounces = -1;    // indirect bounces; -1 = unlimited (Russian roulette ends paths)
  std::uint64_t seed = 1;
  int roulette_start = 3;  // reflections before Russian roulette may stop a path
  // Path: the edit applied to the indirect light of the camera path's first surface point
  // (DESIGN §4): the light leaving the next vertex y times S(v, g(y)) ∘ s^g, plus o^g, the
  // offset term at the first point, then the view vectors. Direct light is never edited. It
  // draws no random numbers: with and without an edit the same seed traces the same paths.
  const EditField* edit = nullptr;
};

// Linear radiance layers, row-major, y = 0 at the top.
struct RenderResult {
  int width = 0, height = 0;
  std::vector<glm::vec3> beauty;    // emitted + direct + indirect
  std::vector<glm::vec3> direct;    // light after exactly one reflection
  std::vector<glm::vec3> indirect;  // light after two or more reflections
  std::vector<glm::vec3> albedo;    // first-hit diffuse colour plus specular F0 share
  std::vector<glm::vec3> normal;    // first-hit shading normal (world), 0 where nothing is seen
  std::vector<float> depth;         // first-hit distance along the ray, 0 where nothing is seen
  std::vector<glm::vec3> edit_effect;  // with an edit: edited minus unedited indirect (indirect holds the edited)
  std::uint64_t nonfinite_samples = 0;  // guarded and dropped; reported, never written
  std::uint64_t primary_rays = 0;
};

// B(g_j) by the path tracer itself: the radiance leaving each gather sample along its normal,
// its own emission excluded, with `max_bounces` (as RenderOptions) less one reflection, so it is
// what a camera path at max_bounces sees leaving its second vertex. `paths` per sample.
std::vector<glm::vec3> gather_path_radiance(const SceneFrame& frame, const GatherSet& gather, const RenderOptions& options,
                                            int paths);

RenderResult render(const SceneFrame& frame, const Camera& camera, int width, int height, const RenderOptions& options);

}  // namespace icheat
