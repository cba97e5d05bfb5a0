// EXR and PNG writers over OpenImageIO, through AtomicOutput.
#include "image/image.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
#include <set>
#include <stdexcept>

#include "core/atomic_file.h"
#include "core/error.h"

namespace icheat {
namespace {

void check_dimensions(int width, int height, std::size_t channels, std::size_t values) {
  if (width <= 0 || height <= 0) throw std::logic_error("image size must be positive");
  if (values != std::size_t(width) * std::size_t(height) * channels)
    throw std::logic_error("image data has " + std::to_string(values) + " values, expected width × height × " +
                           std::to_string(channels));
}

void apply_metadata(OIIO::ImageSpec& spec, const nlohmann::json& metadata) {
  if (metadata.is_null()) return;
  if (!metadata.is_object()) throw std::logic_error("image metadata must be a JSON object");
  for (const auto& [key, value] : metadata.items()) {
    if (value.is_string())
      spec.attribute(key, value.get<std::string>());
    else if (value.is_number_integer() && value.get<double>() >= INT32_MIN && value.get<double>() <= INT32_MAX)
      spec.attribute(key, value.get<int>());
    else if (value.is_number())
      spec.attribute(key, value.get<float>());
    else
      spec.attribute(key, value.dump());
  }
}

// Writes one image to an AtomicOutput, so a failure leaves neither the target nor a temporary.
void write_image(const std::string& path, const OIIO::ImageSpec& spec, OIIO::TypeDesc format, const void* pixels) {
  AtomicOutput out(path);
  auto writer = OIIO::ImageOutput::create(out.temp_path());
  if (!writer) throw RuntimeError(path, "no image writer for this extension: " + OIIO::geterror());
  if (!writer->open(out.temp_path(), spec) || !writer->write_image(format, pixels) || !writer->close())
    throw RuntimeError(path, "cannot write image: " + writer->geterror());
  out.commit();
}

}  // namespace

void write_exr(const std::string& path, int width, int height, const std::vector<std::string>& channel_names,
               std::span<const float> pixels, const nlohmann::json& metadata) {
  if (channel_names.empty()) throw std::logic_error("write_exr: no channels");
  std::set<std::string> unique(channel_names.begin(), channel_names.end());
  if (unique.size() != channel_names.size() || unique.count("")) throw std::logic_error("write_exr: bad channel names");
  check_dimensions(width, height, channel_names.size(), pixels.size());
  // No tool writes a non-finite value: a NaN or an overflow is reported where it arose, with the channel and the
  // first pixel, instead of reaching a compositor.
  std::size_t k = channel_names.size(), bad = 0, first = 0;
  for (std::size_t i = 0; i < pixels.size(); ++i)
    if (!std::isfinite(pixels[i]) && bad++ == 0) first = i;
  if (bad)
    throw RuntimeError(path, std::to_string(bad) + " values are not finite (first: channel '" + channel_names[first % k] +
                                 "' at pixel " + std::to_string(first / k % std::size_t(width)) + "," +
                                 std::to_string(first / k / std::size_t(width)) +
                                 "; radiance beyond single precision, or NaN); nothing written");

  OIIO::ImageSpec spec(width, height, static_cast<int>(channel_names.size()), OIIO::TypeDesc::FLOAT);
  spec.channelnames = channel_names;
  // Only a channel literally named "A" is the default layer's alpha; OIIO would otherwise guess.
  auto alpha = std::find(channel_names.begin(), channel_names.end(), "A");
  spec.alpha_channel = alpha == channel_names.end() ? -1 : static_cast<int>(alpha - channel_names.begin());
  spec.attribute("compression", "zip");
  // OIIO stamps the current time unless DateTime is set; an empty one writes none, so the
  // same pixels and metadata give the same bytes (DESIGN §7).
  spec.attribute("DateTime", "");
  apply_metadata(spec, metadata);
  write_image(path, spec, OIIO::TypeDesc::FLOAT, pixels.data());
}

unsigned char linear_to_srgb8(float linear) {
  if (!(linear > 0.f)) return 0;  // also NaN
  if (linear >= 1.f) return 255;
  double encoded = linear <= 0.0031308f ? 12.92 * linear : 1.055 * std::pow(double(linear), 1.0 / 2.4) - 0.055;
  return static_cast<unsigned char>(std::lround(std::clamp(encoded, 0.0, 1.0) * 255.0));
}

void write_png(const std::string& path, int width, int height, int channels, std::span<const float> pixels,
               float exposure_stops, const nlohmann::json& metadata) {
  if (channels < 1 || channels > 4) throw std::logic_error("write_png: 1 to 4 channels");
  check_dimensions(width, height, std::size_t(channels), pixels.size());
  const bool has_alpha = channels == 2 || channels == 4;
  const float scale = std::exp2(exposure_stops);
  std::vector<unsigned char> bytes(pixels.size());
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    bool is_alpha = has_alpha && int(i % channels) == channels - 1;
    float v = pixels[i];
    if (is_alpha)
      bytes[i] = static_cast<unsigned char>(std::lround(std::clamp(std::isnan(v) ? 0.f : v, 0.f, 1.f) * 255.f));
    else
      bytes[i] = linear_to_srgb8(v * scale);
  }
  OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
  spec.channelnames = default_channel_names(channels);
  if (channels == 2) spec.channelnames = {"Y", "A"};
  spec.alpha_channel = has_alpha ? channels - 1 : -1;
  // The values are straight (unpremultiplied), as PNG stores them; without this OIIO would
  // divide them by alpha on the way out.
  if (has_alpha) spec.attribute("oiio:UnassociatedAlpha", 1);
  apply_metadata(spec, metadata);
  write_image(path, spec, OIIO::TypeDesc::UINT8, bytes.data());
}

std::vector<std::string> default_channel_names(int count, const std::string& layer) {
  if (count < 1 || count > 4) throw std::logic_error("default_channel_names: 1 to 4 channels");
  static const char* kRgba[] = {"R", "G", "B", "A"};
  std::vector<std::string> names;
  std::string prefix = layer.empty() ? "" : layer + ".";
  if (count == 1) return {prefix + "Y"};
  for (int c = 0; c < count; ++c) names.push_back(prefix + kRgba[c]);
  return names;
}

}  // namespace icheat
