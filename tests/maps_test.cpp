// The material maps real assets carry (metallicRoughnessTexture, emissiveTexture,
// normalTexture with generated or stored tangents, KHR_texture_transform, TEXCOORD_1)
// against values that follow from the fixtures' bytes (tests/scenes/maps/make_maps.py).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "render/render.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"
#include "scene/tangents.h"
#include "shading/lighting.h"

using namespace icheat;

namespace {

std::string maps_scene(const std::string& name) {
  return std::string(ICHEAT_SOURCE_DIR) + "/tests/scenes/maps/" + name + ".gltf";
}

// The first surface along ±z from (x, y, from_z): below it by default, above it with up.
SurfacePoint point_at(const SceneFrame& frame, float x, float y, float from_z = 5.0f, bool up = false) {
  auto hit = frame.intersect(Ray{{x, y, from_z}, {0, 0, up ? 1.0f : -1.0f}}, 0.0f, 100.0f);
  EXPECT_TRUE(hit.has_value()) << "nothing below " << x << ", " << y;
  return hit ? frame.surface(hit->triangle, hit->b1, hit->b2) : SurfacePoint{};
}

// A tangent-space normal texel as glTF decodes it: byte/255·2 − 1 (unnormalised).
glm::dvec3 decoded(int r, int g, int b) { return glm::dvec3(r, g, b) / 255.0 * 2.0 - 1.0; }

void expect_near(glm::vec3 got, glm::dvec3 want, double tol, const std::string& what) {
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], want[c], tol) << what << " component " << c;
}

}  // namespace

TEST(Tangents, GeneratedForAQuadAreTheAnalyticTangentAndHandedness) {
  // A quad in the xy plane, u along +x; v growing along −y (down the image, glTF's usual
  // layout) gives bitangent +y, w = +1; v growing along +y mirrors it, w = −1.
  for (float v_sign : {1.0f, -1.0f}) {
    MeshPrimitive p;
    p.positions = {{0, 0, 0}, {2, 0, 0}, {2, 1, 0}, {0, 1, 0}};
    p.normals.assign(4, {0, 0, 1});
    for (auto& q : p.positions) p.texcoords0.push_back({q.x * 0.5f, 0.5f - v_sign * q.y});
    p.indices = {0, 1, 2, 0, 2, 3};
    ASSERT_TRUE(generate_tangents(p, 0));
    ASSERT_EQ(p.tangents.size(), 4u) << "a quad of one handedness needs no split";
    for (const auto& t : p.tangents) {
      EXPECT_NEAR(t.x, 1.0f, 1e-6f);
      EXPECT_NEAR(t.y, 0.0f, 1e-6f);
      EXPECT_NEAR(t.z, 0.0f, 1e-6f);
      EXPECT_EQ(t.w, v_sign > 0 ? 1.0f : -1.0f);
    }
  }
  // A rotated layout: u along +y gives tangent +y, and a missing set gives no tangents.
  MeshPrimitive r;
  r.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  r.normals.assign(4, {0, 0, 1});
  for (auto& q : r.positions) r.texcoords0.push_back({q.y, q.x});
  r.indices = {0, 1, 2, 0, 2, 3};
  ASSERT_TRUE(generate_tangents(r, 0));
  for (const auto& t : r.tangents) EXPECT_NEAR(t.y, 1.0f, 1e-6f);
  EXPECT_FALSE(generate_tangents(r, 1));
}

TEST(Tangents, AVertexSharedByMirroredFacesIsSplitByHandedness) {
  // Two triangles sharing the edge 1–2 whose second copy of the texture is mirrored in u:
  // the shared vertices get one frame per handedness, the geometry stays the same.
  MeshPrimitive p;
  p.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {2, 0, 0}};
  p.normals.assign(4, {0, 0, 1});
  p.texcoords0 = {{0, 1}, {1, 1}, {1, 0}, {0, 1}};
  p.indices = {0, 1, 2, 1, 3, 2};
  ASSERT_TRUE(generate_tangents(p, 0));
  EXPECT_EQ(p.positions.size(), 6u);
  ASSERT_EQ(p.tangents.size(), 6u);
  for (std::size_t k = 0; k < 6; ++k) {
    float want = k < 3 ? 1.0f : -1.0f;  // the first face's frame runs along +x, the mirrored one's along −x
    EXPECT_NEAR(p.tangents[p.indices[k]].x, want, 1e-6f) << "corner " << k;
    EXPECT_EQ(p.positions[p.indices[k]], (std::array<glm::vec3, 6>{glm::vec3{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {1, 0, 0},
                                                                  {2, 0, 0}, {1, 1, 0}}[k]));
  }
}

