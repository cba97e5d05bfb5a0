// Primary rays through pixel centres.
#include "sampling/view_samples.h"

#include <limits>

#include "core/error.h"
#include "core/parallel.h"

namespace icheat {

ViewSet trace_view_samples(const SceneFrame& frame, const Camera& camera, int width, int height) {
  ViewSet set;
  set.width = width;
  set.height = height;
  std::size_t n = std::size_t(width) * std::size_t(height);
  std::vector<std::optional<ViewSample>> per_pixel(n);
  parallel_chunks(n, 1024, [&](std::size_t begin, std::size_t end) {
    for (std::size_t p = begin; p < end; ++p) {
      int x = int(p % std::size_t(width)), y = int(p / std::size_t(width));
      Ray ray = camera.generate_ray(float(x) + 0.5f, float(y) + 0.5f, width, height);
      auto hit = frame.intersect(ray, 0.0f, std::numeric_limits<float>::infinity());
      if (!hit) continue;
      ViewSample v;
      v.pixel = std::uint32_t(p);
      v.surface = frame.surface(hit->triangle, hit->b1, hit->b2);
      v.bary = {hit->b1, hit->b2};
      v.wo = -ray.direction;
      per_pixel[p] = v;
    }
  });
  set.pixel_sample.assign(n, -1);
  for (std::size_t p = 0; p < n; ++p) {
    if (!per_pixel[p]) continue;
    set.pixel_sample[p] = std::int32_t(set.samples.size());
    set.samples.push_back(*per_pixel[p]);
  }
  return set;
}

void restore_view_surfaces(ViewSet& views, const SceneFrame& frame, const std::string& file) {
  for (std::size_t i = 0; i < views.samples.size(); ++i) {
    ViewSample& v = views.samples[i];
    if (v.surface.triangle >= frame.triangles.size())
      throw InputError(file, "view sample " + std::to_string(i) + " names triangle " + std::to_string(v.surface.triangle) +
                                 ", the scene has " + std::to_string(frame.triangles.size()));
    glm::vec3 stored = v.surface.position;
    v.surface = frame.surface(v.surface.triangle, v.bary.x, v.bary.y);
    if (glm::length(v.surface.position - stored) > 1e-4f * frame.scene_scale)
      throw InputError(file, "view sample " + std::to_string(i) + " does not lie on this scene at this frame");
  }
}

}  // namespace icheat
