// glTF 2.0 loading through tinygltf (the Debian shared library; images decoded by its
// own stb_image, so loading a scene needs no image library): nodes, meshes, materials, textures,
// KHR_lights_punctual, cameras and animations into a SceneAsset.
#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>

#include "core/error.h"
#include "core/math.h"
#include "core/hash.h"
#include "scene/scene.h"
#include "scene/tangents.h"

namespace icheat {
namespace {

class Loader {
 public:
  Loader(const tinygltf::Model& model, std::string path, SceneAsset& out) : m_(model), path_(std::move(path)), out_(out) {}

  void run() {
    load_materials();
    load_meshes();
    load_cameras();
    load_lights();
    load_nodes();
    load_animations();
    build_shapes();
  }

 private:
  [[noreturn]] void fail(const std::string& fact) const { throw InputError(path_, fact); }

  static bool finite(glm::vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

  double number(const tinygltf::Value& object, const char* key, double fallback) const {
    if (!object.IsObject() || !object.Has(key)) return fallback;
    const auto& v = object.Get(key);
    if (!v.IsNumber()) fail(std::string("'") + key + "' is not a number");
    return v.GetNumberAsDouble();
  }

  // Reads `accessor` as `components` floats per element (normalized integers mapped to
  // [0,1] / [-1,1] as the spec says), honouring byteStride.
  std::vector<float> read_floats(int accessor_index, int components, const std::string& what) const {
    if (accessor_index < 0 || accessor_index >= int(m_.accessors.size()))
      fail(what + ": accessor " + std::to_string(accessor_index) + " does not exist");
    const auto& a = m_.accessors[accessor_index];
    std::string where = what + " (accessor " + std::to_string(accessor_index) + ")";
    if (a.sparse.isSparse) fail(where + ": sparse accessors are not supported");
    int n_comp = tinygltf::GetNumComponentsInType(a.type);
    if (n_comp != components)
      fail(where + ": has " + std::to_string(n_comp) + " components, expected " + std::to_string(components));
    std::vector<float> out(a.count * components, 0.0f);
    if (a.bufferView < 0) return out;  // all zeros per spec
    if (a.bufferView >= int(m_.bufferViews.size())) fail(where + ": bufferView out of range");
    const auto& view = m_.bufferViews[a.bufferView];
    if (view.buffer < 0 || view.buffer >= int(m_.buffers.size())) fail(where + ": buffer out of range");
    const auto& buffer = m_.buffers[view.buffer];
    int comp_size = tinygltf::GetComponentSizeInBytes(a.componentType);
    if (comp_size <= 0) fail(where + ": unknown componentType " + std::to_string(a.componentType));
    std::size_t elem = std::size_t(comp_size) * components;
    std::size_t stride = view.byteStride ? view.byteStride : elem;
    std::size_t start = view.byteOffset + a.byteOffset;
    if (a.count > 0 && (start + stride * (a.count - 1) + elem > view.byteOffset + view.byteLength ||
                        view.byteOffset + view.byteLength > buffer.data.size()))
      fail(where + ": reads past the end of its bufferView/buffer");
    for (std::size_t i = 0; i < a.count; ++i) {
      const unsigned char* p = buffer.data.data() + start + i * stride;
      for (int c = 0; c < components; ++c) {
        const unsigned char* q = p + c * comp_size;
        float v = 0;
        switch (a.componentType) {
          case TINYGLTF_COMPONENT_TYPE_FLOAT: std::memcpy(&v, q, 4); break;
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: v = a.normalized ? *q / 255.0f : float(*q); break;
          case TINYGLTF_COMPONENT_TYPE_BYTE: {
            auto s = static_cast<std::int8_t>(*q);
            v = a.normalized ? std::max(s / 127.0f, -1.0f) : float(s);
          } break;
          case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
            std::uint16_t s; std::memcpy(&s, q, 2);
            v = a.normalized ? s / 65535.0f : float(s);
          } break;
          case TINYGLTF_COMPONENT_TYPE_SHORT: {
            std::int16_t s; std::memcpy(&s, q, 2);
            v = a.normalized ? std::max(s / 32767.0f, -1.0f) : float(s);
          } break;
          default: fail(where + ": componentType " + std::to_string(a.componentType) + " not allowed here");
        }
        out[i * components + c] = v;
      }
    }
    return out;
  }