TEST(NormalMaps, TiltTheShadingNormalAndDirectLightByTheCosine) {
  SceneAsset asset = SceneAsset::load(maps_scene("normal_mapped"));
  EXPECT_EQ(asset.stats.generated_tangents, 3u);  // the TANGENT quad keeps the file's
  SceneFrame frame(asset, 0.0);
  // Expected world normals from the texel bytes: T = +x, B = +y (v down) or −y (v up), N = +z;
  // the bitangent quads' texture has normalTexture.scale 0.5 on x and y.
  glm::dvec3 t = glm::normalize(decoded(191, 128, 238));
  glm::dvec3 b = decoded(128, 191, 238);
  b = glm::normalize(glm::dvec3(0.5 * b.x, 0.5 * b.y, b.z));
  struct Case {
    const char* name;
    float x;
    glm::dvec3 normal;
  } cases[] = {{"flat", -6, {0, 0, 1}},
               {"tangent_generated", -3, t},
               {"tangent_from_file", 0, t},
               {"bitangent_v_down", 3, b},
               {"bitangent_v_up", 6, {b.x, -b.y, b.z}}};
  ShadingPoint flat = make_shading_point(frame, point_at(frame, -6.3f, 0.4f), {0, 0, 1});
  Rng rng(1, 0);
  DirectOptions direct;
  glm::vec3 flat_light = direct_lighting(frame, flat, rng, direct);
  ASSERT_GT(flat_light.x, 0.0f);
  for (const auto& c : cases) {
    SurfacePoint sp = point_at(frame, c.x - 0.3f, 0.4f);
    expect_near(sp.shading_normal, c.normal, 2e-6, c.name);
    // Sun straight above, Lambert: direct light scales with n·ẑ of the tilted normal.
    ShadingPoint p = make_shading_point(frame, sp, {0, 0, 1});
    glm::vec3 light = direct_lighting(frame, p, rng, direct);
    EXPECT_NEAR(light.x / flat_light.x, c.normal.z, 2e-6) << c.name;
  }
}

TEST(NormalMaps, ViewSampleNormalsAndAlbedoAreThePathTracersLayers) {
  // One shading-point definition: what relight's view samples shade with is what the path
  // tracer writes to its normal and albedo layers, pixel for pixel.
  SceneAsset asset = SceneAsset::load(maps_scene("normal_mapped"));
  SceneFrame frame(asset, 0.0);
  Camera camera = *asset.camera("", 0.0);
  const int w = 60, h = 10;
  RenderOptions options;
  options.spp = 1;
  options.max_bounces = 1;
  RenderResult r = render(frame, camera, w, h, options);
  ViewSet views = trace_view_samples(frame, camera, w, h);
  ASSERT_GT(views.samples.size(), std::size_t(w * h / 3));
  std::size_t tilted = 0;
  for (const auto& v : views.samples) {
    ShadingPoint p = make_shading_point(frame, v.surface, v.wo);
    EXPECT_EQ(r.normal[v.pixel], v.surface.shading_normal) << "pixel " << v.pixel;
    EXPECT_EQ(r.albedo[v.pixel], p.bsdf.layer_albedo()) << "pixel " << v.pixel;
    if (v.surface.shading_normal.z < 0.99f) ++tilted;
    for (int c = 0; c < 3; ++c) EXPECT_TRUE(std::isfinite(r.beauty[v.pixel][c]));
  }
  EXPECT_GT(tilted, views.samples.size() / 2) << "the normal maps did not reach the view samples";
}

