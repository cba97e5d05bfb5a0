// View samples (DESIGN §3): the surface point seen through the centre of each pixel.
#pragma once

#include <cstdint>
#include <string>
#include <glm/glm.hpp>
#include <vector>

#include "scene/scene.h"

namespace icheat {

struct ViewSample {
  std::uint32_t pixel = 0;  // y * width + x
  SurfacePoint surface;     // parametric location (triangle, shape) and geometry
  glm::vec3 wo{0.0f};       // unit, toward the eye
  glm::vec2 bary{0.0f};     // barycentrics (b1, b2) on surface.triangle: the parametric location
};


struct ViewSet {
  int width = 0, height = 0;
  std::vector<ViewSample> samples;        // in pixel order
  std::vector<std::int32_t> pixel_sample; // sample index per pixel, -1 where nothing is seen
};

// One ray through each pixel centre; deterministic, parallel over rows.
ViewSet trace_view_samples(const SceneFrame& frame, const Camera& camera, int width, int height);

// Rebuilds the full surface points of view samples read from a file (which stores only
// the parametric location, position and direction) on `frame`; InputError naming `file`
// if a triangle does not exist or the position disagrees (a transport of another scene).
void restore_view_surfaces(ViewSet& views, const SceneFrame& frame, const std::string& file);

}  // namespace icheat