  std::vector<std::uint32_t> read_indices(int accessor_index, const std::string& what) const {
    if (accessor_index < 0 || accessor_index >= int(m_.accessors.size()))
      fail(what + ": accessor " + std::to_string(accessor_index) + " does not exist");
    const auto& a = m_.accessors[accessor_index];
    std::string where = what + " (accessor " + std::to_string(accessor_index) + ")";
    if (a.type != TINYGLTF_TYPE_SCALAR) fail(where + ": indices must be SCALAR");
    if (a.bufferView < 0 || a.bufferView >= int(m_.bufferViews.size())) fail(where + ": has no valid bufferView");
    const auto& view = m_.bufferViews[a.bufferView];
    if (view.buffer < 0 || view.buffer >= int(m_.buffers.size())) fail(where + ": buffer out of range");
    const auto& buffer = m_.buffers[view.buffer];
    int size = tinygltf::GetComponentSizeInBytes(a.componentType);
    if (a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
        a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
        a.componentType != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
      fail(where + ": indices must be unsigned byte, short or int");
    std::size_t stride = view.byteStride ? view.byteStride : std::size_t(size);
    std::size_t start = view.byteOffset + a.byteOffset;
    if (a.count > 0 && (start + stride * (a.count - 1) + size > view.byteOffset + view.byteLength ||
                        view.byteOffset + view.byteLength > buffer.data.size()))
      fail(where + ": reads past the end of its bufferView/buffer");
    std::vector<std::uint32_t> out(a.count);
    for (std::size_t i = 0; i < a.count; ++i) {
      const unsigned char* q = buffer.data.data() + start + i * stride;
      std::uint32_t v = 0;
      std::memcpy(&v, q, std::size_t(size));
      out[i] = v;
    }
    return out;
  }

  // The SceneAsset texture of glTF texture `t` decoded as colour (sRGB to linear) or as data
  // (stored values): decoded once per use, so an image both uses share is decoded twice.
  int texture(int t, bool srgb, const std::string& where) {
    if (t < 0 || t >= int(m_.textures.size())) fail(where + ": texture " + std::to_string(t) + " does not exist");
    auto key = std::make_pair(t, srgb);
    if (auto it = decoded_.find(key); it != decoded_.end()) return it->second;
    const auto& tex = m_.textures[std::size_t(t)];
    Texture out;
    out.name = tex.name;
    out.srgb = srgb;
    if (tex.source < 0 || tex.source >= int(m_.images.size()))
      fail("texture " + std::to_string(t) + ": image " + std::to_string(tex.source) + " does not exist");
    const auto& img = m_.images[tex.source];
    if (img.image.empty() || img.width <= 0 || img.height <= 0)
      fail("image " + std::to_string(tex.source) + " ('" + img.uri + "'): no pixels were decoded");
    // tinygltf hands every image over as RGBA, 8 or 16 bits per channel.
    std::size_t texels = std::size_t(img.width) * img.height;
    if (img.component != 4 || (img.bits != 8 && img.bits != 16) ||
        img.image.size() != texels * 4 * std::size_t(img.bits / 8))
      fail("image " + std::to_string(tex.source) + " ('" + img.uri + "'): decoded to an unexpected layout (" +
           std::to_string(img.component) + " channels of " + std::to_string(img.bits) + " bits)");
    out.width = img.width;
    out.height = img.height;
    out.texels.resize(texels);
    auto decode = [srgb](float v) { return srgb ? srgb_to_linear(v) : v; };
    if (img.bits == 8) {
      float lut[256];
      for (int i = 0; i < 256; ++i) lut[i] = decode(i / 255.0f);
      for (std::size_t p = 0; p < texels; ++p)
        out.texels[p] = {lut[img.image[p * 4]], lut[img.image[p * 4 + 1]], lut[img.image[p * 4 + 2]]};
    } else {
      auto channel = [&](std::size_t p, int c) {
        std::uint16_t v;
        std::memcpy(&v, &img.image[(p * 4 + c) * 2], 2);
        return decode(float(v) / 65535.0f);
      };
      for (std::size_t p = 0; p < texels; ++p) out.texels[p] = {channel(p, 0), channel(p, 1), channel(p, 2)};
    }
    out_.textures.push_back(std::move(out));
    int index = int(out_.textures.size()) - 1;
    decoded_[key] = index;
    return index;
  }

  // One textureInfo: its texture decoded in the right colour space, its coordinate set and
  // KHR_texture_transform (whose texCoord overrides the textureInfo's, as the extension says).
  TextureRef texture_ref(int index, int texcoord, const tinygltf::ExtensionMap& extensions, bool srgb,
                         const std::string& where) {
    TextureRef ref;
    if (index < 0) return ref;
    ref.texture = texture(index, srgb, where);
    ref.texcoord = texcoord;
    if (auto it = extensions.find("KHR_texture_transform"); it != extensions.end()) {
      const auto& x = it->second;
      auto pair = [&](const char* key, glm::vec2 fallback) {
        if (!x.Has(key)) return fallback;
        const auto& v = x.Get(key);
        if (!v.IsArray() || v.ArrayLen() != 2 || !v.Get(0).IsNumber() || !v.Get(1).IsNumber())
          fail(where + ": KHR_texture_transform " + key + " must be 2 numbers");
        return glm::vec2(float(v.Get(0).GetNumberAsDouble()), float(v.Get(1).GetNumberAsDouble()));
      };
      glm::vec2 offset = pair("offset", glm::vec2(0.0f)), scale = pair("scale", glm::vec2(1.0f));
      float rotation = float(number(x, "rotation", 0.0));
      if (!std::isfinite(offset.x + offset.y + scale.x + scale.y + rotation))
        fail(where + ": KHR_texture_transform has a non-finite value");
      ref.transform = texture_transform(offset, rotation, scale);
      if (x.Has("texCoord")) ref.texcoord = int(number(x, "texCoord", 0));
    }
    if (ref.texcoord < 0 || ref.texcoord > 1)
      fail(where + ": texCoord " + std::to_string(ref.texcoord) + " (only TEXCOORD_0 and TEXCOORD_1 are supported)");
    return ref;
  }

  void load_materials() {
    for (std::size_t i = 0; i < m_.materials.size(); ++i) {
      const auto& g = m_.materials[i];
      std::string where = "material " + std::to_string(i) + " ('" + g.name + "')";
      Material mat;
      mat.name = g.name;
      const auto& pbr = g.pbrMetallicRoughness;
      if (pbr.baseColorFactor.size() >= 3) mat.base_color = {pbr.baseColorFactor[0], pbr.baseColorFactor[1], pbr.baseColorFactor[2]};
      mat.base_color_texture = texture_ref(pbr.baseColorTexture.index, pbr.baseColorTexture.texCoord,
                                           pbr.baseColorTexture.extensions, true, where + " baseColorTexture");
      mat.metallic_roughness_texture =
          texture_ref(pbr.metallicRoughnessTexture.index, pbr.metallicRoughnessTexture.texCoord,
                      pbr.metallicRoughnessTexture.extensions, false, where + " metallicRoughnessTexture");
      mat.emissive_texture = texture_ref(g.emissiveTexture.index, g.emissiveTexture.texCoord,
                                         g.emissiveTexture.extensions, true, where + " emissiveTexture");
      mat.normal_texture = texture_ref(g.normalTexture.index, g.normalTexture.texCoord, g.normalTexture.extensions,
                                       false, where + " normalTexture");
      mat.normal_texture.scale = float(g.normalTexture.scale);
      if (!std::isfinite(mat.normal_texture.scale)) fail(where + ": normalTexture scale is not finite");
      mat.metallic = float(pbr.metallicFactor);
      mat.roughness = float(pbr.roughnessFactor);
      if (g.emissiveFactor.size() >= 3) mat.emission = {g.emissiveFactor[0], g.emissiveFactor[1], g.emissiveFactor[2]};
      if (auto it = g.extensions.find("KHR_materials_emissive_strength"); it != g.extensions.end())
        mat.emission *= float(number(it->second, "emissiveStrength", 1.0));
      if (auto it = g.extensions.find("KHR_materials_specular"); it != g.extensions.end()) {
        mat.specular_factor = float(number(it->second, "specularFactor", 1.0));
        if (it->second.Has("specularColorFactor")) {
          const auto& c = it->second.Get("specularColorFactor");
          if (!c.IsArray() || c.ArrayLen() != 3) fail(where + ": specularColorFactor must be 3 numbers");
          for (int k = 0; k < 3; ++k) mat.specular_color[k] = float(c.Get(k).GetNumberAsDouble());
        }
      }
      if (auto it = g.extensions.find("KHR_materials_ior"); it != g.extensions.end()) {
        double ior = number(it->second, "ior", 1.5);
        // The extension's schema: ior >= 1 (1 is no reflection at all).
        if (!(ior >= 1.0) || !std::isfinite(ior))
          fail(where + ": KHR_materials_ior ior " + std::to_string(ior) + " is not a finite number >= 1");
        mat.ior = float(ior);
      }
      mat.double_sided = g.doubleSided;
      glm::vec3 params(mat.metallic, mat.roughness, mat.specular_factor);
      if (!finite(mat.base_color) || !finite(mat.emission) || !finite(params) || !finite(mat.specular_color))
        fail(where + ": non-finite factor");
      if (glm::any(glm::lessThan(mat.emission, glm::vec3(0.0f))) ||
          glm::any(glm::lessThan(mat.base_color, glm::vec3(0.0f))))
        fail(where + ": negative baseColorFactor or emission");
      out_.materials.push_back(mat);
    }
  }

  void load_meshes() {
    for (std::size_t mi = 0; mi < m_.meshes.size(); ++mi) {
      const auto& gm = m_.meshes[mi];
      Mesh mesh;
      mesh.name = gm.name;
      for (std::size_t pi = 0; pi < gm.primitives.size(); ++pi) {
        const auto& gp = gm.primitives[pi];
        std::string where = "mesh " + std::to_string(mi) + " ('" + gm.name + "') primitive " + std::to_string(pi);
        MeshPrimitive prim;
        prim.material = gp.material;
        if (prim.material >= int(out_.materials.size())) fail(where + ": material " + std::to_string(prim.material) + " does not exist");
        if (gp.mode != TINYGLTF_MODE_TRIANGLES && gp.mode != -1) {
          // Points and lines have no area: they cannot be lit or seen, so say so once.
          ++skipped_non_triangle_;
          mesh.primitives.push_back(std::move(prim));
          continue;
        }
        auto pos_it = gp.attributes.find("POSITION");
        if (pos_it == gp.attributes.end()) fail(where + ": has no POSITION attribute");
        auto pos = read_floats(pos_it->second, 3, where + " POSITION");
        std::size_t nv = pos.size() / 3;
        prim.positions.resize(nv);
        for (std::size_t v = 0; v < nv; ++v) prim.positions[v] = {pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]};
        if (auto it = gp.attributes.find("NORMAL"); it != gp.attributes.end()) {
          auto nrm = read_floats(it->second, 3, where + " NORMAL");
          if (nrm.size() != pos.size()) fail(where + ": NORMAL count differs from POSITION count");
          prim.normals.resize(nv);
          for (std::size_t v = 0; v < nv; ++v) prim.normals[v] = {nrm[3 * v], nrm[3 * v + 1], nrm[3 * v + 2]};
        }
        for (int set = 0; set < 2; ++set) {
          auto it = gp.attributes.find("TEXCOORD_" + std::to_string(set));
          if (it == gp.attributes.end()) continue;
          auto uv = read_floats(it->second, 2, where + " TEXCOORD_" + std::to_string(set));
          if (uv.size() / 2 != nv) fail(where + ": TEXCOORD_" + std::to_string(set) + " count differs from POSITION count");
          auto& dst = set == 0 ? prim.texcoords0 : prim.texcoords1;
          dst.resize(nv);
          for (std::size_t v = 0; v < nv; ++v) dst[v] = {uv[2 * v], uv[2 * v + 1]};
        }
        std::vector<std::uint32_t> indices;
        if (gp.indices >= 0) {
          indices = read_indices(gp.indices, where + " indices");
        } else {
          indices.resize(nv);
          for (std::size_t v = 0; v < nv; ++v) indices[v] = std::uint32_t(v);
        }
        if (indices.size() % 3 != 0) fail(where + ": index count " + std::to_string(indices.size()) + " is not a multiple of 3");
        for (std::size_t k = 0; k < indices.size(); ++k)
          if (indices[k] >= nv)
            fail(where + ": index " + std::to_string(indices[k]) + " at position " + std::to_string(k) +
                 " is out of range (" + std::to_string(nv) + " vertices)");
        // Degenerate (zero-area) or non-finite triangles can be neither hit nor sampled:
        // skip them here, once, and count them for one warning.
        for (std::size_t k = 0; k < indices.size(); k += 3) {
          glm::vec3 a = prim.positions[indices[k]], b = prim.positions[indices[k + 1]], c = prim.positions[indices[k + 2]];
          glm::vec3 cr = glm::cross(b - a, c - a);
          float scale = std::max({glm::length(b - a), glm::length(c - a), glm::length(c - b)});
          if (!finite(a) || !finite(b) || !finite(c) || !(glm::length(cr) > 1e-12f * scale * scale)) {
            ++out_.stats.degenerate_triangles;
            continue;
          }
          prim.indices.insert(prim.indices.end(), {indices[k], indices[k + 1], indices[k + 2]});
        }
        if (prim.normals.empty()) compute_normals(prim);
        for (auto& n : prim.normals) {
          float len = glm::length(n);
          n = (std::isfinite(len) && len > 0) ? n / len : glm::vec3(0.0f);  // 0: fall back to geometric
        }
        load_tangents(gp, prim, where);
        mesh.primitives.push_back(std::move(prim));
      }
      out_.meshes.push_back(std::move(mesh));
    }
    if (normal_maps_without_texcoords_)
      warn(path_ + ": " + std::to_string(normal_maps_without_texcoords_) +
           " normal-mapped primitives have no texture coordinates for their normal texture; their normal maps are ignored");
    if (skipped_non_triangle_)
      warn(path_ + ": " + std::to_string(skipped_non_triangle_) + " point/line primitives ignored (they have no area)");
  }