TEST(MetallicRoughness, ATextureTimesFactorsIsTheSameConstantFactors) {
  SceneAsset asset = SceneAsset::load(maps_scene("metal_rough"));
  SceneFrame frame(asset, 0.0);
  ShadingPoint constant = make_shading_point(frame, point_at(frame, -1.5f, 0.2f), {0, 0, 1});
  ShadingPoint textured = make_shading_point(frame, point_at(frame, 1.7f, -0.3f), {0, 0, 1});
  EXPECT_NEAR(textured.bsdf.metallic, 0.2f, 1e-6f);
  EXPECT_NEAR(textured.bsdf.alpha, 0.4f * 0.4f, 1e-6f);
  EXPECT_NEAR(textured.bsdf.metallic, constant.bsdf.metallic, 1e-6f);
  EXPECT_NEAR(textured.bsdf.alpha, constant.bsdf.alpha, 1e-6f);
  glm::vec3 n(0, 0, 1), wo = glm::normalize(glm::vec3(0.3f, 0.1f, 1.0f));
  for (glm::vec3 wi : {glm::vec3(0, 0, 1), glm::normalize(glm::vec3(-0.5f, 0.2f, 0.7f)),
                       glm::normalize(glm::vec3(0.9f, -0.1f, 0.2f))}) {
    glm::vec3 a = constant.bsdf.eval(n, wo, wi), b = textured.bsdf.eval(n, wo, wi);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(b[c], a[c], 1e-5f * a[c]);
  }
}

TEST(TextureTransform, OffsetRotationScaleAndTexCoordOverrideMapAKnownTexel) {
  SceneAsset asset = SceneAsset::load(maps_scene("texture_transform"));
  SceneFrame frame(asset, 0.0);
  // uv' = T(0.25, 0.5)·R(π/2)·S(0.5, 0.25)·uv on TEXCOORD_1: u' = 0.25 + 0.25 v, v' = 0.5 − 0.5 u.
  // uv1 = (0.25, 0.5) lands on texel (1, 1)'s centre, (0.75, 0.5) on texel (1, 0)'s. On the
  // quad, uv1 = ((x + 1)/2, (1 − y)/2).
  struct Case {
    float u, v;
    int tx, ty;
  } cases[] = {{0.25f, 0.5f, 1, 1}, {0.75f, 0.5f, 1, 0}};
  for (const auto& c : cases) {
    SurfacePoint sp = point_at(frame, 2 * c.u - 1, 1 - 2 * c.v);
    ShadingPoint p = make_shading_point(frame, sp, {0, 0, 1});
    glm::dvec3 want(srgb_to_linear((40 * c.tx + 20) / 255.0f), srgb_to_linear((40 * c.ty + 20) / 255.0f),
                    srgb_to_linear(200 / 255.0f));
    expect_near(p.bsdf.diffuse_color, want, 1e-5, "texel " + std::to_string(c.tx) + "," + std::to_string(c.ty));
  }
}

TEST(EmissiveTexture, EmitsWhatTheSameConstantFactorEmits) {
  SceneAsset textured = SceneAsset::load(maps_scene("emissive_texture"));
  SceneAsset constant = SceneAsset::load(maps_scene("emissive_constant"));
  SceneFrame ft(textured, 0.0), fc(constant, 0.0);
  ASSERT_EQ(ft.emitters.size(), 2u);
  ASSERT_EQ(fc.emitters.size(), 2u);
  double want = std::pow((150 / 255.0 + 0.055) / 1.055, 2.4);
  // The panel's front (facing −z) seen from the floor.
  ShadingPoint pt = make_shading_point(ft, point_at(ft, 0.1f, 0.2f, 0.5f, true), {0, 0, -1});
  ShadingPoint pc = make_shading_point(fc, point_at(fc, 0.1f, 0.2f, 0.5f, true), {0, 0, -1});
  expect_near(emitted_radiance(ft, pt), glm::dvec3(want), 1e-6, "textured panel");
  expect_near(emitted_radiance(fc, pc), glm::dvec3(want), 1e-6, "constant panel");
  // Floor lit by the panel: the same paths (same seed) see the same light.
  Camera camera = *textured.camera("", 0.0);
  RenderOptions options;
  options.spp = 4;
  RenderResult rt = render(ft, camera, 16, 16, options), rc = render(fc, camera, 16, 16, options);
  double st = 0, sc = 0;
  for (std::size_t i = 0; i < rt.beauty.size(); ++i) {
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(rt.beauty[i][c], rc.beauty[i][c], 1e-4f * (1.0f + rc.beauty[i][c]));
    st += rt.beauty[i].x;
    sc += rc.beauty[i].x;
  }
  EXPECT_GT(sc, 0.0);
  EXPECT_NEAR(st / sc, 1.0, 1e-5);
}
