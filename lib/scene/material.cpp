// Texture lookup and sRGB decoding.
#include "scene/material.h"

#include <algorithm>
#include <cmath>

namespace icheat {

namespace {
int wrap(int i, int n) {
  int r = i % n;
  return r < 0 ? r + n : r;
}
}  // namespace

glm::vec3 Texture::sample(glm::vec2 uv) const {
  if (width <= 0 || height <= 0) return glm::vec3(1.0f);
  float x = uv.x * float(width) - 0.5f, y = uv.y * float(height) - 0.5f;
  float fx = std::floor(x), fy = std::floor(y);
  float tx = x - fx, ty = y - fy;
  int x0 = wrap(int(fx), width), y0 = wrap(int(fy), height);
  int x1 = wrap(int(fx) + 1, width), y1 = wrap(int(fy) + 1, height);
  auto at = [&](int xi, int yi) { return texels[std::size_t(yi) * width + xi]; };
  return glm::mix(glm::mix(at(x0, y0), at(x1, y0), tx), glm::mix(at(x0, y1), at(x1, y1), tx), ty);
}

float srgb_to_linear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

}  // namespace icheat