  // Tangents for a normal-mapped primitive: the file's TANGENT, or generated as glTF asks
  // (MikkTSpace's construction) from the normal texture's coordinate set.
  void load_tangents(const tinygltf::Primitive& gp, MeshPrimitive& prim, const std::string& where) {
    const Material& mat = prim.material < 0 ? out_.default_material : out_.materials[std::size_t(prim.material)];
    if (!mat.normal_texture.present()) return;
    std::size_t nv = prim.positions.size();
    if (auto it = gp.attributes.find("TANGENT"); it != gp.attributes.end()) {
      auto t = read_floats(it->second, 4, where + " TANGENT");
      if (t.size() / 4 != nv) fail(where + ": TANGENT count differs from POSITION count");
      prim.tangents.resize(nv);
      for (std::size_t v = 0; v < nv; ++v) {
        prim.tangents[v] = {t[4 * v], t[4 * v + 1], t[4 * v + 2], t[4 * v + 3]};
        if (!std::isfinite(t[4 * v] + t[4 * v + 1] + t[4 * v + 2] + t[4 * v + 3]))
          fail(where + ": TANGENT " + std::to_string(v) + " is not finite");
      }
      return;
    }
    if (!generate_tangents(prim, mat.normal_texture.texcoord)) {
      ++normal_maps_without_texcoords_;
      return;
    }
    ++out_.stats.generated_tangents;
  }

