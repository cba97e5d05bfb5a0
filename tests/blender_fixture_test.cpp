// The Blender-made fixture (tests/scenes/blender/make_fixture.py, exported by Debian's
// Blender 3.4 with the glTF exporter's defaults, in its "Standard" and "Unitless" lighting
// modes): it loads, its light units come out as the script set them in Blender, both exports
// render the same image, its maps reach the shading points, and it renders without NaN.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "core/math.h"
#include "render/render.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"
#include "shading/lighting.h"

using namespace icheat;

namespace {

std::string fixture(const std::string& name = "room_maps") {
  return std::string(ICHEAT_SOURCE_DIR) + "/tests/scenes/blender/" + name + ".glb";
}

const PunctualLight& light(const SceneFrame& frame, const std::string& name) {
  for (const auto& l : frame.lights)
    if (l.name == name) return l;
  throw std::runtime_error("no light " + name);
}

}  // namespace

TEST(BlenderFixture, LightUnitsInSpecModeAreBlendersWattsAndSunStrength) {
  // The script's lamp is 100 W (W/(4π) per steradian) and its sun 3 W/m²; Blender's default
  // "Standard" lighting mode wrote them photometric (×683), which spec mode undoes.
  SceneAsset spec = SceneAsset::load(fixture());
  SceneAsset compat = SceneAsset::load(fixture(), LightUnits::Compat);
  SceneFrame fs(spec, 0.0), fc(compat, 0.0);
  EXPECT_NEAR(light(fs, "Lamp").intensity, 100.0 / (4.0 * kPiD), 1e-4 * 100.0 / (4.0 * kPiD));
  EXPECT_NEAR(light(fs, "Sun").intensity, 3.0f, 1e-5f);
  EXPECT_NEAR(light(fc, "Lamp").intensity / light(fs, "Lamp").intensity, kLumensPerWatt, 1e-3);
  EXPECT_EQ(light(fs, "Sun").type, LightType::Directional);
}

TEST(BlenderFixture, ItsMapsReachTheShadingPointsAndItRendersWithoutNaN) {
  SceneAsset asset = SceneAsset::load(fixture());
  int floor = -1, box = -1;
  for (std::size_t i = 0; i < asset.materials.size(); ++i) {
    if (asset.materials[i].name == "floor") floor = int(i);
    if (asset.materials[i].name == "box") box = int(i);
  }
  ASSERT_GE(floor, 0);
  ASSERT_GE(box, 0);
  EXPECT_TRUE(asset.materials[std::size_t(floor)].base_color_texture.present());
  EXPECT_TRUE(asset.materials[std::size_t(floor)].normal_texture.present());
  EXPECT_TRUE(asset.materials[std::size_t(box)].metallic_roughness_texture.present());
  // The exporter's default writes no TANGENT: the floor's tangents are generated.
  EXPECT_EQ(asset.stats.generated_tangents, 1u);

  SceneFrame frame(asset, 0.0);
  Camera camera = *asset.camera("", 0.0);
  const int w = 32, h = 24;
  ViewSet views = trace_view_samples(frame, camera, w, h);
  std::size_t floor_seen = 0, tilted = 0, metal_seen = 0;
  for (const auto& v : views.samples) {
    if (v.surface.material == floor) {
      ++floor_seen;
      if (glm::dot(v.surface.shading_normal, v.surface.geometric_normal) < 0.999f) ++tilted;
    }
    if (v.surface.material == box) {
      ShadingPoint p = make_shading_point(frame, v.surface, v.wo);
      if (p.bsdf.metallic > 0.5f) ++metal_seen;
    }
  }
  EXPECT_GT(floor_seen, 20u);
  EXPECT_GT(tilted, floor_seen / 3) << "the floor's normal map did not tilt its shading normals";
  EXPECT_GT(metal_seen, 0u) << "the box's metallic stripes did not reach the BRDF";

  RenderOptions options;
  options.spp = 4;
  RenderResult r = render(frame, camera, w, h, options);
  EXPECT_EQ(r.nonfinite_samples, 0u);
  double sum = 0;
  for (const auto& px : r.beauty)
    for (int c = 0; c < 3; ++c) {
      ASSERT_TRUE(std::isfinite(px[c]));
      sum += px[c];
    }
  EXPECT_GT(sum, 0.0);
}

TEST(BlenderFixture, SpecAndCompatExportsRenderTheSameImage) {
  // One Blender scene exported in both lighting modes, each read in its own mode: the same
  // radiometric lights, so the same image (same seed, same paths) up to float rounding of the
  // ×683 round trip. At 0.5 s the box has moved (the export's animation) and the emissive
  // panel (KHR_materials_emissive_strength 2) lights the room too.
  SceneAsset spec = SceneAsset::load(fixture());
  SceneAsset compat = SceneAsset::load(fixture("room_maps_compat"), LightUnits::Compat);
  ASSERT_EQ(spec.animations.size(), 1u);
  SceneFrame fs(spec, 0.5), fc(compat, 0.5);
  for (const char* name : {"Lamp", "Sun"})
    EXPECT_NEAR(light(fs, name).intensity, light(fc, name).intensity, 1e-6f * light(fc, name).intensity) << name;
  ASSERT_FALSE(fs.emitters.empty());
  EXPECT_NEAR(fs.emitters[0].radiance.x, 2.0f, 1e-6f);
  int box = spec.find_node("Box");
  ASSERT_GE(box, 0);
  // Part of the way along its 0.6 m (Blender's default Bézier easing, sampled by the exporter).
  float moved = spec.world_transforms(0.5)[std::size_t(box)][3].x - spec.world_transforms(0.0)[std::size_t(box)][3].x;
  EXPECT_GT(moved, 0.1f);
  EXPECT_LT(moved, 0.5f);
  Camera camera = *spec.camera("", 0.5);
  RenderOptions options;
  options.spp = 2;
  RenderResult a = render(fs, camera, 24, 18, options), b = render(fc, camera, 24, 18, options);
  double sa = 0, sb = 0;
  for (std::size_t i = 0; i < a.beauty.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(a.beauty[i][c], b.beauty[i][c], 1e-4f * (1.0f + b.beauty[i][c])) << "pixel " << i;
      sa += a.beauty[i][c];
      sb += b.beauty[i][c];
    }
  EXPECT_GT(sb, 0.0);
  EXPECT_NEAR(sa / sb, 1.0, 1e-5);
}
