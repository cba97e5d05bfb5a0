// render-final's integrators over one frame: `direct` (direct light at the pixel-centre
// view samples, the preview of the foundation), `path` (the unbiased reference:
// path tracing with next-event estimation and MIS, DESIGN §10) and `fg` (final gathering
// over a photon map with an irradiance cache, the production integrator, render/final_gather.h).
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/rng.h"
#include "sampling/gather.h"
#include "scene/scene.h"

namespace icheat {

class EditField;
class PhotonMap;

enum class Integrator { Direct, Path, FinalGather };

// Final gathering's settings (DESIGN §10, "Final gathering").
struct FinalGatherOptions {
  int rays = 256;              // gather rays per irradiance record (cosine-stratified, θ × φ = M × πM)
  int glossy_rays = 32;        // per pixel, BRDF-sampled, for the glossy lobe of glossy materials
  int light_samples = 4;       // area-light samples per camera sample, stratified over the pixel's spp × light_samples
  int emission_samples = 16;   // camera rays per camera sample for the light seen directly (emission only, traced only where an emitter can be seen; 1: the shaded samples')
  std::size_t photons = 50000;  // emitted into the global photon map
  int photon_k = 64;           // photons per density estimate
  float accuracy = 0.3f;       // record radius = accuracy × harmonic mean distance of its gather rays
  float min_spacing = 1.5f;    // record radius bounds in pixels (Tabellion and Lamorlette's spacing bound)
  float max_spacing = 24.0f;
};

struct RenderOptions {
  Integrator integrator = Integrator::Path;
  int spp = 16;            // samples per pixel (path) / emitter samples per pixel (direct)
  int max_bounces = -1;    // indirect bounces; -1 = unlimited (Russian roulette ends paths)
  std::uint64_t seed = 1;
  int roulette_start = 3;  // reflections before Russian roulette may stop a path
  // Path: every camera sample through the pixel centre (the point a view sample is), not
  // stratified over the pixel. The pixel is then the same point estimate as the relight
  // preview's, so the two compare pixel by pixel at silhouettes too (DESIGN §4). The random
  // numbers drawn are the same as with stratified samples.
  bool pixel_centre = false;
  // Path: the edit applied to the indirect light of the camera path's first surface point
  // (DESIGN §4): the light leaving the next vertex y times S(v, g(y)) ∘ s^g, plus o^g, the
  // offset term at the first point, then the view vectors. Direct light is never edited. It
  // draws no random numbers: with and without an edit the same seed traces the same paths.
  const EditField* edit = nullptr;
  FinalGatherOptions fg;
  // FinalGather: the frame's photon map, when the caller built it (for B(g) of an edit's
  // offset term); null: render builds it.
  const PhotonMap* photons = nullptr;
};

// Where final gathering spent its time and memory.
struct FinalGatherStats {
  double photon_seconds = 0, cache_seconds = 0, gather_seconds = 0;
  std::size_t photons = 0, records = 0, record_gathers = 0, fallback_gathers = 0;
  std::size_t photon_bytes = 0, cache_bytes = 0;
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
  std::vector<float> records;  // FinalGather: irradiance records made at each pixel's centre ray (0 or 1)
  FinalGatherStats fg;

  // Every per-pixel layer of a width x height frame, zeroed; edit_effect only when `edited`.
  RenderResult(int width, int height, bool edited);
  RenderResult() = default;
};

// B(g_j) by the path tracer itself: the radiance leaving each gather sample along its normal,
// its own emission excluded, with `max_bounces` (as RenderOptions) less one reflection, so it is
// what a camera path at max_bounces sees leaving its second vertex. `paths` per sample.
std::vector<glm::vec3> gather_path_radiance(const SceneFrame& frame, const GatherSet& gather, const RenderOptions& options,
                                            int paths);

// Stratified sample s of n within a pixel: a jittered grid of ⌈√n⌉² cells, the first n cells
// in a fixed order.
glm::vec2 stratified_pixel_offset(int s, int n, Rng& rng);
// The ray onto gather sample j along its normal, from just above it: how both integrators
// estimate B(g_j), the light leaving the sample toward its normal.
Ray ray_onto_gather_sample(const SceneFrame& frame, const GatherSet& gather, std::size_t j);
// The albedo, normal and depth layers at pixel `pix` from its centre ray (the view sample).
void write_first_hit_layers(const SceneFrame& frame, const Camera& camera, int width, int height, std::size_t pix,
                            RenderResult& r);

RenderResult render(const SceneFrame& frame, const Camera& camera, int width, int height, const RenderOptions& options);

}  // namespace icheat
