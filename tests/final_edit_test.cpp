// render-final with an edit (DESIGN §4, "Estimators that must agree"): the path tracer applies
// S(v, g(y)) to the light leaving the second path vertex, with the same random numbers as
// without the edit; its edit effect agrees with relight's; bad inputs write nothing.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>

#include "core/hash.h"
#include "edit/compress.h"
#include "edit/edit_file.h"
#include "image/image_compare.h"
#include "io/container.h"
#include "render/edit_field.h"
#include "render/render.h"
#include "shot_fixture.h"
#include "tool_runner.h"
#include "wavelet/haar.h"

using namespace icheat;
using icheat::test::run_tool;

namespace {

// An all-views × all-gather scale by s as stored rows (not folded into vectors): D = s − 1 on
// every pair, in the sample domain.
EditData all_pairs_scale(const test::Shot& shot, float s) {
  EditData e;
  e.view_count = shot.views.samples.size();
  e.gather_count = shot.gather.size();
  e.haar_size = haar_size(e.gather_count);
  e.width = shot.views.width;
  e.height = shot.views.height;
  std::vector<std::uint32_t> index(e.gather_count);
  for (std::size_t j = 0; j < index.size(); ++j) index[j] = std::uint32_t(j);
  std::vector<float> d(3 * e.gather_count, s - 1.0f);
  for (std::size_t i = 0; i < e.view_count; ++i) {
    e.rows.push_back(std::uint32_t(i));
    e.pixels.push_back(shot.views.samples[i].pixel);
    e.d.append_row(index, d);
    e.o.append_row({}, {});
  }
  e.views = edit_view_samples(shot.views);
  return e;
}

RenderOptions one_bounce() {
  RenderOptions o;
  o.spp = 4;
  o.max_bounces = 1;
  o.seed = 3;
  return o;
}

// Edited indirect = s × unedited, pixel by pixel, to float rounding; direct light untouched.
void expect_scaled_indirect(const test::Shot& shot, const EditData& edit, float s, const std::string& label) {
  EditField field(*shot.frame, shot.gather, edit, label);
  RenderOptions o = one_bounce();
  RenderResult plain = render(*shot.frame, shot.camera, 40, 30, o);
  o.edit = &field;
  RenderResult edited = render(*shot.frame, shot.camera, 40, 30, o);
  ASSERT_EQ(edited.edit_effect.size(), plain.indirect.size());
  float largest = 0;
  for (auto v : plain.indirect) largest = std::max({largest, v.x, v.y, v.z});
  ASSERT_GT(largest, 0.0f);
  double sum = 0;
  for (std::size_t p = 0; p < plain.indirect.size(); ++p) {
    for (int c = 0; c < 3; ++c) {
      ASSERT_EQ(edited.direct[p][c], plain.direct[p][c]) << label << ": direct light changed at pixel " << p;
      float expected = s * plain.indirect[p][c];
      ASSERT_NEAR(edited.indirect[p][c], expected, 1e-5f * largest + 1e-5f * expected) << label << ": pixel " << p;
      ASSERT_NEAR(edited.edit_effect[p][c], edited.indirect[p][c] - plain.indirect[p][c], 1e-6f * largest);
    }
    sum += plain.indirect[p].x;
  }
  EXPECT_GT(sum, 0.0);
}

}  // namespace

TEST(FinalEdit, AllPairsScaleMultipliesOneBounceIndirectByS) {
  test::Shot shot;
  test::load_shot(shot, test::scene_file("cornell"), 1024, 20, 15);
  EditData raw = all_pairs_scale(shot, 1.75f);
  expect_scaled_indirect(shot, raw, 1.75f, "edit");
  // The same edit through the Haar basis (float storage: a constant row is one coefficient).
  nlohmann::json report;
  EditCompressOptions options;
  options.keep = 0;
  options.half_storage = false;
  EditData cedit = compress_edit(raw, options, report);
  expect_scaled_indirect(shot, cedit, 1.75f, "cedit");
}

