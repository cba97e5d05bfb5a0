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

// Reads `path` (`context` names what asked for it, for messages); InputError on failure.
using ImageReader = std::function<FloatImage(const std::string& path, const std::string& context)>;

}  // namespace icheat
