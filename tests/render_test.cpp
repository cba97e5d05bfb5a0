// Renderer accuracy against analytic references (DESIGN §10) and determinism.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "core/rng.h"
#include "shading/lighting.h"
#include "render/render.h"
#include "scene/scene.h"

using namespace icheat;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string scene_dir(const std::string& name) { return std::string(ICHEAT_SOURCE_DIR) + "/tests/scenes/" + name; }

nlohmann::json analytic(const std::string& name) {
  std::ifstream in(scene_dir(name) + "/expected.json");
  return nlohmann::json::parse(in)["analytic"];
}

RenderResult render_scene(const std::string& file, int w, int h, RenderOptions o) {
  SceneAsset a = SceneAsset::load(file);
  SceneFrame f(a, 0.0);
  Camera c = *a.camera("", 0.0);
  return render(f, c, w, h, o);
}

double mean_luminance(const std::vector<glm::vec3>& v) {
  double s = 0;
  for (auto& p : v) s += (p.x + p.y + p.z) / 3.0;
  return s / double(v.size());
}

glm::vec3 centre(const RenderResult& r) { return r.beauty[std::size_t(r.height / 2) * r.width + r.width / 2]; }

}  // namespace

TEST(DirectLighting, PointLightAbovePlaneGivesRhoOverPiTimesIOverH2) {
  auto ref = analytic("point_plane");
  double rho = ref["albedo"], intensity = ref["I"], h = ref["h"];
  RenderOptions o;
  o.integrator = Integrator::Direct;
  auto r = render_scene(scene_dir("point_plane") + "/point_plane.gltf", 33, 33, o);
  double expected = rho / kPi * intensity / (h * h);
  EXPECT_NEAR(centre(r).x, expected, 1e-3 * expected);
  EXPECT_NEAR(centre(r).z, expected, 1e-3 * expected);
}

TEST(DirectLighting, DirectionalLightGivesRhoOverPiTimesECosTheta) {
  auto ref = analytic("directional_plane");
  double rho = ref["albedo"], e = ref["E"], theta = ref["theta_degrees"].get<double>() * kPi / 180.0;
  RenderOptions o;
  o.integrator = Integrator::Direct;
  auto r = render_scene(scene_dir("directional_plane") + "/directional_plane.glb", 33, 33, o);
  double expected = rho / kPi * e * std::cos(theta);
  EXPECT_NEAR(centre(r).y, expected, 1e-3 * expected);
}

TEST(DirectLighting, SpotLightFollowsTheGltfSmoothConeFalloff) {
  // point_plane's Lambert plane (y = 0) under a spot at its light's place, aimed straight down. KHR_lights_punctual's
  // cone falloff, written out here in double: t = clamp((cos φ − cos outer) / (cos inner − cos outer), 0, 1), the
  // intensity scaled by t², φ the angle from the spot's axis. Points at φ inside the inner cone (t = 1), in the
  // penumbra (at φ = 0.45, t² = 0.33 where a linear t would give 0.58), and outside the outer cone (dark).
  auto ref = analytic("point_plane");
  double rho = ref["albedo"], intensity = ref["I"], h = ref["h"];
  SceneAsset a = SceneAsset::load(scene_dir("point_plane") + "/point_plane.gltf");
  SceneFrame f(a, 0.0);
  PunctualLight spot;
  spot.type = LightType::Spot;
  spot.intensity = float(intensity);
  spot.color = glm::vec3(1.0f, 0.5f, 0.25f);
  spot.inner_cone = 0.3f;
  spot.outer_cone = 0.6f;
  spot.position = glm::vec3(0.0f, float(h), 0.0f);
  spot.direction = glm::vec3(0.0f, -1.0f, 0.0f);
  f.lights = {spot};
  const double cos_inner = std::cos(0.3), cos_outer = std::cos(0.6);
  for (double phi : {0.0, 0.2, 0.4, 0.45, 0.55, 0.65, 0.9}) {
    // A point on the plane at angle φ from the axis, in a direction off the x axis.
    double rho_xz = h * std::tan(phi);
    glm::vec3 x(float(rho_xz * 0.6), 0.0f, float(rho_xz * 0.8));
    double r2 = rho_xz * rho_xz + h * h;
    double t = std::clamp((std::cos(phi) - cos_outer) / (cos_inner - cos_outer), 0.0, 1.0);
    double expected = intensity / r2 * t * t;  // W/m² at normal incidence, per unit colour
    PunctualIncidence inc = punctual_incidence(f, spot, x, glm::vec3(0, 1, 0));
    EXPECT_NEAR(inc.radiance.x, expected, 1e-5 * intensity / r2) << "phi " << phi;
    EXPECT_NEAR(inc.radiance.z, 0.25 * expected, 1e-5 * intensity / r2) << "phi " << phi;
    // The same through the shading the direct integrator runs: the plane's hit point, its BSDF and the cosine,
    // ρ/π · E · cos θ with cos θ = cos φ on this plane.
    auto hit = f.intersect(Ray{x + glm::vec3(0, 1, 0), glm::vec3(0, -1, 0)}, 0.0f, 10.0f);
    ASSERT_TRUE(hit) << "phi " << phi;
    ShadingPoint p = make_shading_point(f, f.surface(hit->triangle, hit->b1, hit->b2), glm::vec3(0, 1, 0));
    Rng rng(1, 0);
    DirectOptions only_punctual;
    only_punctual.include_emitters = false;
    glm::vec3 lo = direct_lighting(f, p, rng, only_punctual);
    double radiance = rho / kPi * expected * std::cos(phi);
    EXPECT_NEAR(lo.x, radiance, 1e-4 * rho / kPi * intensity / r2) << "phi " << phi;
  }
}

