// EXR layer reading (OpenImageIO) and image error measures.
#include "image/image_compare.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace icheat {

FloatImage read_image(const std::string& path, const std::string& context) {
  std::string named_by = context.empty() ? "" : " (named by " + context + ")";
  auto input = OIIO::ImageInput::open(path);
  if (!input) throw InputError(path, "cannot be read as an image" + named_by + ": " + OIIO::geterror());
  const OIIO::ImageSpec& spec = input->spec();
  FloatImage img;
  img.width = spec.width;
  img.height = spec.height;
  img.channels = spec.nchannels;
  img.channel_names = spec.channelnames;
  img.pixels.resize(std::size_t(spec.width) * spec.height * spec.nchannels);
  if (!input->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, img.pixels.data()))
    throw InputError(path, "cannot read pixels" + named_by + ": " + input->geterror());
  return img;
}

RgbImage read_exr_rgb(const std::string& path, const std::string& layer) {
  FloatImage all = read_image(path);
  std::string prefix = layer.empty() ? "" : layer + ".";
  int index[3];
  const char* names[3] = {"R", "G", "B"};
  for (int c = 0; c < 3; ++c) {
    auto it = std::find(all.channel_names.begin(), all.channel_names.end(), prefix + names[c]);
    if (it == all.channel_names.end()) throw InputError(path, "has no channel '" + prefix + names[c] + "'");
    index[c] = int(it - all.channel_names.begin());
  }
  RgbImage img;
  img.width = all.width;
  img.height = all.height;
  img.pixels.resize(std::size_t(all.width) * all.height);
  for (std::size_t p = 0; p < img.pixels.size(); ++p)
    for (int c = 0; c < 3; ++c) img.pixels[p][c] = all.pixels[p * std::size_t(all.channels) + std::size_t(index[c])];
  return img;
}

ImageError compare_images(const RgbImage& a, const RgbImage& b, const std::string& label) {
  if (a.width != b.width || a.height != b.height)
    throw InputError(label, "image sizes differ: " + std::to_string(a.width) + "x" + std::to_string(a.height) + " vs " +
                                std::to_string(b.width) + "x" + std::to_string(b.height));
  ImageError e;
  double se = 0, sb = 0;
  for (std::size_t p = 0; p < a.pixels.size(); ++p) {
    for (int c = 0; c < 3; ++c) {
      double d = double(a.pixels[p][c]) - double(b.pixels[p][c]);
      se += d * d;
      sb += double(b.pixels[p][c]) * b.pixels[p][c];
      e.mean_a += a.pixels[p][c];
      e.mean_b += b.pixels[p][c];
    }
  }
  double n = 3.0 * double(std::max<std::size_t>(1, a.pixels.size()));
  e.mean_a /= n;
  e.mean_b /= n;
  e.relative_rmse = sb > 0 ? std::sqrt(se / sb) : 0.0;
  e.relative_mean_difference = e.mean_b != 0 ? (e.mean_a - e.mean_b) / e.mean_b : 0.0;
  return e;
}

}  // namespace icheat