  void compute_normals(MeshPrimitive& prim) {
    // Area-weighted vertex normals, consistent with the winding (the front face).
    prim.normals.assign(prim.positions.size(), glm::vec3(0.0f));
    for (std::size_t k = 0; k < prim.indices.size(); k += 3) {
      auto i0 = prim.indices[k], i1 = prim.indices[k + 1], i2 = prim.indices[k + 2];
      glm::vec3 n = glm::cross(prim.positions[i1] - prim.positions[i0], prim.positions[i2] - prim.positions[i0]);
      prim.normals[i0] += n;
      prim.normals[i1] += n;
      prim.normals[i2] += n;
    }
    ++out_.stats.computed_normals;
  }

  void load_cameras() {
    for (std::size_t i = 0; i < m_.cameras.size(); ++i) {
      const auto& c = m_.cameras[i];
      CameraDef def;
      def.name = c.name;
      if (c.type == "perspective") {
        def.yfov = float(c.perspective.yfov);
        def.aspect_ratio = float(c.perspective.aspectRatio);
        if (!(def.yfov > 0.0f && def.yfov < kPi))
          fail("camera " + std::to_string(i) + " ('" + c.name + "'): yfov " + std::to_string(def.yfov) + " out of (0, π)");
      } else {
        // Orthographic cameras cannot define view samples through a pinhole; keep the
        // slot so node camera indices stay valid, and refuse it only if selected.
        def.yfov = -1.0f;
      }
      out_.cameras.push_back(def);
    }
  }

