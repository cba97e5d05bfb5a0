// Scene loading: counts against each scene's expected.json (written by the generator
// from its own geometry), the third-party Blender export, animation keyframes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "core/error.h"
#include "scene/scene.h"

using namespace icheat;
namespace fs = std::filesystem;

namespace {

std::string source(const std::string& rel) { return std::string(ICHEAT_SOURCE_DIR) + "/" + rel; }

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

struct Counts {
  std::size_t objects = 0, triangles = 0, punctual = 0, emissive = 0, cameras = 0;
};

Counts count(const SceneAsset& a) {
  Counts c;
  std::set<int> mesh_nodes;
  for (const auto& s : a.shapes) {
    mesh_nodes.insert(s.node);
    c.triangles += s.triangle_count;
    if (a.material(s.material).emissive()) ++c.emissive;
  }
  c.objects = mesh_nodes.size();
  for (const auto& n : a.nodes) {
    if (!n.in_scene) continue;
    if (n.light >= 0) ++c.punctual;
    if (n.camera >= 0) ++c.cameras;
  }
  return c;
}

std::vector<std::string> bundled_scenes() {
  std::vector<std::string> out;
  for (const char* base : {"scenes", "tests/scenes"})
    for (auto& dir : fs::directory_iterator(source(base)))
      if (dir.is_directory() && fs::exists(dir.path() / "expected.json")) out.push_back(dir.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

class BundledScene : public ::testing::TestWithParam<std::string> {};

TEST_P(BundledScene, CountsMatchTheGenerator) {
  std::string dir = GetParam();
  auto expected = read_json(dir + "/expected.json");
  SceneAsset a = SceneAsset::load(dir + "/" + expected["file"].get<std::string>());
  Counts c = count(a);
  EXPECT_EQ(c.objects, expected["objects"].get<std::size_t>());
  EXPECT_EQ(c.triangles, expected["triangles"].get<std::size_t>());
  EXPECT_EQ(c.punctual, expected["punctual_lights"].get<std::size_t>());
  EXPECT_EQ(c.emissive, expected["emissive_primitives"].get<std::size_t>());
  EXPECT_EQ(c.cameras, expected["cameras"].get<std::size_t>());
  std::vector<std::string> names;
  for (auto& n : a.nodes) names.push_back(n.name);
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, expected["node_names"].get<std::vector<std::string>>());
  EXPECT_EQ(a.stats.degenerate_triangles, 0u);
  // The frame's BVH holds every triangle and at least one light of some kind exists.
  SceneFrame f(a, 0.0);
  EXPECT_EQ(f.triangles.size(), c.triangles);
  EXPECT_GT(f.lights.size() + f.emitters.size(), 0u);
}

INSTANTIATE_TEST_SUITE_P(All, BundledScene, ::testing::ValuesIn(bundled_scenes()),
                         [](const auto& info) { return fs::path(info.param).filename().string(); });

TEST(Vinc3rCornell, LoadsWithTexturesEmissionAndNoCamera) {
  std::string path = std::string(ICHEAT_SOURCE_DIR) + "/scenes/vinc3r-cornell/cornellBox-2.80-Eevee-gltf.gltf";
  SceneAsset a = SceneAsset::load(path);
  // Independent count straight from the JSON: triangles = index count / 3 per mesh node.
  auto doc = read_json(path);
  std::size_t triangles = 0, mesh_nodes = 0;
  std::function<void(int)> visit = [&](int n) {
    const auto& node = doc["nodes"][n];
    if (node.contains("mesh")) {
      ++mesh_nodes;
      for (auto& prim : doc["meshes"][node["mesh"].get<int>()]["primitives"])
        triangles += doc["accessors"][prim["indices"].get<int>()]["count"].get<std::size_t>() / 3;
    }
    if (node.contains("children"))
      for (auto& c : node["children"]) visit(c.get<int>());
  };
  for (auto& r : doc["scenes"][0]["nodes"]) visit(r.get<int>());
  Counts c = count(a);
  EXPECT_EQ(c.objects, mesh_nodes);
  EXPECT_EQ(c.triangles + a.stats.degenerate_triangles, triangles);
  EXPECT_EQ(c.cameras, 0u);  // the 'Camera' node carries no glTF camera
  EXPECT_EQ(c.punctual, 0u);
  EXPECT_EQ(c.emissive, 1u);  // light.000's quad
  EXPECT_EQ(a.textures.size(), 2u);
  for (const auto& t : a.textures) {
    EXPECT_GT(t.width, 0);
    // A checker texture has both dark and light texels.
    float lo = 1, hi = 0;
    for (auto& x : t.texels) {
      lo = std::min(lo, x.y);
      hi = std::max(hi, x.y);
    }
    EXPECT_LT(lo, 0.3f);
    EXPECT_GT(hi, 0.5f);
  }
  const Material& suzanne = a.materials[1];
  EXPECT_EQ(suzanne.name, "suzanne.000");
  EXPECT_FLOAT_EQ(suzanne.metallic, 0.5f);
  EXPECT_FLOAT_EQ(suzanne.roughness, 0.25f);
  EXPECT_FALSE(a.camera("", 0.0).has_value());
}

TEST(Animation, NodeTransformsMatchKeyframes) {
  auto expected = read_json(source("scenes/anim/expected.json"));
  SceneAsset a = SceneAsset::load(source("scenes/anim/anim.gltf"));
  ASSERT_FALSE(a.animations.empty());
  std::set<Interpolation> kinds;
  for (auto& ch : a.animations[0].channels) kinds.insert(ch.interpolation);
  EXPECT_EQ(kinds.size(), 3u) << "the scene must exercise STEP, LINEAR and CUBICSPLINE";
  int checked = 0;
  for (auto& key : expected["keyframes"]) {
    double t = key["time"].get<double>();
    int node = a.find_node(key["node"].get<std::string>());
    ASSERT_GE(node, 0);
    auto world = a.world_transforms(t);
    // Local transform = parent⁻¹ · world.
    glm::mat4 parent = a.nodes[node].parent >= 0 ? world[a.nodes[node].parent] : glm::mat4(1.0f);
    glm::mat4 local = glm::inverse(parent) * world[node];
    auto tr = key["translation"].get<std::vector<float>>();
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(local[3][k], tr[k], 1e-4) << key.dump();
    ++checked;
  }
  for (auto& wp : expected["world_positions"]) {
    double t = wp["time"].get<double>();
    auto p = wp.contains("position") ? wp["position"].get<std::vector<float>>() : wp["head"].get<std::vector<float>>();
    auto world = a.world_transforms(t);
    glm::vec3 got(world[a.find_node("head")][3]);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(got[k], p[k], 1e-4) << wp.dump();
    ++checked;
  }
  EXPECT_GE(checked, 8);
}

TEST(SceneErrors, MalformedFilesNameTheProblem) {
  auto dir = fs::temp_directory_path() / "icheat_scene_errors";
  fs::create_directories(dir);
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return (dir / name).string();
  };
  auto message = [](const std::string& path) {
    try {
      SceneAsset::load(path);
    } catch (const InputError& e) {
      return e.describe();
    }
    return std::string("no error");
  };
  EXPECT_NE(message(write("notgltf.gltf", "\x89PNG....")).find("not a glTF file"), std::string::npos);
  EXPECT_NE(message(write("broken.gltf", "{\"asset\": {\"version\": \"2.0\"}, ")).find("glTF does not load"),
            std::string::npos);
  // An index past the vertex count names the mesh, the primitive and the accessor.
  std::string bad_index = R"({"asset":{"version":"2.0"},
    "buffers":[{"byteLength":48,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAEAAAAHAAAA"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":12}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5125,"count":3,"type":"SCALAR"}],
    "meshes":[{"name":"tri","primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
    "nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}]})";
  std::string m = message(write("bad_index.gltf", bad_index));
  EXPECT_NE(m.find("mesh 0 ('tri') primitive 0"), std::string::npos) << m;
  EXPECT_NE(m.find("out of range"), std::string::npos) << m;
  fs::remove_all(dir);
}

// The state key (DESIGN §2, "Transport reuse"): the camera and every shape's world transform,
// exact bits; not the lights.
TEST(StateKey, CameraAndGeometryOnly) {
  SceneAsset a = SceneAsset::load(source("scenes/anim/anim.gltf"));
  auto key = [&](double t) { return frame_state_key(a, *a.camera("", t), t); };
  // The walk moves in every frame up to 47 (its last key, 1.9583 s) and holds after it.
  for (int f = 0; f < 47; ++f) EXPECT_NE(key(f / 24.0), key((f + 1) / 24.0)) << f;
  for (int f = 48; f < 72; ++f) EXPECT_EQ(key(f / 24.0), key(47 / 24.0)) << f;
  double t = 60 / 24.0;
  std::uint64_t held = key(t);
  // A punctual light's node is not in it; a mesh node's transform and the camera are.
  Node lamp;
  lamp.name = "lamp";
  lamp.light = int(a.lights.size());
  lamp.in_scene = true;
  a.lights.push_back(PunctualLight{});
  a.nodes.push_back(lamp);
  a.nodes.back().translation = {1.0f, 2.0f, 3.0f};
  EXPECT_EQ(key(t), held);
  a.nodes.back().translation = {4.0f, 2.0f, 3.0f};
  EXPECT_EQ(key(t), held);
  Camera moved = *a.camera("", t);
  moved.camera_to_world[3][0] += 1e-3f;
  EXPECT_NE(frame_state_key(a, moved, t), held);
  moved = *a.camera("", t);
  moved.yfov *= 1.001f;
  EXPECT_NE(frame_state_key(a, moved, t), held);
  int couch = a.find_node("couch");
  ASSERT_GE(couch, 0);
  a.nodes[std::size_t(couch)].translation.x += 1e-4f;
  EXPECT_NE(key(t), held);
  // camera_at re-evaluates a scene camera and keeps a command-line one.
  Camera cli = look_at_camera({0, 1, 5}, {0, 1, 0}, {0, 1, 0}, 0.7f);
  EXPECT_EQ(camera_at(a, cli, t).camera_to_world, cli.camera_to_world);
  Camera scene0 = *a.camera("", 0.0);
  EXPECT_EQ(camera_at(a, scene0, t).camera_to_world, a.camera("", t)->camera_to_world);
}