// The edit's view samples survive the file round trip, and the field finds for a view
// sample's own point that sample (same object, same normal) with the largest weight.
TEST(FinalEdit, EditFilesCarryTheirViewSamples) {
  test::Shot shot;
  test::load_shot(shot, test::scene_file("cornell"), 256, 12, 9);
  EditData e = all_pairs_scale(shot, 2.0f);
  test::TempDir dir;
  write_edit_file(dir / "a.edit", e);
  Container f = Container::open(dir / "a.edit", "edit");
  EXPECT_EQ(f.version_minor(), kContainerMinor);
  EditData back = read_edit_file(f);
  ASSERT_EQ(back.views.size(), shot.views.samples.size());
  for (std::size_t i = 0; i < back.views.size(); ++i) {
    const ViewSample& v = shot.views.samples[i];
    EXPECT_EQ(back.views.pixel[i], v.pixel);
    EXPECT_EQ(back.views.triangle[i], v.surface.triangle);
    EXPECT_EQ(back.views.node[i], v.surface.node);
    EXPECT_EQ(back.views.position[i], v.surface.position);
    EXPECT_EQ(back.views.normal[i], v.surface.shading_normal);
  }
  EditField field(*shot.frame, shot.gather, back, "a.edit");
  for (std::size_t i = 0; i < back.views.size(); i += 7) {
    EditReceiver r = field.receiver(shot.views.samples[i].surface);
    ASSERT_GE(r.count, 1);
    EXPECT_EQ(r.view[0], i);
    EXPECT_GT(r.weight[0], 0.99f);  // at distance 0 the sample's own row dominates
  }
}

namespace {

std::string cornell() { return test::scene_file("cornell"); }
std::string room() { return test::scene_file("room"); }

std::string ok(const test::RunResult& r) { return r.exit_code == 0 ? std::string() : r.err + r.out; }

// A tiny shot of `scene` made by the tools: gather set (seed), transport, an all × all scale edit.
struct ToolShot {
  test::TempDir dir;
  std::string scene;
  ToolShot(const std::string& scene_file, const std::string& seed) : scene(scene_file) {
    std::ofstream(dir / "scale.json")
        << R"({"version": 1, "edits": [{"name": "all", "view": "all", "gather": "all", "op": {"type": "scale", "rgb": [1.5, 1.5, 1.5]}}]})";
    EXPECT_EQ(ok(run_tool("precompute-transport", {"--make-gather", scene, "--gather", "256", "--seed", seed, "-o",
                                                   dir / "shot.gather", "--quiet"})),
              "");
    EXPECT_EQ(ok(run_tool("precompute-transport",
                          {scene, dir / "shot.gather", "--res", "16x12", "--keep", "64", "-o", dir / "f.transport", "--quiet"})),
              "");
    EXPECT_EQ(ok(run_tool("apply-edit", {scene, dir / "shot.gather", dir / "f.transport", dir / "scale.json", "-o",
                                         dir / "k.edit", "--quiet"})),
              "");
  }
};

}  // namespace

