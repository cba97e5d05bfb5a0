// Writing relight's images.
#include "image/relight_output.h"

#include <vector>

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

}  // namespace icheat
