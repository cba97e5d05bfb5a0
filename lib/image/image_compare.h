// Reading an RGB layer of an EXR back and comparing two images: the error measures
// every benchmark reports (relative RMSE and image-mean difference).
#pragma once

#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "io/float_image.h"

namespace icheat {

// Any image OpenImageIO reads, all channels as float, interleaved: the one image reader.
// InputError naming the file (and `context`, e.g. the spec that named it) on failure.
FloatImage read_image(const std::string& path, const std::string& context = "");

struct RgbImage {
  int width = 0, height = 0;
  std::vector<glm::vec3> pixels;
};

// Reads channels `layer`.R/G/B (or R,G,B when `layer` is empty); InputError naming the
// file and the missing channel otherwise.
RgbImage read_exr_rgb(const std::string& path, const std::string& layer = "");

struct ImageError {
  double relative_rmse = 0;        // sqrt(mean |a−b|²) / sqrt(mean |b|²), over RGB
  double mean_a = 0, mean_b = 0;   // image means (average of RGB)
  double relative_mean_difference = 0;  // (mean_a − mean_b) / mean_b
};

// `b` is the reference. InputError if sizes differ.
ImageError compare_images(const RgbImage& a, const RgbImage& b, const std::string& label);

}  // namespace icheat
