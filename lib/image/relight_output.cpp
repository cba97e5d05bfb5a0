// Writing relight's images.
#include "image/relight_output.h"

#include <vector>

#include <optional>

#include "core/atomic_file.h"
#include "core/error.h"
#include "image/image.h"

namespace icheat {
void write_relight_exr(const std::string& path, const ViewSet& views, const RelightImage& img,
                       const nlohmann::json& metadata) {
  std::vector<std::string> names = {"R", "G", "B"};
  for (const char* layer : {"direct", "indirect", "edited_indirect"})
    for (const char* c : {"R", "G", "B"}) names.push_back(std::string(layer) + "." + c);
  std::size_t pixels = std::size_t(views.width) * std::size_t(views.height), k = names.size();
  std::vector<float> data(pixels * k, 0.0f);
  for (std::size_t i = 0; i < views.samples.size(); ++i) {
    float* p = &data[std::size_t(views.samples[i].pixel) * k];
    glm::vec3 layers[4] = {img.emitted[i] + img.direct[i] + img.edited_indirect[i], img.direct[i], img.indirect[i],
                           img.edited_indirect[i]};
    for (int l = 0; l < 4; ++l)
      for (int c = 0; c < 3; ++c) p[3 * l + c] = layers[l][c];
  }
  write_exr(path, views.width, views.height, names, data, metadata);
}

void write_relight_png(const std::string& path, const ViewSet& views, const RelightImage& img, float exposure_stops) {
  std::vector<float> rgb(std::size_t(views.width) * std::size_t(views.height) * 3, 0.0f);
  for (std::size_t i = 0; i < views.samples.size(); ++i) {
    glm::vec3 beauty = img.emitted[i] + img.direct[i] + img.edited_indirect[i];
    for (int c = 0; c < 3; ++c) rgb[3 * std::size_t(views.samples[i].pixel) + std::size_t(c)] = beauty[c];
  }
  write_png(path, views.width, views.height, 3, rgb, exposure_stops);
}

void write_relight_outputs(const std::string& exr, const std::string& png, const ViewSet& views,
                           const RelightImage& image, const nlohmann::json& metadata, float exposure_stops) {
  // A failure names the output asked for, not its temporary.
  auto named = [](const Error& e, const AtomicOutput& out) {
    return Error(e.code(), e.file() == out.temp_path() ? out.path() : e.file(), e.fact());
  };
  AtomicOutput exr_out(exr);
  try {
    write_relight_exr(exr_out.temp_path(), views, image, metadata);
  } catch (const Error& e) {
    throw named(e, exr_out);
  }
  std::optional<AtomicOutput> png_out;
  if (!png.empty()) {
    png_out.emplace(png);
    try {
      write_relight_png(png_out->temp_path(), views, image, exposure_stops);
    } catch (const Error& e) {
      throw named(e, *png_out);
    }
  }
  exr_out.commit();
  if (png_out) png_out->commit();
}

}  // namespace icheat
