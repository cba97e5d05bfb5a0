// Lights as Blender exports them: the three lighting modes of its exporter read back to one
// radiometric light (DESIGN §3), a shot refuses a tool given another mode than its files
// record, and a light is named by its own name or by its node's (the outliner's object).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/math.h"
#include "relight/light_overrides.h"
#include "render/render.h"
#include "scene/scene.h"
#include "tool_runner.h"

using namespace icheat;
namespace fs = std::filesystem;
using icheat::test::run_tool;

namespace {

std::string source(const std::string& rel) { return std::string(ICHEAT_SOURCE_DIR) + "/" + rel; }

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

// The scene `dir/name.gltf` as Blender's exporter would write it in `units`, from its spec-unit
// file: Blender's light of W watts (point, spot) or S W/m² (sun) is W/(4π)·683 cd and S·683 lux in
// spec, W/(4π) and S in compat, W and S in raw. Written to `out` with its buffer beside it.
std::string export_as(const std::string& dir, const std::string& name, LightUnits units, const std::string& out) {
  nlohmann::json doc = read_json(dir + "/" + name + ".gltf");
  for (auto& light : doc["extensions"]["KHR_lights_punctual"]["lights"]) {
    double radiometric = light["intensity"].get<double>() / 683.0;
    bool directional = light["type"] == "directional";
    double file = units == LightUnits::Spec     ? radiometric * 683.0
                  : units == LightUnits::Compat ? radiometric
                                                : (directional ? radiometric : radiometric * 4.0 * kPiD);
    light["intensity"] = file;
  }
  for (auto& buffer : doc["buffers"]) {
    std::string uri = buffer["uri"];
    fs::copy_file(dir + "/" + uri, out + "/" + uri, fs::copy_options::overwrite_existing);
  }
  std::string path = out + "/" + name + "_" + light_units_name(units) + ".gltf";
  std::ofstream(path) << doc.dump();
  return path;
}

}  // namespace

TEST(LightUnits, ConversionsInvertBlendersExporter) {
  // 1000 W point light, Blender Standard: 1000/(4π)·683 cd; Unitless 1000/(4π); Raw 1000.
  double w_per_sr = 1000.0 / (4.0 * kPiD);
  EXPECT_NEAR(radiometric_intensity(w_per_sr * 683.0, LightType::Point, LightUnits::Spec), w_per_sr, 1e-12 * w_per_sr);
  EXPECT_EQ(radiometric_intensity(w_per_sr, LightType::Spot, LightUnits::Compat), w_per_sr);
  EXPECT_NEAR(radiometric_intensity(1000.0, LightType::Spot, LightUnits::Raw), w_per_sr, 1e-12 * w_per_sr);
  // A 3 W/m² sun: 2049 lux in Standard, 3 in Unitless and Raw.
  EXPECT_NEAR(radiometric_intensity(2049.0, LightType::Directional, LightUnits::Spec), 3.0, 1e-12);
  EXPECT_EQ(radiometric_intensity(3.0, LightType::Directional, LightUnits::Compat), 3.0);
  EXPECT_EQ(radiometric_intensity(3.0, LightType::Directional, LightUnits::Raw), 3.0);
}

// The generator writes candela and lux; read in the default units they are the radiometric
// intensities the scene was designed with (expected.json).
TEST(LightUnits, BundledScenesReadInSpecUnitsGiveTheirDesignedLight) {
  int checked = 0;
  for (const char* dir : {"scenes/room", "scenes/stairs", "tests/scenes/point_plane", "tests/scenes/data_uri",
                          "tests/scenes/directional_plane"}) {
    nlohmann::json expected = read_json(source(std::string(dir) + "/expected.json"));
    SceneAsset asset = SceneAsset::load(source(std::string(dir) + "/" + expected["file"].get<std::string>()));
    SceneFrame frame(asset, 0.0);
    ASSERT_EQ(frame.lights.size(), expected["lights"].size()) << dir;
    for (const auto& e : expected["lights"]) {
      auto it = std::find_if(frame.lights.begin(), frame.lights.end(),
                             [&](const PunctualLight& l) { return l.node_name == e["node"].get<std::string>(); });
      ASSERT_NE(it, frame.lights.end()) << dir << " " << e["node"];
      EXPECT_FLOAT_EQ(it->intensity, e["intensity"].get<float>()) << dir << " " << e["node"];
      ++checked;
    }
  }
  EXPECT_EQ(checked, 6);
}

