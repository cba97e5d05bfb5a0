// glTF extensions as the specification asks a loader to treat them: a required extension it
// does not implement refuses the file (exit 3, named); one only used is ignored with one
// warning each, naming the materials that carry it; KHR_materials_ior enters the BRDF.
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "core/error.h"
#include "scene/scene.h"
#include "shading/bsdf.h"
#include "tool_runner.h"

using namespace icheat;
using icheat::test::run_tool;

namespace {

std::string fixture_scene(const std::string& name) {
  return std::string(ICHEAT_SOURCE_DIR) + "/tests/scenes/extensions/" + name + ".gltf";
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

}  // namespace

TEST(GltfExtensions, ARequiredExtensionTheLoaderLacksRefusesTheFile) {
  std::string file = fixture_scene("required");
  try {
    SceneAsset::load(file);
    ADD_FAILURE() << "a file requiring unimplemented extensions loaded";
  } catch (const InputError& e) {
    std::string what = e.what();
    EXPECT_NE(what.find("KHR_draco_mesh_compression"), std::string::npos) << what;
    EXPECT_NE(what.find("EXT_meshopt_compression"), std::string::npos) << what;
    EXPECT_NE(what.find("extensionsRequired"), std::string::npos) << what;
    EXPECT_EQ(what.find("KHR_lights_punctual"), std::string::npos) << "an implemented extension was named: " << what;
  }
  icheat::test::TempDir out;
  auto r = run_tool("render-final", {file, "--eye", "0", "0", "2", "--target", "0", "0", "0", "--res", "4x4", "-o",
                                     out / "r.exr"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find(file), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("KHR_draco_mesh_compression"), std::string::npos) << r.err;
  EXPECT_TRUE(out.entries().empty());
}

TEST(GltfExtensions, UsedExtensionsTheLoaderIgnoresWarnOnceEachNamingTheMaterials) {
  std::string file = fixture_scene("ignored_materials");
  icheat::test::TempDir out;
  auto r = run_tool("render-final", {file, "--eye", "0.3", "0.3", "2", "--target", "0.3", "0.3", "0", "--res", "4x4",
                                     "--spp", "1", "-o", out / "r.exr"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(count(r.err, "ignores glTF extension"), 4u) << r.err;
  for (const char* ext : {"KHR_materials_transmission", "KHR_materials_volume", "KHR_materials_clearcoat",
                          "KHR_materials_variants"})
    EXPECT_EQ(count(r.err, std::string("ignores glTF extension ") + ext + " "), 1u) << ext << ": " << r.err;
  EXPECT_NE(r.err.find("KHR_materials_transmission (not implemented; materials 'Glass', 'Coat' render without it)"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("KHR_materials_volume (not implemented; material 'Glass' renders without it)"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("KHR_materials_clearcoat (not implemented; material 'Coat' renders without it)"), std::string::npos)
      << r.err;
  EXPECT_EQ(r.err.find("KHR_materials_specular"), std::string::npos) << "an implemented extension warned: " << r.err;
  // The implemented extension still takes effect.
  SceneAsset asset = SceneAsset::load(file);
  ASSERT_EQ(asset.materials.size(), 3u);
  EXPECT_EQ(asset.materials[2].specular_factor, 0.5f);
}

// KHR_materials_ior sets the dielectric F0 of the one BRDF; without it ior is glTF's 1.5.
TEST(GltfExtensions, IorSetsTheDielectricReflectance) {
  std::string file = fixture_scene("ior");
  SceneAsset asset = SceneAsset::load(file);
  ASSERT_EQ(asset.materials.size(), 2u);
  EXPECT_EQ(asset.materials[0].ior, 1.45f);
  EXPECT_EQ(asset.materials[1].ior, 1.5f);
  EXPECT_NEAR(resolve_bsdf(asset.materials[0], material_inputs(asset.materials[0], {}, {})).f0_dielectric.x, 0.0337359f, 1e-6f);
  EXPECT_NEAR(resolve_bsdf(asset.materials[1], material_inputs(asset.materials[1], {}, {})).f0_dielectric.x, 0.04f, 1e-7f);
  // Below the schema's minimum of 1 the file is invalid: exit 3 naming the material.
  icheat::test::TempDir dir;
  std::string text = icheat::test::read_text(file);
  std::size_t at = text.find("\"ior\": 1.45");
  ASSERT_NE(at, std::string::npos);
  std::string bad = dir / "bad_ior.gltf";
  std::ofstream(bad) << text.replace(at, 11, "\"ior\": 0.5");
  auto r = run_tool("render-final", {bad, "--eye", "0", "0", "2", "--target", "0", "0", "0", "--res", "4x4", "-o",
                                     dir / "r.exr"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("material 0 ('Material')"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("KHR_materials_ior"), std::string::npos) << r.err;
}
