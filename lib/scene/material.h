// glTF metallic-roughness materials as the scene stores them (DESIGN §3) and their
// textures; shading/bsdf.h turns one into the BRDF at a surface point.
#pragma once

#include <array>
#include <glm/glm.hpp>
#include <string>
#include <vector>

namespace icheat {

// A decoded image, bilinear with repeat wrapping (the glTF default sampler). Colour
// textures (base colour, emissive) are decoded from sRGB to linear light; data textures
// (metallic-roughness, normal) keep the stored values in [0,1], as glTF specifies.
struct Texture {
  std::string name;
  bool srgb = true;
  int width = 0, height = 0;
  std::vector<glm::vec3> texels;  // row 0 = top of the image (glTF uv (0,0) = top-left)
  glm::vec3 sample(glm::vec2 uv) const;
};

// A surface point's texture coordinates: TEXCOORD_0 and TEXCOORD_1 (zero where absent).
using TexCoords = std::array<glm::vec2, 2>;

// One textureInfo of a material: which texture, which coordinate set, and the
// KHR_texture_transform applied to the coordinates before the lookup.
struct TextureRef {
  int texture = -1;  // index into SceneAsset::textures; -1: none
  int texcoord = 0;  // TEXCOORD_n (the transform's texCoord override already applied)
  // uv' = transform · (u, v, 1): KHR_texture_transform's T(offset)·R(rotation)·S(scale).
  glm::mat3 transform{1.0f};
  float scale = 1.0f;  // normalTexture.scale (1 for the others)
  bool present() const { return texture >= 0; }
  glm::vec2 uv(const TexCoords& uv) const;
};

// KHR_texture_transform's matrix for offset, rotation (radians, counter-clockwise in uv
// as the extension defines it) and scale.
glm::mat3 texture_transform(glm::vec2 offset, float rotation, glm::vec2 scale);

struct Material {
  std::string name;
  glm::vec3 base_color{1.0f};
  TextureRef base_color_texture;
  float metallic = 1.0f;   // glTF defaults
  float roughness = 1.0f;
  TextureRef metallic_roughness_texture;  // G = roughness, B = metallic, × the factors
  float specular_factor = 1.0f;  // KHR_materials_specular
  glm::vec3 specular_color{1.0f};
  float ior = 1.5f;  // KHR_materials_ior; 1.5 is glTF's fixed dielectric (F0 = 0.04)
  glm::vec3 emission{0.0f};  // emissiveFactor × emissiveStrength: radiance
  TextureRef emissive_texture;  // × emission
  TextureRef normal_texture;    // tangent space, scale in TextureRef::scale
  bool double_sided = false;
  // A zero emissiveFactor emits nothing whatever the texture says (it multiplies).
  bool emissive() const { return emission.x > 0 || emission.y > 0 || emission.z > 0; }
  // Whether the BRDF varies over the surface (textures other than emission and normals).
  bool textured_bsdf() const { return base_color_texture.present() || metallic_roughness_texture.present(); }
};

// The material's inputs looked up at one surface point: the textures times their factors.
struct MaterialInputs {
  glm::vec3 base_color{1.0f};
  float metallic = 1.0f, roughness = 1.0f;
};
MaterialInputs material_inputs(const Material& m, const std::vector<Texture>& textures, const TexCoords& uv);
// Emitted radiance of the front face at a point: emissiveFactor × emissiveTexture.
glm::vec3 material_emission(const Material& m, const std::vector<Texture>& textures, const TexCoords& uv);
// The tangent-space normal the normal texture stores at a point, (2·texel − 1) with x and y
// multiplied by the scale, unit length; (0,0,1) without a normal texture.
glm::vec3 tangent_space_normal(const Material& m, const std::vector<Texture>& textures, const TexCoords& uv);

float srgb_to_linear(float v);

}  // namespace icheat
