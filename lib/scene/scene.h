// Scenes: a glTF asset loaded once (SceneAsset), evaluated at a frame into world-space
// triangles, lights and an Embree BVH (SceneFrame). Units and light semantics: DESIGN §3.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "scene/material.h"

namespace icheat {

struct Ray {
  glm::vec3 origin;
  glm::vec3 direction;  // unit length
};

// Perspective pinhole camera. Looks down its local -z (glTF convention).
struct Camera {
  std::string name;
  glm::mat4 camera_to_world{1.0f};
  float yfov = 0.7f;          // radians, vertical
  // A ray through image position (px, py) in pixels, (0,0) the top-left corner.
  Ray generate_ray(float px, float py, int width, int height) const;
  glm::vec3 position() const { return glm::vec3(camera_to_world[3]); }
  glm::vec3 forward() const { return -glm::normalize(glm::vec3(camera_to_world[2])); }
};

// A camera from the command line (--eye/--target/--up/--fov), DESIGN §7.
Camera look_at_camera(glm::vec3 eye, glm::vec3 target, glm::vec3 up, float yfov_radians);

enum class LightType { Point, Spot, Directional };

// How a file's KHR_lights_punctual `intensity` is read: Blender's three lighting modes.
//   Spec:   the glTF specification's photometric units, candela (point, spot) and lux
//           (directional), converted with 683 lm/W as Blender's importer does;
//   Compat: radiometric already, W/sr and W/m² (Blender's "Unitless");
//   Raw:    Blender's own light values, watts of a point/spot light's total power
//           (spread over 4π sr) and W/m² for a sun.
enum class LightUnits { Spec, Compat, Raw };
inline constexpr double kLumensPerWatt = 683.0;
// "spec", "compat", "raw": the names of the command line and of file headers.
const char* light_units_name(LightUnits units);
// The renderer's radiometric intensity (W/sr for point and spot, W/m² for directional) of
// a glTF `intensity` given in `units`.
double radiometric_intensity(double intensity, LightType type, LightUnits units);

struct PunctualLight {
  std::string name;
  std::string node_name;      // the node carrying it (what Blender's outliner shows); per frame
  LightType type = LightType::Point;
  glm::vec3 color{1.0f};
  float intensity = 1.0f;     // W/sr for point and spot, W/m² for directional
  float range = 0.0f;         // 0 = infinite; glTF's recommended smooth window otherwise
  float inner_cone = 0.0f;    // radians
  float outer_cone = 0.7853982f;
  // World space at the evaluated frame.
  glm::vec3 position{0.0f};
  glm::vec3 direction{0.0f, 0.0f, -1.0f};  // the direction light travels (node -z)
};

struct Node {
  std::string name;
  int parent = -1;
  std::vector<int> children;
  int mesh = -1, camera = -1, light = -1;
  bool has_matrix = false;
  glm::mat4 matrix{1.0f};
  glm::vec3 translation{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};
  glm::vec3 scale{1.0f};
  bool in_scene = false;  // reachable from the default scene's roots
};

struct MeshPrimitive {
  std::vector<glm::vec3> positions, normals;  // object space
  std::vector<glm::vec2> texcoords0, texcoords1;
  // Object-space tangent and handedness (glTF TANGENT: bitangent = cross(n, t)·w), from the
  // file or generated (scene/tangents.h); only for primitives whose material has a normal
  // texture, empty otherwise.
  std::vector<glm::vec4> tangents;
  std::vector<std::uint32_t> indices;  // 3 per triangle; degenerate triangles removed at load
  int material = -1;                   // -1: the glTF default material
};

struct Mesh {
  std::string name;
  std::vector<MeshPrimitive> primitives;
};

enum class Interpolation { Step, Linear, CubicSpline };
enum class AnimatedPath { Translation, Rotation, Scale };

struct AnimationChannel {
  int node = -1;
  AnimatedPath path = AnimatedPath::Translation;
  Interpolation interpolation = Interpolation::Linear;
  std::vector<float> times;
  std::vector<glm::vec4> values;  // CUBICSPLINE: in-tangent, value, out-tangent per key
};

struct Animation {
  std::string name;
  std::vector<AnimationChannel> channels;
  float duration = 0.0f;
};

struct CameraDef {
  std::string name;
  float yfov = 0.7f, aspect_ratio = 0.0f;
};

// One (mesh node, primitive) pair: the unit of geometry, materials and object ids.
struct Shape {
  int node = -1, mesh = -1, primitive = -1, material = -1;
  std::uint32_t first_triangle = 0, triangle_count = 0;  // in SceneFrame's global arrays
};

struct LoadStats {
  std::size_t degenerate_triangles = 0;
  std::size_t computed_normals = 0;  // primitives whose normals were computed
  std::size_t generated_tangents = 0;  // normal-mapped primitives whose tangents were generated
};

class SceneAsset {
 public:
  // Loads .gltf (with .bin or data URIs) or .glb, light intensities read in `light_units`;
  // InputError naming the file and the accessor, node or material on any malformed content.
  static SceneAsset load(const std::string& path, LightUnits light_units = LightUnits::Spec);