TEST(PathTracer, WhiteFurnaceMatchesGeometricSeriesPerBounceCount) {
  auto ref = analytic("furnace");
  std::string file = scene_dir("furnace") + "/furnace.gltf";
  const auto& by_bounces = ref["radiance_by_max_bounces"];
  for (auto [bounces, expected] : {std::pair{0, by_bounces["0"].get<double>()}, {1, by_bounces["1"].get<double>()},
                                   {-1, ref["radiance_infinite_bounces"].get<double>()}}) {
    RenderOptions o;
    o.spp = 32;
    o.max_bounces = bounces;
    auto r = render_scene(file, 24, 24, o);
    double mean = mean_luminance(r.beauty);
    EXPECT_NEAR(mean, expected, 0.005 * expected) << "max_bounces " << bounces;
    EXPECT_EQ(r.nonfinite_samples, 0u);
  }
}

TEST(PathTracer, ReceiverUnderEmittingDiskMatchesLambertFormula) {
  auto ref = analytic("disk");
  double rho = ref["albedo"], radius = ref["R"], h = ref["h"], radiance = ref["L"];
  double e = kPi * radiance * radius * radius / (radius * radius + h * h);
  RenderOptions o;
  o.spp = 1024;
  o.max_bounces = 0;
  auto r = render_scene(scene_dir("disk") + "/disk.gltf", 9, 9, o);
  // The centre 3x3 pixels see the receiver within 2 mm of the axis under the disk.
  double sum = 0;
  for (int y = 3; y < 6; ++y)
    for (int x = 3; x < 6; ++x) sum += r.beauty[std::size_t(y) * 9 + x].y;
  double expected = rho / kPi * e;
  // The 128-gon inscribed in the disk has 0.03% less area: inside the 1% bound.
  EXPECT_NEAR(sum / 9, expected, 0.01 * expected);
}

TEST(PathTracer, GgxLobeConservesEnergyUnderUniformEnclosure) {
  // Reflected radiance of a white metal ball in a radiance-1 enclosure is the lobe's
  // directional albedo: at most 1, and close to 1 for a smooth lobe.
  std::map<int, double> albedo;
  for (int r100 : {10, 50, 100}) {
    char name[64];
    std::snprintf(name, sizeof name, "glossy_furnace_r%03d", r100);
    RenderOptions o;
    o.spp = 64;
    o.max_bounces = 0;
    auto r = render_scene(scene_dir(name) + "/" + name + ".gltf", 16, 16, o);
    // The centre 4x4 pixels see the ball (it fills most of the view).
    double sum = 0;
    for (int y = 6; y < 10; ++y)
      for (int x = 6; x < 10; ++x) sum += r.beauty[std::size_t(y) * 16 + x].x;
    albedo[r100] = sum / 16;
    EXPECT_LE(albedo[r100], 1.0 + 0.01) << name;
  }
  EXPECT_GT(albedo[10], 0.97);
  EXPECT_GE(albedo[10], albedo[100]);
}

TEST(Determinism, SameBytesForOneAndTwoThreads) {
  std::string file = std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/cornell.gltf";
  RenderOptions o;
  o.spp = 2;
  RenderResult one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = render_scene(file, 64, 48, o);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = render_scene(file, 64, 48, o);
  }
  ASSERT_EQ(one.beauty.size(), two.beauty.size());
  EXPECT_EQ(std::memcmp(one.beauty.data(), two.beauty.data(), one.beauty.size() * sizeof(glm::vec3)), 0);
  EXPECT_EQ(std::memcmp(one.indirect.data(), two.indirect.data(), one.indirect.size() * sizeof(glm::vec3)), 0);
}

TEST(PathTracer, NoNonFiniteSamplesOnAnyBundledScene) {
  // Every bundled scene and the third-party Blender export render with zero guarded
  // samples; the lit scenes are not black.
  std::vector<std::string> files;
  for (const char* name : {"cornell", "room", "stairs", "anim"})
    files.push_back(std::string(ICHEAT_SOURCE_DIR) + "/scenes/" + name + "/" + name + ".gltf");
  files.push_back(std::string(ICHEAT_SOURCE_DIR) + "/scenes/vinc3r-cornell/cornellBox-2.80-Eevee-gltf.gltf");
  for (const auto& file : files) {
    SceneAsset a = SceneAsset::load(file);
    SceneFrame f(a, 0.0);
    auto cam = a.camera("", 0.0);
    Camera c = cam ? *cam : look_at_camera({0, 1.5f, 5.9f}, {0, 1.5f, 0}, {0, 1, 0}, 0.8f);
    RenderOptions o;
    o.spp = 4;
    RenderResult r = render(f, c, 32, 24, o);
    EXPECT_EQ(r.nonfinite_samples, 0u) << file;
    EXPECT_GT(mean_luminance(r.beauty), 1e-3) << file;
    for (auto& p : r.beauty) ASSERT_TRUE(std::isfinite(p.x + p.y + p.z)) << file;
  }
}