  void load_lights() {
    for (std::size_t i = 0; i < m_.lights.size(); ++i) {
      const auto& g = m_.lights[i];
      std::string where = "KHR_lights_punctual light " + std::to_string(i) + " ('" + g.name + "')";
      PunctualLight l;
      l.name = g.name;
      if (g.type == "point") l.type = LightType::Point;
      else if (g.type == "spot") l.type = LightType::Spot;
      else if (g.type == "directional") l.type = LightType::Directional;
      else fail(where + ": unknown type '" + g.type + "'");
      if (g.color.size() == 3) l.color = {g.color[0], g.color[1], g.color[2]};
      l.intensity = float(radiometric_intensity(g.intensity, l.type, out_.light_units));
      l.range = float(g.range);
      l.inner_cone = float(g.spot.innerConeAngle);
      l.outer_cone = float(g.spot.outerConeAngle);
      if (!finite(l.color) || !std::isfinite(g.intensity) || !std::isfinite(l.intensity) || l.intensity < 0)
        fail(where + ": intensity and colour must be finite and non-negative");
      if (l.type == LightType::Spot && !(l.inner_cone >= 0 && l.inner_cone < l.outer_cone && l.outer_cone <= 1.5708f))
        fail(where + ": needs 0 <= innerConeAngle < outerConeAngle <= π/2");
      out_.lights.push_back(l);
    }
  }