  std::string path;
  LightUnits light_units = LightUnits::Spec;  // how the file's intensities were read
  std::uint64_t content_hash = 0;  // of the glTF/glb file itself
  std::vector<Node> nodes;
  std::vector<int> roots;
  std::vector<Mesh> meshes;
  std::vector<Material> materials;  // index -1 maps to default_material
  Material default_material;
  std::vector<Texture> textures;
  std::vector<CameraDef> cameras;
  std::vector<PunctualLight> lights;  // definitions; positions filled in per frame
  std::vector<Animation> animations;
  std::vector<Shape> shapes;  // scene order (depth first), stable across frames
  LoadStats stats;

  const Material& material(int index) const { return index < 0 ? default_material : materials[index]; }
  int find_node(const std::string& name) const;  // -1 if absent
  // World transforms of every node at `time` seconds (all animations applied).
  std::vector<glm::mat4> world_transforms(double time) const;
  // Cameras in the scene: nodes that carry a camera, in node order.
  std::vector<int> camera_nodes() const;
  // The scene's camera `selector` (name or index; empty = first) at `time`.
  std::optional<Camera> camera(const std::string& selector, double time) const;
  std::size_t triangle_count() const;
};

// A frame's state key (DESIGN §2, "Transport reuse"): XXH3-64 of what can differ between the
// frames of one shot and the transport depends on, the shot camera (camera_to_world, yfov)
// and the world transform of every shape's node at `time`. Punctual lights are left out (T
// does not depend on them); the scene file (materials, textures, meshes), the gather set and
// the tool's options are a transport's recorded inputs, the same for every frame of a shot.
// Two frames of a shot with equal keys have the same transport, bit for bit.
std::uint64_t frame_state_key(const SceneAsset& asset, const Camera& camera, double time);
// The shot camera `recorded` (as a transport records it) at another time: a scene camera,
// named by its node, evaluated at `time`; a command-line or fitted camera (no scene camera
// of that name) unchanged.
Camera camera_at(const SceneAsset& asset, const Camera& recorded, double time);

struct EmissiveTriangle {
  std::uint32_t triangle;  // global triangle index in SceneFrame
  // Emitted radiance of the front face (W/(m²·sr)); with an emissive texture its mean over
  // the texture, which only weights the pick (the sampled point's own texel is emitted).
  glm::vec3 radiance;
  float area;
  bool double_sided;
  bool textured;  // radiance varies over the triangle (an emissive texture)
};

struct Hit {
  float t = 0.0f;
  std::uint32_t triangle = 0;
  float b1 = 0.0f, b2 = 0.0f;  // barycentrics of vertices 1 and 2
};

// What a ray hit, ready for shading.
// Sixteen shadow rays traced together (Embree's packet path): coherent rays, such as
// neighbouring view samples towards one gather point, trace several times faster.
struct ShadowPacket16 {
  float ox[16], oy[16], oz[16], dx[16], dy[16], dz[16], tmax[16];
  int valid[16];      // -1 active, 0 inactive (Embree's convention)
  bool occluded[16];  // output
  // Every lane inactive but holding finite data: Embree's packet path checks all lanes.
  ShadowPacket16() {
    for (int a = 0; a < 16; ++a) {
      ox[a] = oy[a] = oz[a] = dx[a] = dy[a] = tmax[a] = 0.0f;
      dz[a] = 1.0f;
      valid[a] = 0;
      occluded[a] = false;
    }
  }
  void set(int lane, glm::vec3 origin, glm::vec3 direction, float length) {
    ox[lane] = origin.x;
    oy[lane] = origin.y;
    oz[lane] = origin.z;
    dx[lane] = direction.x;
    dy[lane] = direction.y;
    dz[lane] = direction.z;
    tmax[lane] = length;
    valid[lane] = -1;
  }
};

struct SurfacePoint {
  glm::vec3 position{0.0f};
  glm::vec3 geometric_normal{0.0f};  // unit, by winding (front face)
  // Unit: the interpolated normal, tilted by the material's normal texture where it has one,
  // and turned to the geometric normal's hemisphere as the interpolated one is.
  glm::vec3 shading_normal{0.0f};
  TexCoords uv{};  // TEXCOORD_0, TEXCOORD_1
  std::uint32_t triangle = 0;
  int shape = -1;
  int material = -1;
  int node = -1;
};

class SceneFrame {
 public:
  SceneFrame(const SceneAsset& asset, double time);
  ~SceneFrame();
  SceneFrame(const SceneFrame&) = delete;
  SceneFrame& operator=(const SceneFrame&) = delete;

