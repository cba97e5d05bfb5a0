// Final gathering (DESIGN §10, "Final gathering"): its image mean against the path tracer's,
// no non-finite values on any bundled scene, the same bytes for any thread count, and an edit's
// effect agreeing with the path tracer's (DESIGN §4, "Estimators that must agree").
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>
#include <fstream>

#include "image/image_compare.h"
#include "render/final_gather.h"
#include "render/render.h"
#include "shot_fixture.h"
#include "tool_runner.h"

using namespace icheat;
using icheat::test::run_tool;

namespace {

RenderResult render_file(const std::string& file, int w, int h, const RenderOptions& o) {
  SceneAsset a = SceneAsset::load(file);
  SceneFrame f(a, 0.0);
  auto cam = a.camera("", 0.0);
  Camera c = cam ? *cam : look_at_camera({0, 1.5f, 5.9f}, {0, 1.5f, 0}, {0, 1, 0}, 0.8f);
  return render(f, c, w, h, o);
}

RenderOptions small_fg() {
  RenderOptions o;
  o.integrator = Integrator::FinalGather;
  o.spp = 2;
  o.fg.rays = 64;
  o.fg.glossy_rays = 8;
  o.fg.photons = 20000;
  o.fg.photon_k = 32;
  return o;
}

double channel_mean(const std::vector<glm::vec3>& v) {
  double s = 0;
  for (auto& p : v) s += (double(p.x) + p.y + p.z) / 3.0;
  return s / double(v.size());
}

RgbImage image(const RenderResult& r, const std::vector<glm::vec3>& layer) { return {r.width, r.height, layer}; }

std::string ok(const test::RunResult& r) { return r.exit_code == 0 ? std::string() : r.err + r.out; }

// The edit effect (edit_effect layers) of one spec on cornell at 64x48 and --max-bounces 1, from the path tracer
// (`path_spp`) and from fg (16 spp, `fg_rays` rays a record): one gather set of 2048, a K = 256 transport, the edit
// and its cedit, made in `dir`.
struct EditEffects {
  RgbImage fg, path;
};
void cornell_edit_effects(const test::TempDir& dir, const std::string& spec, const std::string& path_spp,
                          const std::string& fg_rays, EditEffects& out) {
  std::string cornell = test::scene_file("cornell");
  const std::string res = "64x48";
  ASSERT_EQ(ok(run_tool("precompute-transport",
                        {"--make-gather", cornell, "--gather", "2048", "-o", dir / "shot.gather", "--quiet"})),
            "");
  ASSERT_EQ(ok(run_tool("precompute-transport",
                        {cornell, dir / "shot.gather", "--res", res, "--keep", "256", "-o", dir / "f.transport", "--quiet"})),
            "");
  ASSERT_EQ(ok(run_tool("apply-edit", {cornell, dir / "shot.gather", dir / "f.transport", spec, "-o", dir / "k.edit",
                                       "--quiet"})),
            "");
  ASSERT_EQ(ok(run_tool("compress-edits", {dir / "k.edit", "--keep", "100", "-o", dir / "k.cedit", "--quiet"})), "");
  ASSERT_EQ(ok(run_tool("render-final", {cornell, "--res", res, "--spp", path_spp, "--max-bounces", "1", "--gather",
                                         dir / "shot.gather", "--edit", dir / "k.cedit", "-o", dir / "path.exr",
                                         "--quiet"},
                        std::chrono::seconds(300))),
            "");
  ASSERT_EQ(ok(run_tool("render-final", {cornell, "--res", res, "--integrator", "fg", "--spp", "16", "--fg-rays",
                                         fg_rays, "--max-bounces", "1", "--gather", dir / "shot.gather", "--edit",
                                         dir / "k.cedit", "-o", dir / "fg.exr", "--quiet"},
                        std::chrono::seconds(300))),
            "");
  out.fg = read_exr_rgb(dir / "fg.exr", "edit_effect");
  out.path = read_exr_rgb(dir / "path.exr", "edit_effect");
  ASSERT_EQ(out.fg.pixels.size(), out.path.pixels.size());
}

// Per channel, fg's image mean of the effect within `bound` of the path tracer's mean |ΔL|.
void expect_effect_means_agree(const EditEffects& e, double bound) {
  for (int c = 0; c < 3; ++c) {
    double mean_fg = 0, mean_path = 0, mean_abs = 0;
    for (std::size_t p = 0; p < e.path.pixels.size(); ++p) {
      mean_fg += e.fg.pixels[p][c];
      mean_path += e.path.pixels[p][c];
      mean_abs += std::abs(e.path.pixels[p][c]);
    }
    ASSERT_GT(mean_abs, 0.0) << "channel " << c << ": the edit changes nothing";
    EXPECT_LE(std::abs(mean_fg - mean_path), bound * mean_abs) << "channel " << c;
  }
}

}  // namespace