// One scene exported in each of Blender's modes (room: a sun and a point light; stairs: a spot)
// renders the same image when each is read in its own units.
TEST(LightUnits, SpecCompatAndRawExportsRenderTheSameImage) {
  icheat::test::TempDir out;
  for (const char* name : {"room", "stairs"}) {
    std::string dir = source(std::string("scenes/") + name);
    RenderOptions options;
    options.integrator = Integrator::Direct;
    options.spp = 2;
    std::vector<RenderResult> images;
    std::vector<std::vector<float>> intensities;
    for (LightUnits units : {LightUnits::Spec, LightUnits::Compat, LightUnits::Raw}) {
      SceneAsset asset = SceneAsset::load(export_as(dir, name, units, out.path()), units);
      SceneFrame frame(asset, 0.0);
      intensities.emplace_back();
      for (const auto& l : frame.lights) intensities.back().push_back(l.intensity);
      images.push_back(render(frame, *asset.camera("", 0.0), 40, 30, options));
    }
    ASSERT_FALSE(intensities[0].empty());
    double total = 0;
    for (std::size_t u = 1; u < images.size(); ++u) {
      ASSERT_EQ(intensities[u].size(), intensities[0].size());
      for (std::size_t k = 0; k < intensities[0].size(); ++k)
        EXPECT_NEAR(intensities[u][k], intensities[0][k], 1e-6f * intensities[0][k]) << name << " mode " << u;
      for (std::size_t p = 0; p < images[0].beauty.size(); ++p)
        for (int c = 0; c < 3; ++c) {
          float a = images[0].beauty[p][c], b = images[u].beauty[p][c];
          total += a;
          ASSERT_NEAR(b, a, 1e-5f * std::max(a, 1e-3f)) << name << " mode " << u << " pixel " << p;
        }
    }
    EXPECT_GT(total, 0.0) << name << " renders black: the comparison would be empty";
  }
}

// The mode is part of the shot: a tool given another mode than the gather set and transport
// were made with refuses (exit 3), naming the file and both modes.
TEST(LightUnits, ShotFilesRefuseAnotherMode) {
  icheat::test::TempDir dir;
  std::string scene = source("scenes/room/room.gltf");
  auto gather = run_tool("precompute-transport", {"--make-gather", scene, "--gather", "64", "--light-units", "compat",
                                                  "-o", dir / "shot.gather", "--quiet"});
  ASSERT_EQ(gather.exit_code, 0) << gather.err;
  auto rows = run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", "8x6", "-o", dir / "f.transport"});
  EXPECT_EQ(rows.exit_code, 3) << rows.err;
  EXPECT_NE(rows.err.find(dir / "shot.gather"), std::string::npos) << rows.err;
  EXPECT_NE(rows.err.find("--light-units compat"), std::string::npos) << rows.err;
  EXPECT_NE(rows.err.find("--light-units spec"), std::string::npos) << rows.err;
  EXPECT_FALSE(fs::exists(dir / "f.transport"));
  rows = run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", "8x6", "--light-units", "compat", "-o",
                                           dir / "f.transport", "--quiet"});
  ASSERT_EQ(rows.exit_code, 0) << rows.err;
  for (const char* tool : {"relight", "apply-edit"}) {
    std::vector<std::string> args = {scene, dir / "shot.gather", dir / "f.transport"};
    if (std::string(tool) == "apply-edit") args.push_back(source("scenes/room/edits/fig1_character.json"));
    args.insert(args.end(), {"--light-units", "raw", "-o", dir / "out"});
    auto r = run_tool(tool, args);
    EXPECT_EQ(r.exit_code, 3) << tool << ": " << r.err;
    EXPECT_NE(r.err.find("--light-units compat"), std::string::npos) << tool << ": " << r.err;
    EXPECT_NE(r.err.find("--light-units raw"), std::string::npos) << tool << ": " << r.err;
    EXPECT_FALSE(fs::exists(dir / "out")) << tool;
  }
  auto ok = run_tool("relight", {scene, dir / "shot.gather", dir / "f.transport", "--light-units", "compat", "-o",
                                 dir / "p.exr", "--quiet"});
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  auto bad = run_tool("render-final", {scene, "--light-units", "lumens", "-o", dir / "r.exr"});
  EXPECT_EQ(bad.exit_code, 2) << bad.err;
}

