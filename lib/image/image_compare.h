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

// `image` box-filtered (area weights) to w×h; the same aspect ratio is the caller's to check.
RgbImage resample(const RgbImage& image, int w, int h);

// The edit effect ΔL of one estimator against another's (DESIGN §4, "Estimators that must agree"): per channel the
// difference of the image means as a fraction of the reference's mean |ΔL|, and the relative RMSE of ΔL over RGB.
struct EffectError {
  glm::dvec3 mean_difference{0.0};  // (mean ΔL − mean ΔL_ref) / mean |ΔL_ref|, per channel
  glm::dvec3 mean_abs{0.0};         // mean |ΔL_ref| per channel
  double relative_rmse = 0;
};
// InputError if sizes differ or the reference effect is zero in a channel.
EffectError compare_effects(const RgbImage& effect, const RgbImage& reference, const std::string& label);

// A side-by-side 8-bit sRGB PNG of two linear images and their difference: a | b | |a − b| × difference_gain, all at
// 2^exposure_stops. InputError if sizes differ.
inline constexpr float kComparisonDifferenceGain = 4.0f;  // what inspect --compare shows the difference at
void write_comparison_png(const std::string& path, const RgbImage& a, const RgbImage& b, float exposure_stops,
                          float difference_gain, const std::string& label);

}  // namespace icheat
