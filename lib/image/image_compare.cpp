// EXR layer reading (OpenImageIO) and image error measures.
#include "image/image_compare.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "image/image.h"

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

RgbImage resample(const RgbImage& image, int w, int h) {
  FloatImage f{image.width, image.height, 3, {"R", "G", "B"}, {}};
  f.pixels.reserve(image.pixels.size() * 3);
  for (const auto& p : image.pixels) f.pixels.insert(f.pixels.end(), {p.x, p.y, p.z});
  FloatImage r = resample(f, w, h);
  RgbImage out{w, h, std::vector<glm::vec3>(std::size_t(w) * std::size_t(h))};
  for (std::size_t i = 0; i < out.pixels.size(); ++i)
    out.pixels[i] = glm::vec3(r.pixels[3 * i], r.pixels[3 * i + 1], r.pixels[3 * i + 2]);
  return out;
}

EffectError compare_effects(const RgbImage& effect, const RgbImage& reference, const std::string& label) {
  if (effect.width != reference.width || effect.height != reference.height)
    throw InputError(label, "image sizes differ: " + std::to_string(effect.width) + "x" + std::to_string(effect.height) +
                                " vs " + std::to_string(reference.width) + "x" + std::to_string(reference.height));
  EffectError e;
  glm::dvec3 sum(0.0), sum_ref(0.0);
  double se = 0, sr = 0;
  for (std::size_t p = 0; p < effect.pixels.size(); ++p) {
    glm::dvec3 a(effect.pixels[p]), b(reference.pixels[p]);
    sum += a;
    sum_ref += b;
    e.mean_abs += glm::abs(b);
    glm::dvec3 d = a - b;
    se += glm::dot(d, d);
    sr += glm::dot(b, b);
  }
  double n = double(std::max<std::size_t>(1, effect.pixels.size()));
  e.mean_abs /= n;
  for (int c = 0; c < 3; ++c) {
    if (!(e.mean_abs[c] > 0)) throw InputError(label, "the reference edit effect is zero in channel " + std::to_string(c));
    e.mean_difference[c] = (sum[c] - sum_ref[c]) / n / e.mean_abs[c];
  }
  e.relative_rmse = std::sqrt(se / sr);
  return e;
}

void write_comparison_png(const std::string& path, const RgbImage& a, const RgbImage& b, float exposure_stops,
                          float difference_gain, const std::string& label) {
  if (a.width != b.width || a.height != b.height)
    throw InputError(label, "image sizes differ: " + std::to_string(a.width) + "x" + std::to_string(a.height) + " vs " +
                                std::to_string(b.width) + "x" + std::to_string(b.height));
  std::size_t w = std::size_t(a.width), h = std::size_t(a.height);
  std::vector<float> rgb(3 * 3 * w * h);
  for (std::size_t y = 0; y < h; ++y)
    for (std::size_t x = 0; x < w; ++x) {
      glm::vec3 pa = a.pixels[y * w + x], pb = b.pixels[y * w + x];
      glm::vec3 panel[3] = {pa, pb, difference_gain * glm::abs(pa - pb)};
      for (std::size_t k = 0; k < 3; ++k)
        for (int c = 0; c < 3; ++c) rgb[3 * (y * 3 * w + k * w + x) + std::size_t(c)] = panel[k][c];
    }
  write_png(path, int(3 * w), int(h), 3, rgb, exposure_stops);
}

}  // namespace icheat