  void load_nodes() {
    out_.nodes.resize(m_.nodes.size());
    for (std::size_t i = 0; i < m_.nodes.size(); ++i) {
      const auto& g = m_.nodes[i];
      Node& n = out_.nodes[i];
      std::string where = "node " + std::to_string(i) + " ('" + g.name + "')";
      n.name = g.name.empty() ? "node" + std::to_string(i) : g.name;
      n.mesh = g.mesh;
      n.camera = g.camera;
      if (n.mesh >= int(out_.meshes.size())) fail(where + ": mesh " + std::to_string(n.mesh) + " does not exist");
      if (n.camera >= int(out_.cameras.size())) fail(where + ": camera " + std::to_string(n.camera) + " does not exist");
      if (auto it = g.extensions.find("KHR_lights_punctual"); it != g.extensions.end()) {
        n.light = int(number(it->second, "light", -1));
        if (n.light < 0 || n.light >= int(out_.lights.size()))
          fail(where + ": KHR_lights_punctual light " + std::to_string(n.light) + " does not exist");
      }
      if (g.matrix.size() == 16) {
        n.has_matrix = true;
        for (int k = 0; k < 16; ++k) n.matrix[k / 4][k % 4] = float(g.matrix[k]);  // column-major, like glm
      } else if (!g.matrix.empty()) {
        fail(where + ": matrix must have 16 numbers");
      }
      if (g.translation.size() == 3) n.translation = {g.translation[0], g.translation[1], g.translation[2]};
      if (g.rotation.size() == 4) n.rotation = glm::quat(float(g.rotation[3]), float(g.rotation[0]), float(g.rotation[1]), float(g.rotation[2]));
      if (g.scale.size() == 3) n.scale = {g.scale[0], g.scale[1], g.scale[2]};
      if (!finite(n.translation) || !finite(n.scale) || !std::isfinite(glm::length(n.rotation)))
        fail(where + ": non-finite transform");
      for (int child : g.children) {
        if (child < 0 || child >= int(m_.nodes.size())) fail(where + ": child " + std::to_string(child) + " does not exist");
        if (out_.nodes[child].parent >= 0) fail("node " + std::to_string(child) + " has more than one parent");
        out_.nodes[child].parent = int(i);
        n.children.push_back(child);
      }
    }
    int scene = m_.defaultScene >= 0 ? m_.defaultScene : 0;
    if (m_.scenes.empty()) {
      for (std::size_t i = 0; i < out_.nodes.size(); ++i)
        if (out_.nodes[i].parent < 0) out_.roots.push_back(int(i));
    } else {
      if (scene >= int(m_.scenes.size())) fail("default scene " + std::to_string(scene) + " does not exist");
      for (int r : m_.scenes[scene].nodes) {
        if (r < 0 || r >= int(out_.nodes.size())) fail("scene " + std::to_string(scene) + ": node " + std::to_string(r) + " does not exist");
        out_.roots.push_back(r);
      }
    }
    // Mark reachable nodes; a cycle would recurse forever, so bound the depth.
    std::function<void(int, int)> mark = [&](int node, int depth) {
      if (depth > int(out_.nodes.size())) fail("node hierarchy has a cycle through node " + std::to_string(node));
      out_.nodes[node].in_scene = true;
      for (int c : out_.nodes[node].children) mark(c, depth + 1);
    };
    for (int r : out_.roots) mark(r, 0);
  }