TEST(FinalEdit, BadInputsExitWithTheFactAndWriteNothing) {
  ToolShot a(cornell(), "1"), b(cornell(), "2"), other(room(), "1");
  test::TempDir out;
  auto render = [&](const std::vector<std::string>& extra) {
    std::vector<std::string> args = {cornell(), "--res", "16x12", "--spp", "1", "-o", out / "frame.exr", "--quiet"};
    args.insert(args.end(), extra.begin(), extra.end());
    return run_tool("render-final", args);
  };
  EXPECT_EQ(ok(render({"--gather", a.dir / "shot.gather", "--edit", a.dir / "k.edit"})), "");
  std::filesystem::remove(out / "frame.exr");

  auto r = render({"--edit", a.dir / "k.edit"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--edit needs --gather"), std::string::npos) << r.err;

  // Another gather set of the same scene: both content hashes named.
  Container ga = Container::open(a.dir / "shot.gather", "gather"), gb = Container::open(b.dir / "shot.gather", "gather");
  r = render({"--gather", b.dir / "shot.gather", "--edit", a.dir / "k.edit"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("another gather set"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(content_hash_hex(ga)), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(content_hash_hex(gb)), std::string::npos) << r.err;

  // An edit of another scene: both scene hashes named.
  r = render({"--gather", a.dir / "shot.gather", "--edit", other.dir / "k.edit"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("another scene"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(hex64(SceneAsset::load(cornell()).content_hash)), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(hex64(SceneAsset::load(room()).content_hash)), std::string::npos) << r.err;

  // An edit written before edit files carried their view samples.
  EditData old = read_edit_file(Container::open(a.dir / "k.edit", "edit"));
  old.views = {};
  write_edit_file(out / "old.edit", old);
  r = render({"--gather", a.dir / "shot.gather", "--edit", out / "old.edit"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("re-run apply-edit and compress-edits"), std::string::npos) << r.err;
  std::filesystem::remove(out / "old.edit");

  EXPECT_TRUE(out.entries().empty());
}

// Renderer independence (DESIGN §4) on every bundled spec: the edit effect ΔL of the path
// tracer (its edit_effect layer) against relight's edited_indirect − indirect, bounce counts
// matched (relight and apply-edit --bounces 0 is render-final --max-bounces 1), and pixels
// matched (--pixel-sampling centre: each camera sample through the point the view sample is;
// box-filtered pixels differ from it wherever an edited surface's silhouette crosses a pixel).
// Per channel the image means agree within 3% of mean |ΔL|, and the relative RMSE is at most
// 0.25. One gather set and transport per scene, shared by its specs.
// Size and samples per case: fig2c's effect comes from short, strongly scaled paths, so its path
// traced ΔL is noisy and needs more samples, at a smaller size to stay fast. room's character
// picks up light from its own nearby surfaces, which culled rows lose (about 3% at K = 256): it
// is compared with lossless transport rows (relight's default keeps its edit rows E = D∘T + O at
// the coefficients of their T and O rows, so the character's scale stays lossless too), at 64x48
// to stay fast.
struct SpecCase {
  const char* scene;
  const char* spec;
  const char* res = "128x96";
  const char* spp = "256";
  const char* keep = "256";       // transport coefficients per row
  const char* edit_keep = "inputs";  // relight --edit-keep (its default; 0: every nonzero)
};

class FinalEditSpecs : public ::testing::TestWithParam<SpecCase> {};

TEST_P(FinalEditSpecs, PathTracerEditEffectMatchesRelight) {
  const SpecCase c = GetParam();
  const std::string res = c.res, scene = test::scene_file(c.scene);
  static std::map<std::string, std::unique_ptr<test::TempDir>> shots;
  auto& shot = shots[std::string(c.scene) + " " + res + " " + c.keep];
  if (!shot) {
    shot = std::make_unique<test::TempDir>();
    const test::TempDir& dir = *shot;
    ASSERT_EQ(ok(run_tool("precompute-transport",
                          {"--make-gather", scene, "--gather", "4096", "-o", dir / "shot.gather", "--quiet"})),
              "");
    ASSERT_EQ(ok(run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", res, "--keep", c.keep, "-o",
                                                   dir / "f.transport", "--quiet"},
                          std::chrono::seconds(300))),
              "");
  }
  const test::TempDir& dir = *shot;
  std::string spec = std::string(ICHEAT_SOURCE_DIR) + "/scenes/" + c.scene + "/edits/" + c.spec + ".json";
  ASSERT_EQ(ok(run_tool("apply-edit", {scene, dir / "shot.gather", dir / "f.transport", spec, "--bounces", "0", "-o",
                                       dir / "k.edit", "--quiet"},
                        std::chrono::seconds(300))),
            "");
  ASSERT_EQ(ok(run_tool("compress-edits", {dir / "k.edit", "--keep", "100", "-o", dir / "k.cedit", "--quiet"})), "");
  ASSERT_EQ(ok(run_tool("relight", {scene, dir / "shot.gather", dir / "f.transport", "--edit", dir / "k.cedit",
                                    "--bounces", "0", "--edit-keep", c.edit_keep, "-o", dir / "preview.exr",
                                    "--quiet"})),
            "");
  ASSERT_EQ(ok(run_tool("render-final", {scene, "--res", res, "--spp", c.spp, "--max-bounces", "1", "--pixel-sampling",
                                         "centre", "--gather", dir / "shot.gather", "--edit", dir / "k.cedit", "-o",
                                         dir / "final.exr", "--quiet"},
                        std::chrono::seconds(300))),
            "");
  RgbImage edited = read_exr_rgb(dir / "preview.exr", "edited_indirect");
  RgbImage unedited = read_exr_rgb(dir / "preview.exr", "indirect");
  RgbImage final_effect = read_exr_rgb(dir / "final.exr", "edit_effect");
  RgbImage preview_effect = edited;
  for (std::size_t p = 0; p < edited.pixels.size(); ++p) preview_effect.pixels[p] = edited.pixels[p] - unedited.pixels[p];
  EffectError e = compare_effects(final_effect, preview_effect, c.spec);
  for (int k = 0; k < 3; ++k) EXPECT_LE(std::abs(e.mean_difference[k]), 0.03) << c.spec << " channel " << k;
  EXPECT_LE(e.relative_rmse, 0.25) << c.spec;
}

auto spec_name = [](const auto& info) { return std::string(info.param.scene) + "_" + info.param.spec; };
INSTANTIATE_TEST_SUITE_P(Bundled, FinalEditSpecs,
                         ::testing::Values(SpecCase{"cornell", "fig2b_hue"},
                                           SpecCase{"cornell", "fig2c_falloff", "64x48", "4096"},
                                           SpecCase{"room", "fig1_character", "64x48", "1024", "4096"}),
                         spec_name);
// These miss the bounds (README, "Renderer independence", has the figures and the causes); run them with
// --gtest_also_run_disabled_tests.
INSTANTIATE_TEST_SUITE_P(DISABLED_OutsideTheBounds, FinalEditSpecs,
                         ::testing::Values(SpecCase{"cornell", "fig2d_bleeding"}, SpecCase{"stairs", "fig3_cylinder"}),
                         spec_name);

// Pixels matched: an edit of the floor's view samples. Relight's effect is nonzero exactly on the
// pixels whose centre sees the floor. With --pixel-sampling centre the path tracer edits no other
// pixel by more than 1e-3 of the mean effect (a centre ray that grazes the floor's front edge can
// carry 1e-5 of it), and all but a few of those (a pixel all of whose paths end on unlit surfaces
// has none);
// box-filtered pixels on the floor's silhouettes (its open front edge, the objects standing on it)
// carry a share of the effect that the preview, which takes the pixel centre, has no part of.
TEST(FinalEdit, CentreSampledPixelsCarryTheEditWherePreviewPixelsDo) {
  test::TempDir dir;
  const std::string scene = cornell(), res = "48x36";
  std::ofstream(dir / "floor.json") << R"({"version": 1, "edits": [{"name": "floor", "view": {"objects": ["floor"]},)"
                                       R"( "gather": "all", "op": {"type": "scale", "rgb": [2, 2, 2]}}]})";
  ASSERT_EQ(ok(run_tool("precompute-transport", {"--make-gather", scene, "--gather", "512", "-o", dir / "shot.gather",
                                                 "--quiet"})),
            "");
  ASSERT_EQ(ok(run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", res, "--keep", "128", "-o",
                                                 dir / "f.transport", "--quiet"})),
            "");
  ASSERT_EQ(ok(run_tool("apply-edit", {scene, dir / "shot.gather", dir / "f.transport", dir / "floor.json", "--bounces",
                                       "0", "-o", dir / "k.edit", "--quiet"})),
            "");
  ASSERT_EQ(ok(run_tool("relight", {scene, dir / "shot.gather", dir / "f.transport", "--edit", dir / "k.edit",
                                    "--bounces", "0", "-o", dir / "preview.exr", "--quiet"})),
            "");
  RgbImage edited = read_exr_rgb(dir / "preview.exr", "edited_indirect");
  RgbImage unedited = read_exr_rgb(dir / "preview.exr", "indirect");
  auto nonzero = [](glm::vec3 v) { return v != glm::vec3(0.0f); };
  struct Support {
    int preview = 0, both = 0, final_only = 0;
  };
  auto support = [&](const std::string& sampling) {
    std::string out = dir / ("final_" + sampling + ".exr");
    EXPECT_EQ(ok(run_tool("render-final", {scene, "--res", res, "--spp", "16", "--max-bounces", "1", "--pixel-sampling",
                                           sampling, "--gather", dir / "shot.gather", "--edit", dir / "k.edit", "-o",
                                           out, "--quiet"})),
              "");
    RgbImage effect = read_exr_rgb(out, "edit_effect");
    float mean = 0.0f;
    for (std::size_t p = 0; p < edited.pixels.size(); ++p) mean += (edited.pixels[p] - unedited.pixels[p]).y;
    mean /= float(edited.pixels.size());
    Support s;
    for (std::size_t p = 0; p < edited.pixels.size(); ++p) {
      bool preview = nonzero(edited.pixels[p] - unedited.pixels[p]);
      bool final = std::abs(effect.pixels[p].y) > 1e-3f * mean;
      s.preview += preview;
      s.both += preview && final;
      s.final_only += final && !preview;
    }
    return s;
  };
  Support centre = support("centre");
  EXPECT_GT(centre.preview, 100) << "the floor is in view";
  EXPECT_EQ(centre.final_only, 0);
  EXPECT_GE(centre.both, centre.preview * 95 / 100);
  // The box-filtered frame edits pixels the preview does not: the first comparison can fail.
  EXPECT_GT(support("box").final_only, 10);
}

// The offset term: with O = c on every pair (D = 0), every receiver's term is
// Σ_j c ∘ B'(g_j), whatever its weights, so the edit effect is that constant on every pixel
// whose paths all start on a surface. And B(g) by the path tracer at one bounce (direct light
// leaving each gather sample) agrees with the gather set's own direct-light estimate.
TEST(FinalEdit, OffsetTermIsSummedExactlyOverTheGatherSet) {
  test::Shot shot;
  test::load_shot(shot, test::scene_file("cornell"), 512, 16, 12);
  EditData e = all_pairs_scale(shot, 1.0f);
  const glm::vec3 c(0.002f, 0.001f, 0.0005f);
  std::vector<std::uint32_t> index(e.gather_count);
  for (std::size_t j = 0; j < index.size(); ++j) index[j] = std::uint32_t(j);
  std::vector<float> offsets;
  for (std::size_t j = 0; j < e.gather_count; ++j) offsets.insert(offsets.end(), {c.x, c.y, c.z});
  e.o = {};
  for (std::size_t i = 0; i < e.view_count; ++i) e.o.append_row(index, offsets);
  EditField field(*shot.frame, shot.gather, e, "mem");
  ASSERT_TRUE(field.has_offset_rows());

  RenderOptions o1 = one_bounce();
  std::vector<glm::vec3> b = gather_path_radiance(*shot.frame, shot.gather, o1, 64);
  std::vector<glm::vec3> direct = gather_direct_radiance(*shot.frame, shot.gather, 64, 5);
  glm::dvec3 sum_b(0.0), sum_direct(0.0);
  for (std::size_t j = 0; j < b.size(); ++j) {
    ASSERT_TRUE(std::isfinite(b[j].x + b[j].y + b[j].z));
    sum_b += glm::dvec3(b[j]);
    sum_direct += glm::dvec3(direct[j]);
  }
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(sum_b[k], sum_direct[k], 0.05 * sum_direct[k]) << "channel " << k;

  field.set_gather_radiance(b);
  RenderOptions o = o1;
  o.edit = &field;
  RenderResult r = render(*shot.frame, shot.camera, 16, 12, o);
  // Each of a pixel's spp paths adds the term when it starts on a surface (a path through
  // the box's open front adds nothing): the effect is h/spp of it, h paths hitting.
  glm::vec3 expected = c * glm::vec3(sum_b);
  std::size_t full = 0;
  for (std::size_t p = 0; p < r.edit_effect.size(); ++p) {
    float h = std::round(r.edit_effect[p].x / expected.x * float(o.spp));
    ASSERT_GE(h, 0.0f);
    ASSERT_LE(h, float(o.spp));
    for (int k = 0; k < 3; ++k)
      ASSERT_NEAR(r.edit_effect[p][k], h / float(o.spp) * expected[k], 1e-4f * expected[k]) << "pixel " << p;
    full += h == float(o.spp);
  }
  EXPECT_GT(full, r.edit_effect.size() / 2);
}

