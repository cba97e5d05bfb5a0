// Writing render-final's images.
#include "image/render_output.h"

#include <vector>

#include "image/image.h"

namespace icheat {

void write_render_exr(const std::string& path, const RenderResult& r, const nlohmann::json& metadata) {
  std::vector<std::string> names = {"R", "G", "B"};
  for (const char* layer : {"direct", "indirect", "albedo"})
    for (const char* c : {"R", "G", "B"}) names.push_back(std::string(layer) + "." + c);
  for (const char* c : {"X", "Y", "Z"}) names.push_back(std::string("normal.") + c);
  names.push_back("depth.Z");
  bool edited = !r.edit_effect.empty();
  if (edited)
    for (const char* c : {"R", "G", "B"}) names.push_back(std::string("edit_effect.") + c);
  bool records = !r.records.empty();
  if (records) names.push_back("records.Y");
  std::size_t n = std::size_t(r.width) * r.height, k = names.size();
  std::vector<float> pixels(n * k);
  for (std::size_t i = 0; i < n; ++i) {
    float* p = &pixels[i * k];
    const glm::vec3* layers[] = {&r.beauty[i], &r.direct[i], &r.indirect[i], &r.albedo[i], &r.normal[i]};
    for (int l = 0; l < 5; ++l)
      for (int c = 0; c < 3; ++c) p[3 * l + c] = (*layers[l])[c];
    p[15] = r.depth[i];
    if (edited)
      for (int c = 0; c < 3; ++c) p[16 + c] = r.edit_effect[i][c];
    if (records) p[k - 1] = r.records[i];
  }
  write_exr(path, r.width, r.height, names, pixels, metadata);
}

void write_render_png(const std::string& path, const RenderResult& r, float exposure_stops) {
  std::vector<float> rgb(std::size_t(r.width) * r.height * 3);
  for (std::size_t i = 0; i < r.beauty.size(); ++i)
    for (int c = 0; c < 3; ++c) rgb[3 * i + c] = r.beauty[i][c];
  write_png(path, r.width, r.height, 3, rgb, exposure_stops);
}

}  // namespace icheat