  void load_animations() {
    for (std::size_t ai = 0; ai < m_.animations.size(); ++ai) {
      const auto& ga = m_.animations[ai];
      Animation anim;
      anim.name = ga.name;
      for (std::size_t ci = 0; ci < ga.channels.size(); ++ci) {
        const auto& gc = ga.channels[ci];
        std::string where = "animation " + std::to_string(ai) + " ('" + ga.name + "') channel " + std::to_string(ci);
        if (gc.target_path == "weights") continue;  // morph targets are not supported: no effect on rigid TRS
        if (gc.sampler < 0 || gc.sampler >= int(ga.samplers.size())) fail(where + ": sampler does not exist");
        if (gc.target_node < 0 || gc.target_node >= int(out_.nodes.size())) fail(where + ": target node does not exist");
        const auto& gs = ga.samplers[gc.sampler];
        AnimationChannel ch;
        ch.node = gc.target_node;
        int comps = 3;
        if (gc.target_path == "translation") ch.path = AnimatedPath::Translation;
        else if (gc.target_path == "rotation") { ch.path = AnimatedPath::Rotation; comps = 4; }
        else if (gc.target_path == "scale") ch.path = AnimatedPath::Scale;
        else fail(where + ": unknown target path '" + gc.target_path + "'");
        if (gs.interpolation == "STEP") ch.interpolation = Interpolation::Step;
        else if (gs.interpolation == "LINEAR" || gs.interpolation.empty()) ch.interpolation = Interpolation::Linear;
        else if (gs.interpolation == "CUBICSPLINE") ch.interpolation = Interpolation::CubicSpline;
        else fail(where + ": unknown interpolation '" + gs.interpolation + "'");
        ch.times = read_floats(gs.input, 1, where + " input");
        if (ch.times.empty()) fail(where + ": no keyframes");
        for (std::size_t k = 0; k < ch.times.size(); ++k) {
          if (!std::isfinite(ch.times[k]) || (k && ch.times[k] <= ch.times[k - 1]))
            fail(where + ": keyframe times must be finite and strictly increasing (key " + std::to_string(k) + ")");
        }
        auto values = read_floats(gs.output, comps, where + " output");
        std::size_t per_key = ch.interpolation == Interpolation::CubicSpline ? 3 : 1;
        if (values.size() != ch.times.size() * per_key * comps)
          fail(where + ": output has " + std::to_string(values.size() / comps) + " values for " +
               std::to_string(ch.times.size()) + " keys");
        for (std::size_t k = 0; k < values.size() / comps; ++k) {
          glm::vec4 v(0.0f);
          for (int c = 0; c < comps; ++c) v[c] = values[k * comps + c];
          if (!std::isfinite(v.x + v.y + v.z + v.w)) fail(where + ": non-finite keyframe value");
          ch.values.push_back(v);
        }
        anim.duration = std::max(anim.duration, ch.times.back());
        anim.channels.push_back(std::move(ch));
      }
      out_.animations.push_back(std::move(anim));
    }
  }

  void build_shapes() {
    // Depth-first from the roots, so shape ids follow the scene order and are stable.
    std::function<void(int)> visit = [&](int node) {
      const Node& n = out_.nodes[node];
      if (n.mesh >= 0) {
        const Mesh& mesh = out_.meshes[n.mesh];
        for (std::size_t p = 0; p < mesh.primitives.size(); ++p) {
          if (mesh.primitives[p].indices.empty()) continue;
          Shape s;
          s.node = node;
          s.mesh = n.mesh;
          s.primitive = int(p);
          s.material = mesh.primitives[p].material;
          s.triangle_count = std::uint32_t(mesh.primitives[p].indices.size() / 3);
          out_.shapes.push_back(s);
        }
      }
      for (int c : n.children) visit(c);
    };
    for (int r : out_.roots) visit(r);
    std::uint32_t first = 0;
    for (auto& s : out_.shapes) {
      s.first_triangle = first;
      first += s.triangle_count;
    }
  }