// The classic two-pass estimate is consistent, not unbiased: the image mean of the reflected
// light (direct + indirect layers) on the bundled cornell, room and stairs (whose steps' edges
// test the photon density estimate at surface boundaries) against the path tracer at
// many samples within 1%, the budget the README's bias figures meet. The emitted layer is left
// out: at this size a few pixels on the light's edge carry most of its sampling noise, the same
// for both integrators (their camera samples differ).
TEST(FinalGather, ImageMeanMatchesThePathTracer) {
  auto reflected = [](const RenderResult& r) {
    std::vector<glm::vec3> v(r.direct.size());
    for (std::size_t p = 0; p < v.size(); ++p) v[p] = r.direct[p] + r.indirect[p];
    return RgbImage{r.width, r.height, v};
  };
  for (const char* name : {"cornell", "room", "stairs"}) {
    RenderOptions ref;
    ref.spp = 256;
    ref.seed = 11;
    RenderResult path = render_file(test::scene_file(name), 48, 36, ref);
    RenderOptions o;
    o.integrator = Integrator::FinalGather;
    o.spp = 4;
    // At 48x36 the default 24-pixel record radius spans stairs' steps in one record: its
    // bound here keeps the cache's share of the bias out of the photon map's check.
    if (std::strcmp(name, "stairs") == 0) o.fg.max_spacing = 8.0f;
    // On the room at 48x36 a record's radius is at least 1.5 pixels, 0.1-0.2 m, and records
    // beside the chair's and the walls' contacts interpolate over them light the contacts lack
    // (+1% of the image); records of a smaller share of their rays' harmonic mean distance keep
    // that share of the bias out of the photon map's check too.
    if (std::strcmp(name, "room") == 0) o.fg.accuracy = 0.15f;
    RenderResult fg = render_file(test::scene_file(name), 48, 36, o);
    ImageError e = compare_images(reflected(fg), reflected(path), name);
    EXPECT_LE(std::abs(e.relative_mean_difference), 0.01) << name;
    ImageError ind = compare_images(image(fg, fg.indirect), image(path, path.indirect), name);
    EXPECT_LE(std::abs(ind.relative_mean_difference), 0.03) << name << ": indirect";
    EXPECT_GT(fg.fg.records, 0u) << name;
    EXPECT_GT(fg.fg.photons, 0u) << name;
    EXPECT_EQ(fg.nonfinite_samples, 0u) << name;
  }
}

TEST(FinalGather, NoNonFiniteValuesOnAnyBundledScene) {
  std::vector<std::string> files;
  for (const char* name : {"cornell", "room", "stairs", "anim"}) files.push_back(test::scene_file(name));
  files.push_back(std::string(ICHEAT_SOURCE_DIR) + "/scenes/vinc3r-cornell/cornellBox-2.80-Eevee-gltf.gltf");
  for (const auto& file : files) {
    RenderResult r = render_file(file, 32, 24, small_fg());
    EXPECT_EQ(r.nonfinite_samples, 0u) << file;
    EXPECT_GT(channel_mean(r.indirect), 1e-4) << file << ": no indirect light";
    for (auto& p : r.beauty) ASSERT_TRUE(std::isfinite(p.x + p.y + p.z)) << file;
    for (auto& p : r.indirect) ASSERT_TRUE(std::isfinite(p.x + p.y + p.z) && p.x >= 0 && p.y >= 0 && p.z >= 0) << file;
  }
}

// Records are placed in a fixed order and each draws its own random numbers: the thread count
// changes neither the records nor a byte of any layer.
TEST(FinalGather, SameBytesForOneAndTwoThreads) {
  RenderResult one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = render_file(test::scene_file("cornell"), 48, 36, small_fg());
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = render_file(test::scene_file("cornell"), 48, 36, small_fg());
  }
  ASSERT_EQ(one.beauty.size(), two.beauty.size());
  EXPECT_EQ(one.fg.records, two.fg.records);
  EXPECT_EQ(one.fg.photons, two.fg.photons);
  EXPECT_EQ(std::memcmp(one.beauty.data(), two.beauty.data(), one.beauty.size() * sizeof(glm::vec3)), 0);
  EXPECT_EQ(std::memcmp(one.indirect.data(), two.indirect.data(), one.indirect.size() * sizeof(glm::vec3)), 0);
  EXPECT_EQ(one.records, two.records);
}

// The records layer marks each record's pixel once; a coarser accuracy makes fewer records
// and no record is smaller than the spacing bound allows.
TEST(FinalGather, RecordsLayerAndSpacingBound) {
  RenderOptions o = small_fg();
  RenderResult fine = render_file(test::scene_file("cornell"), 48, 36, o);
  double marked = 0;
  for (float v : fine.records) marked += v;
  EXPECT_EQ(std::size_t(marked), fine.fg.records);
  o.fg.accuracy = 1.5f;
  o.fg.min_spacing = 4.0f;
  RenderResult coarse = render_file(test::scene_file("cornell"), 48, 36, o);
  EXPECT_LT(coarse.fg.records, fine.fg.records);
  // Records at least 4 px in radius, each covering the points near it: far fewer than pixels.
  EXPECT_LT(coarse.fg.records, std::size_t(48 * 36 / 16));
}