  const SceneAsset& asset() const { return *asset_; }
  double time() const { return time_; }

  std::optional<Hit> intersect(const Ray& ray, float tmin, float tmax) const;
  bool occluded(glm::vec3 origin, glm::vec3 direction, float tmin, float tmax) const;
  void occluded16(ShadowPacket16& packet) const;
  // The segment visible() traces between two surface points: origin, unit direction and
  // length, both ends offset off their surfaces. Returns false when the points touch.
  bool visibility_segment(glm::vec3 a, glm::vec3 na, glm::vec3 b, glm::vec3 nb, glm::vec3& origin, glm::vec3& direction,
                          float& length) const;
  // Visibility between two surface points, offsetting both ends along their normals by a
  // scale-relative epsilon so self-intersection never counts.
  bool visible(glm::vec3 a, glm::vec3 na, glm::vec3 b, glm::vec3 nb) const;
  // The one definition of a surface point: every integrator, sample set and edit builds
  // its points here, so normal mapping and texture coordinates agree everywhere.
  SurfacePoint surface(std::uint32_t triangle, float b1, float b2) const;
  TexCoords texcoords_at(std::uint32_t triangle, float b1, float b2) const;

  // Global triangle arrays (world space at this frame).
  std::vector<glm::vec3> positions;
  std::vector<glm::vec3> normals;
  std::vector<glm::vec2> texcoords0, texcoords1;  // zero where the primitive has none
  std::vector<glm::vec4> tangents;  // world space, w the handedness; zero where none
  std::vector<glm::uvec3> triangles;
  std::vector<std::uint32_t> triangle_shape;
  std::vector<PunctualLight> lights;
  std::vector<EmissiveTriangle> emitters;
  std::vector<float> emitter_cdf;  // by emitted power, last = 1
  glm::vec3 bounds_min{0.0f}, bounds_max{0.0f};
  float scene_scale = 1.0f;  // bounding-box diagonal; epsilons are relative to it

  // Picks an emitter by power from u ∈ [0,1); returns its index and probability.
  std::pair<std::size_t, float> pick_emitter(float u) const;

 private:
  const SceneAsset* asset_;
  double time_;
  struct EmbreeState;
  std::unique_ptr<EmbreeState> embree_;
};

}  // namespace icheat
