// glTF metallic-roughness materials as the scene stores them (DESIGN §3) and their
// textures; shading/bsdf.h turns one into the BRDF at a surface point.
#pragma once

#include <glm/glm.hpp>
#include <string>
#include <vector>

namespace icheat {

// Linear-light RGB texture, bilinear with repeat wrapping (the glTF default sampler).
struct Texture {
  std::string name;
  int width = 0, height = 0;
  std::vector<glm::vec3> texels;  // row 0 = top of the image (glTF uv (0,0) = top-left)
  glm::vec3 sample(glm::vec2 uv) const;
};

struct Material {
  std::string name;
  glm::vec3 base_color{1.0f};
  int base_color_texture = -1;  // index into SceneAsset::textures
  int base_color_texcoord = 0;
  float metallic = 1.0f;   // glTF defaults
  float roughness = 1.0f;
  float specular_factor = 1.0f;  // KHR_materials_specular
  glm::vec3 specular_color{1.0f};
  float ior = 1.5f;  // KHR_materials_ior; 1.5 is glTF's fixed dielectric (F0 = 0.04)
  glm::vec3 emission{0.0f};  // emissiveFactor × emissiveStrength: radiance
  bool double_sided = false;
  bool emissive() const { return emission.x > 0 || emission.y > 0 || emission.z > 0; }
};

float srgb_to_linear(float v);

}  // namespace icheat