// With no indirect bounce allowed the integrator is direct light only: the indirect layer is 0
// and the direct layer is the path tracer's estimate of the same light.
TEST(FinalGather, ZeroBouncesIsDirectLightOnly) {
  RenderOptions o = small_fg();
  o.max_bounces = 0;
  RenderResult r = render_file(test::scene_file("cornell"), 32, 24, o);
  for (auto& p : r.indirect) ASSERT_EQ(p, glm::vec3(0.0f));
  EXPECT_EQ(r.fg.records, 0u);
  EXPECT_GT(channel_mean(r.direct), 1e-3);
}

// Renderer independence for final gathering: the edit effect ΔL of fg against the path
// tracer's on the cornell fig2b spec, both from render-final with the same edit file: per
// channel means within 3% of mean |ΔL|, relative RMSE of ΔL at most 0.25. At 64x48 a few
// hundred records carry the whole effect on the cone and the box, so their noise alone moves
// the means by ±3% at the default 256 rays: 1024 rays per record here, and enough path
// samples that the reference's own noise is ±1% (README, "Final gathering").
TEST(FinalGather, EditEffectMatchesThePathTracerOnFig2b) {
  test::TempDir dir;
  EditEffects e;
  ASSERT_NO_FATAL_FAILURE(
      cornell_edit_effects(dir, std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/edits/fig2b_hue.json", "1024", "1024", e));
  ASSERT_NO_FATAL_FAILURE(expect_effect_means_agree(e, 0.03));
  ImageError err = compare_images(e.fg, e.path, "edit effect");
  EXPECT_LE(err.relative_rmse, 0.25);
}

// The edit effect an irradiance record carries where the edit's scale varies with the receiver:
// cornell fig2c's falloff of the sphere's light, on the box alone (diffuse, so its whole effect
// comes from the cache). The falloff's S grows along the box's face towards the sphere's far
// side, and the sphere is a small share of the gather set. A record that extrapolated its edited
// irradiance with its own receiver's S, and a signature that averaged D over every gather sample,
// took the box's effect 22-25% low here. Bound: per channel mean within 8% of mean |ΔL|, the
// noise of both estimates (fg's records at 4096 rays, the path tracer at 2048 spp, each about
// ±3-4% on the box), not the 3% of the whole image (README, "Final gathering").
TEST(FinalGather, EditEffectOnTheBoxFollowsTheReceiversScale) {
  test::TempDir dir;
  std::ofstream(dir / "box.json")
      << R"({"version": 1, "edits": [{"name": "sphere light reaches further", "view": {"objects": ["box"]},)"
         R"( "gather": {"objects": ["sphere"]}, "op": {"type": "falloff", "exponent": 0.5, "reference_distance": 0.3}}]})";
  EditEffects e;
  ASSERT_NO_FATAL_FAILURE(cornell_edit_effects(dir, dir / "box.json", "2048", "4096", e));
  ASSERT_NO_FATAL_FAILURE(expect_effect_means_agree(e, 0.08));
}

// The light seen directly: traced by its own camera rays only in pixels an emissive triangle's
// screen box reaches. Its image mean agrees with the shaded samples' own estimate
// (--fg-emission-samples 1, every pixel, as many rays) within 1%, from the bundled camera and from one inside the box
// whose wide view has the light reach behind the camera plane.
TEST(FinalGather, EmittedLightFromItsOwnRaysMatchesTheShadedSamples) {
  SceneAsset a = SceneAsset::load(test::scene_file("cornell"));
  SceneFrame f(a, 0.0);
  std::vector<Camera> cameras = {*a.camera("", 0.0), look_at_camera({0, 1.5f, 0.1f}, {0, 1.8f, -1}, {0, 1, 0}, 2.4f)};
  for (const Camera& c : cameras) {
    RenderOptions o = small_fg();
    o.spp = 16;
    o.max_bounces = 0;
    auto emitted = [&](int samples) {
      o.fg.emission_samples = samples;
      RenderResult r = render(f, c, 48, 36, o);
      std::vector<glm::vec3> e(r.beauty.size());
      for (std::size_t i = 0; i < e.size(); ++i) e[i] = r.beauty[i] - r.direct[i] - r.indirect[i];
      return channel_mean(e);
    };
    double own = emitted(16);
    o.spp = 256;  // as many camera rays a pixel as 16 x 16
    double shaded = emitted(1);
    ASSERT_GT(shaded, 1e-3);
    EXPECT_NEAR(own / shaded, 1.0, 0.01);
  }
}
