// Light sweeps: one light animated over frames, relit per frame, for interactive-rate measurements.
#pragma once

#include <cstdint>
#include <functional>
#include <glm/glm.hpp>

#include "relight/engine.h"
#include "scene/scene.h"

namespace icheat {

enum class SweepMode { Rotate, Scale };

// Light `base` at sweep frame f of `frames`: Rotate turns its position (and direction) about the vertical (+y) axis
// through `centre` by 2π·f/frames; Scale multiplies its intensity by 0.1 + 1.9·f/(frames − 1) (0.1× to 2×).
PunctualLight swept_light(const PunctualLight& base, glm::vec3 centre, SweepMode mode, int f, int frames);

struct SweepStats {
  int frames = 0;
  double seconds = 0.0;          // relight compute of all frames (the per-frame callback excluded)
  double product_seconds = 0.0;  // of which the sparse products
  double cpu_seconds = 0.0;      // CPU seconds of all threads over the same frames
  RelightTimings timings;        // the frames' stages, summed
  std::uint64_t coefficients_read = 0;
  double bytes_read = 0.0;
  double frames_per_second() const { return seconds > 0 ? frames / seconds : 0.0; }
  double bandwidth() const { return product_seconds > 0 ? bytes_read / product_seconds : 0.0; }
};

// Animates frame.lights[light] over `frames` frames and calls on_frame(f, image) for each (which may write it).
SweepStats run_sweep(Relighter& relighter, std::size_t light, SweepMode mode, int frames,
                     const std::function<void(int, const RelightImage&)>& on_frame);

}  // namespace icheat
