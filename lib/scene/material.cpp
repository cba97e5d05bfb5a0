// Texture lookup, sRGB decoding, texture transforms and the material inputs at a point.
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

glm::vec2 TextureRef::uv(const TexCoords& uvs) const {
  glm::vec2 u = uvs[std::size_t(texcoord)];
  if (transform == glm::mat3(1.0f)) return u;  // the common case, and bit-exact
  return glm::vec2(transform * glm::vec3(u, 1.0f));
}

glm::mat3 texture_transform(glm::vec2 offset, float rotation, glm::vec2 scale) {
  // glm is column-major: mat3(c0, c1, c2). The extension's matrices, row by row:
  // T = [1 0 ox; 0 1 oy; 0 0 1], R = [cos sin 0; −sin cos 0; 0 0 1], S = diag(sx, sy, 1).
  float c = std::cos(rotation), s = std::sin(rotation);
  glm::mat3 t(glm::vec3(1, 0, 0), glm::vec3(0, 1, 0), glm::vec3(offset, 1));
  glm::mat3 r(glm::vec3(c, -s, 0), glm::vec3(s, c, 0), glm::vec3(0, 0, 1));
  glm::mat3 sc(glm::vec3(scale.x, 0, 0), glm::vec3(0, scale.y, 0), glm::vec3(0, 0, 1));
  return t * r * sc;
}

namespace {
glm::vec3 lookup(const std::vector<Texture>& textures, const TextureRef& ref, const TexCoords& uv) {
  return textures[std::size_t(ref.texture)].sample(ref.uv(uv));
}
}  // namespace

MaterialInputs material_inputs(const Material& m, const std::vector<Texture>& textures, const TexCoords& uv) {
  MaterialInputs in;
  in.base_color = m.base_color;
  in.metallic = m.metallic;
  in.roughness = m.roughness;
  if (m.base_color_texture.present()) in.base_color *= lookup(textures, m.base_color_texture, uv);
  if (m.metallic_roughness_texture.present()) {
    glm::vec3 t = lookup(textures, m.metallic_roughness_texture, uv);
    in.roughness *= t.y;
    in.metallic *= t.z;
  }
  return in;
}

glm::vec3 material_emission(const Material& m, const std::vector<Texture>& textures, const TexCoords& uv) {
  if (!m.emissive()) return glm::vec3(0.0f);
  if (!m.emissive_texture.present()) return m.emission;
  return m.emission * lookup(textures, m.emissive_texture, uv);
}

glm::vec3 tangent_space_normal(const Material& m, const std::vector<Texture>& textures, const TexCoords& uv) {
  if (!m.normal_texture.present()) return glm::vec3(0, 0, 1);
  glm::vec3 t = lookup(textures, m.normal_texture, uv) * 2.0f - 1.0f;
  t.x *= m.normal_texture.scale;
  t.y *= m.normal_texture.scale;
  float len = glm::length(t);
  return len > 1e-6f ? t / len : glm::vec3(0, 0, 1);
}

float srgb_to_linear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

}  // namespace icheat