TEST(LightNames, ALightIsFoundByItsNameOrItsNodesName) {
  std::vector<PunctualLight> lights(3);
  lights[0].name = "Light", lights[0].node_name = "Lamp";
  lights[1].name = "Light.001", lights[1].node_name = "Desk";
  lights[2].name = "Desk", lights[2].node_name = "Shelf";
  EXPECT_EQ(find_light(lights, "Light", "s.gltf"), 0u);
  EXPECT_EQ(find_light(lights, "Lamp", "s.gltf"), 0u);
  EXPECT_EQ(find_light(lights, "Light.001", "s.gltf"), 1u);
  EXPECT_EQ(find_light(lights, "Shelf", "s.gltf"), 2u);
  // "Desk" is light 1's node and light 2's own name: ambiguous, a usage error listing both.
  try {
    find_light(lights, "Desk", "s.gltf");
    ADD_FAILURE() << "an ambiguous name was accepted";
  } catch (const UsageError& e) {
    std::string what = e.what();
    EXPECT_NE(what.find("Light.001 (node 'Desk')"), std::string::npos) << what;
    EXPECT_NE(what.find("Desk (node 'Shelf')"), std::string::npos) << what;
  }
  try {
    find_light(lights, "Moon", "s.gltf");
    ADD_FAILURE() << "an unknown name was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Light (node 'Lamp')"), std::string::npos) << e.what();
  }
  // Overrides and the sweep light resolve through the same lookup.
  apply_light_overrides(lights, {parse_light_override("Lamp:intensity=2")}, "s.gltf");
  EXPECT_EQ(lights[0].intensity, 2.0f);
  EXPECT_THROW(apply_light_overrides(lights, {parse_light_override("Desk:intensity=2")}, "s.gltf"), UsageError);
}

// relight on a room whose sun sits on node "Sun object" and whose fill light sits on a node
// named "sun": the node name finds the sun, "sun" is ambiguous (exit 2, both listed).
TEST(LightNames, RelightAcceptsNodeNamesAndRefusesAmbiguousOnes) {
  icheat::test::TempDir dir;
  std::string room = source("scenes/room");
  nlohmann::json doc = read_json(room + "/room.gltf");
  for (auto& node : doc["nodes"]) {
    if (node["name"] == "sun") node["name"] = "Sun object";
    else if (node["name"] == "fill_light") node["name"] = "sun";
  }
  fs::copy_file(room + "/room.bin", dir / "room.bin");
  std::string scene = dir / "renamed.gltf";
  std::ofstream(scene) << doc.dump();
  ASSERT_EQ(run_tool("precompute-transport",
                     {"--make-gather", scene, "--gather", "64", "-o", dir / "shot.gather", "--quiet"}).exit_code, 0);
  ASSERT_EQ(run_tool("precompute-transport",
                     {scene, dir / "shot.gather", "--res", "8x6", "-o", dir / "f.transport", "--quiet"}).exit_code, 0);
  std::vector<std::string> shot = {scene, dir / "shot.gather", dir / "f.transport"};
  auto with = [&](std::vector<std::string> extra) {
    auto args = shot;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  auto ok = run_tool("relight", with({"--light", "Sun object:intensity=2", "--light", "fill_light:intensity=1", "-o",
                                      dir / "p.exr", "--quiet"}));
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
  auto ambiguous = run_tool("relight", with({"--light", "sun:intensity=2", "-o", dir / "q.exr"}));
  EXPECT_EQ(ambiguous.exit_code, 2) << ambiguous.err;
  EXPECT_NE(ambiguous.err.find("sun (node 'Sun object')"), std::string::npos) << ambiguous.err;
  EXPECT_NE(ambiguous.err.find("fill_light (node 'sun')"), std::string::npos) << ambiguous.err;
  EXPECT_FALSE(fs::exists(dir / "q.exr"));
  auto sweep = run_tool("relight", with({"--sweep", "2", "--sweep-light", "sun"}));
  EXPECT_EQ(sweep.exit_code, 2) << sweep.err;
}
