// The sweep driver.
#include "relight/sweep.h"

#include <algorithm>
#include <cmath>

#include "core/math.h"
#include "core/stopwatch.h"

namespace icheat {
PunctualLight swept_light(const PunctualLight& base, glm::vec3 centre, SweepMode mode, int f, int frames) {
  PunctualLight l = base;
  if (mode == SweepMode::Scale) {
    double t = frames > 1 ? double(f) / double(frames - 1) : 0.0;
    l.intensity = float(double(base.intensity) * (0.1 + 1.9 * t));
    return l;
  }
  double angle = 2.0 * kPiD * double(f) / double(std::max(frames, 1));
  float c = float(std::cos(angle)), s = float(std::sin(angle));
  auto rotate = [&](glm::vec3 v) { return glm::vec3(c * v.x + s * v.z, v.y, -s * v.x + c * v.z); };
  l.position = centre + rotate(base.position - centre);
  l.direction = rotate(base.direction);
  return l;
}

SweepStats run_sweep(Relighter& relighter, std::size_t light, SweepMode mode, int frames,
                     const std::function<void(int, const RelightImage&)>& on_frame) {
  SceneFrame& frame = relighter.frame();
  if (light >= frame.lights.size()) throw std::invalid_argument("run_sweep: no such light");
  PunctualLight base = frame.lights[light];
  glm::vec3 centre = 0.5f * (frame.bounds_min + frame.bounds_max);
  relighter.hold_all_lights_but(light);
  SweepStats stats;
  stats.frames = frames;
  for (int f = 0; f < frames; ++f) {
    frame.lights[light] = swept_light(base, centre, mode, f, frames);
    auto start = Clock::now();
    double cpu_start = process_cpu_seconds();
    RelightImage img = relighter.relight_swept();
    stats.seconds += seconds_since(start);
    stats.cpu_seconds += process_cpu_seconds() - cpu_start;
    const RelightTimings& t = img.timings;
    stats.timings.direct += t.direct;
    stats.timings.gather += t.gather;
    stats.timings.bounces += t.bounces;
    stats.timings.transform += t.transform;
    stats.timings.product += t.product;
    stats.timings.edit_product += t.edit_product;
    stats.product_seconds += img.product_seconds();
    stats.coefficients_read += img.coefficients_read;
    stats.bytes_read += img.bytes_read();
    if (on_frame) on_frame(f, img);
  }
  frame.lights[light] = base;
  return stats;
}

}  // namespace icheat