  const tinygltf::Model& m_;
  std::string path_;
  SceneAsset& out_;
  std::size_t skipped_non_triangle_ = 0;
  std::size_t normal_maps_without_texcoords_ = 0;
  std::map<std::pair<int, bool>, int> decoded_;  // (glTF texture, sRGB) -> SceneAsset texture
};

// The glTF extensions the loader implements. KHR_mesh_quantization only widens the accessor
// types attributes may use, and read_floats reads every one of them.
const std::set<std::string>& implemented_extensions() {
  static const std::set<std::string> names = {"KHR_lights_punctual", "KHR_materials_emissive_strength",
                                              "KHR_materials_ior", "KHR_materials_specular",
                                              "KHR_mesh_quantization", "KHR_texture_transform"};
  return names;
}

// The glTF specification: a loader refuses a file whose extensionsRequired it does not
// implement (it would draw something else than the file means). An extension that is only
// used is ignored with one warning each, naming the materials that carry it, since the
// materials then render without it (e.g. glass without transmission is opaque).
void check_extensions(const tinygltf::Model& m, const std::string& path) {
  const auto& implemented = implemented_extensions();
  std::vector<std::string> missing;
  for (const auto& name : m.extensionsRequired)
    if (!implemented.count(name)) missing.push_back(name);
  if (!missing.empty()) {
    std::string list;
    for (const auto& name : missing) list += (list.empty() ? "" : ", ") + name;
    throw InputError(path, "requires glTF extension" + std::string(missing.size() > 1 ? "s " : " ") + list +
                               " (extensionsRequired), which this loader does not implement");
  }
  std::map<std::string, std::vector<std::string>> users;  // extension -> materials carrying it
  for (const auto& name : m.extensionsUsed)
    if (!implemented.count(name)) users[name];
  for (std::size_t i = 0; i < m.materials.size(); ++i) {
    const auto& g = m.materials[i];
    std::set<std::string> carried;
    for (const auto& [name, value] : g.extensions) carried.insert(name);
    const auto& pbr = g.pbrMetallicRoughness;
    for (const auto* ext : {&pbr.baseColorTexture.extensions, &pbr.metallicRoughnessTexture.extensions,
                            &g.normalTexture.extensions, &g.occlusionTexture.extensions, &g.emissiveTexture.extensions})
      for (const auto& [name, value] : *ext) carried.insert(name);
    std::string label = "'" + (g.name.empty() ? "material " + std::to_string(i) : g.name) + "'";
    for (const auto& name : carried)
      if (!implemented.count(name)) users[name].push_back(label);
  }
  for (const auto& [name, materials] : users) {
    std::string list;
    for (const auto& label : materials) list += (list.empty() ? "" : ", ") + label;
    warn(path + ": ignores glTF extension " + name +
         (materials.empty() ? std::string(" (not implemented)")
                            : " (not implemented; " + std::string(materials.size() > 1 ? "materials " : "material ") +
                                  list + (materials.size() > 1 ? " render" : " renders") + " without it)"));
  }
}

}  // namespace

SceneAsset SceneAsset::load(const std::string& path, LightUnits light_units) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (auto& ch : ext) ch = char(std::tolower(static_cast<unsigned char>(ch)));
  {
    // Sniff the first bytes: a container file or an image handed in by mistake must get
    // a clear message, not a JSON parser's complaint.
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw InputError(path, "cannot be opened for reading");
    char head[4] = {};
    probe.read(head, 4);
    bool glb = std::memcmp(head, "glTF", 4) == 0;
    std::size_t got = std::size_t(probe.gcount());
    std::size_t first = 0;
    while (first < got && std::isspace(static_cast<unsigned char>(head[first]))) ++first;
    bool json = first < got && head[first] == '{';
    if (!glb && !json) throw InputError(path, "not a glTF file (neither glTF JSON nor a GLB container)");
    if (glb != (ext == ".glb") && ext != ".gltf" && ext != ".glb")
      throw InputError(path, "not a glTF file (expected a .gltf or .glb name)");
    ext = glb ? ".glb" : ".gltf";
  }
  tinygltf::TinyGLTF gltf;
  tinygltf::Model model;
  std::string err, warning;
  bool ok = ext == ".glb" ? gltf.LoadBinaryFromFile(&model, &err, &warning, path)
                          : gltf.LoadASCIIFromFile(&model, &err, &warning, path);
  if (!ok) {
    while (!err.empty() && (err.back() == '\n' || err.back() == '\r')) err.pop_back();
    for (auto& c : err)
      if (c == '\n') c = ';';
    throw InputError(path, "glTF does not load: " + (err.empty() ? std::string("unknown tinygltf error") : err));
  }
  SceneAsset asset;
  asset.path = path;
  asset.light_units = light_units;
  asset.content_hash = hash_file(path);
  check_extensions(model, path);
  Loader(model, path, asset).run();
  if (asset.stats.degenerate_triangles)
    warn(path + ": " + std::to_string(asset.stats.degenerate_triangles) +
         " degenerate or non-finite triangles skipped");
  return asset;
}

}  // namespace icheat
