// An image as float channels: what the stages that take images as input (painted masks)
// receive, without linking image I/O themselves. The image library (image/image_compare.h)
// reads files into it; a tool that reads images hands that reader down as an ImageReader.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace icheat {

struct FloatImage {
  int width = 0, height = 0, channels = 0;
  std::vector<std::string> channel_names;
  std::vector<float> pixels;  // interleaved, row 0 at the top
};

// `image` resampled to w×h (same channels), each output pixel the area-weighted mean of the
// input over its footprint: a box filter, exact for integer factors down. Where the
// footprint is under one input pixel (enlarging), bilinear at the pixel centre instead, so
// an enlarged mask stays smooth rather than blocky. Same size returns the input.
FloatImage resample(const FloatImage& image, int w, int h);

// Whether w×h has the aspect ratio of `image`, to within a pixel of either size.
bool same_aspect(const FloatImage& image, int w, int h);

// Reads `path` (`context` names what asked for it, for messages); InputError on failure.
using ImageReader = std::function<FloatImage(const std::string& path, const std::string& context)>;

}  // namespace icheat
