// interp-keys (DESIGN §4, "Keyframes"): temporal weights, the key's own edit at its frame, the
// interpolated edit against the spec applied directly at in-between frames of the anim walk,
// clamping outside the keys' range, and keys that do not belong to the shot.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>

#include "edit/edit_file.h"
#include "edit/shot_inputs.h"
#include "io/container.h"
#include "relight/engine.h"
#include "render/interp_keys.h"
#include "shot_fixture.h"
#include "tool_runner.h"

using namespace icheat;
using icheat::test::run_tool;

namespace {

double sum_weights(const std::vector<std::pair<std::size_t, double>>& w) {
  double s = 0;
  for (auto [k, v] : w) s += v;
  return s;
}

}  // namespace

TEST(InterpKeys, KeyWeights) {
  std::vector<int> keys = {0, 24, 47};
  for (auto interp : {KeyInterpolation::Linear, KeyInterpolation::Smooth}) {
    // At a key: that key alone, weight exactly 1; outside the range: the nearest key (clamped).
    for (int f : {0, 24, 47}) {
      auto w = key_weights(keys, f, interp);
      ASSERT_EQ(w.size(), 1u);
      EXPECT_EQ(keys[w[0].first], f);
      EXPECT_EQ(w[0].second, 1.0);
    }
    EXPECT_EQ(key_weights(keys, -5, interp), (std::vector<std::pair<std::size_t, double>>{{0, 1.0}}));
    EXPECT_EQ(key_weights(keys, 60, interp), (std::vector<std::pair<std::size_t, double>>{{2, 1.0}}));
    for (int f = 1; f < 47; ++f) EXPECT_NEAR(sum_weights(key_weights(keys, f, interp)), 1.0, 1e-12) << f;
  }
  auto w = key_weights(keys, 6, KeyInterpolation::Linear);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_DOUBLE_EQ(w[0].second, 0.75);
  EXPECT_DOUBLE_EQ(w[1].second, 0.25);
  // Catmull-Rom at the middle of key 0 to 24 (the first key repeated before it): weights of
  // keys 0, 24, 47 = (-1/16 + 9/16, 9/16, -1/16).
  auto s = key_weights(keys, 12, KeyInterpolation::Smooth);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_DOUBLE_EQ(s[0].second, 0.5);
  EXPECT_DOUBLE_EQ(s[1].second, 0.5625);
  EXPECT_DOUBLE_EQ(s[2].second, -0.0625);
}

namespace {

constexpr const char* kRes = "64x36";

// "f12.transport" and the like, appended piecewise (GCC 12's -Wrestrict misfires on a + chain).
std::string numbered(const char* prefix, int f, const char* suffix) {
  std::string s = prefix;
  s += std::to_string(f);
  s += suffix;
  return s;
}

// The anim walk at a small size: the gather set, and on first use a frame's transport and the
// keyed spec applied and compressed there (the keys 0 and 24, and the frames checked).
class AnimShot : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    auto r = run_tool("precompute-transport", {scene(), "--make-gather", "--gather", "1024", "-o", gather(), "-q"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string path(const std::string& name) { return (*dir_) / name; }
  static std::string scene() { return test::scene_file("anim"); }
  static std::string spec() { return std::string(ICHEAT_SOURCE_DIR) + "/scenes/anim/edits/walk_keyed.json"; }
  static std::string gather() { return path("shot.gather"); }
  static std::string transport(int f) {
    std::string out = path(numbered("f", f, ".transport"));
    if (!std::filesystem::exists(out)) {
      auto r = run_tool("precompute-transport", {scene(), gather(), "--res", kRes, "--frame", std::to_string(f), "--keep",
                                                 "256", "-o", out, "-q"});
      EXPECT_EQ(r.exit_code, 0) << r.err;
    }
    return out;
  }
  // The spec applied at frame f (the keys 0 and 24, and the ground truth elsewhere).
  static std::string direct(int f) {
    std::string raw = path(numbered("d", f, ".edit")), out = path(numbered("d", f, ".cedit"));
    if (!std::filesystem::exists(out)) {
      auto r = run_tool("apply-edit", {scene(), gather(), transport(f), spec(), "-o", raw, "-q"});
      EXPECT_EQ(r.exit_code, 0) << r.err;
      r = run_tool("compress-edits", {raw, "-o", out, "-q"});
      EXPECT_EQ(r.exit_code, 0) << r.err;
    }
    return out;
  }
  static std::string interp(int f, const std::vector<std::string>& keys, const std::string& mode = "linear") {
    std::string out = path(numbered("i", f, "_") + mode + ".cedit");
    std::vector<std::string> args = {scene(), gather(), transport(f)};
    args.insert(args.end(), keys.begin(), keys.end());
    args.insert(args.end(), {"--interp", mode, "-o", out, "-q"});
    auto r = run_tool("interp-keys", args);
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return out;
  }
  // The relit edit effect (edited_indirect − indirect) per view sample, and the objects seen.
  struct Effect {
    std::vector<glm::dvec3> effect;
    std::vector<int> node;
  };
  static Effect effect(int f, const std::string& edit) {
    ShotInputs in = load_shot_inputs(scene(), gather(), transport(f), LightUnits::Spec, edit);
    RelightOptions o;
    o.gather_samples = 4;
    o.view_samples = 1;
    Relighter r(*in.frame, in.gather, in.transport.views, in.transport.rows, &*in.edit, o);
    RelightImage img = r.relight();
    Effect e;
    for (std::size_t i = 0; i < img.indirect.size(); ++i) {
      e.effect.push_back(glm::dvec3(img.edited_indirect[i]) - glm::dvec3(img.indirect[i]));
      e.node.push_back(in.transport.views.samples[i].surface.node);
    }
    return e;
  }
  static test::TempDir* dir_;
};
test::TempDir* AnimShot::dir_ = nullptr;

struct Agreement {
  double mean_error = 0, rel_rmse = 0;  // per channel, worst: |mean a − mean b| / mean |b|, rms(a − b) / rms(b)
};
Agreement compare(const std::vector<glm::dvec3>& a, const std::vector<glm::dvec3>& b) {
  Agreement out;
  for (int c = 0; c < 3; ++c) {
    double ma = 0, mb = 0, mabs = 0, d2 = 0, b2 = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
      ma += a[i][c];
      mb += b[i][c];
      mabs += std::abs(b[i][c]);
      d2 += (a[i][c] - b[i][c]) * (a[i][c] - b[i][c]);
      b2 += b[i][c] * b[i][c];
    }
    out.mean_error = std::max(out.mean_error, std::abs(ma - mb) / mabs);
    out.rel_rmse = std::max(out.rel_rmse, std::sqrt(d2 / b2));
  }
  return out;
}

}  // namespace

// At a key's own frame the result is the key's edit: the same rows, coefficients to float
// precision, the same relit effect.
TEST_F(AnimShot, AtAKeyItsOwnEdit) {
  for (int f : {0, 24}) {
    std::string out = interp(f, {direct(0), direct(24)});
    EditData a = read_edit_file(Container::open(out, "cedit")), k = read_edit_file(Container::open(direct(f), "cedit"));
    ASSERT_EQ(a.rows, k.rows);
    ASSERT_EQ(a.d.index.size(), k.d.index.size());
    ASSERT_EQ(a.o.index.size(), k.o.index.size());
    for (std::size_t e = 0; e < a.d.index.size(); ++e) ASSERT_EQ(a.d.index[e], k.d.index[e]);
    for (std::size_t e = 0; e < a.d.value.size(); ++e) ASSERT_EQ(a.d.value[e], k.d.value[e]);
    for (std::size_t e = 0; e < a.o.value.size(); ++e) ASSERT_EQ(a.o.value[e], k.o.value[e]);
    for (auto d : a.disocclusion) ASSERT_EQ(d, 0);
    Agreement g = compare(effect(f, out).effect, effect(f, direct(f)).effect);
    EXPECT_LE(g.rel_rmse, 1e-3) << "frame " << f;
  }
}

// Ground truth: the keys' edit interpolated to frames 6, 12 and 18, relit, against the spec
// applied directly there.
TEST_F(AnimShot, InterpolatedAgreesWithTheSpecAppliedAtTheFrame) {
  for (int f : {6, 12, 18}) {
    Effect truth = effect(f, direct(f));
    double size = 0;
    for (auto& e : truth.effect) size += std::abs(e.x);
    ASSERT_GT(size, 0.0);  // the edit changes the frame: the comparison can fail
    for (std::string mode : {"linear", "smooth"}) {
      Agreement g = compare(effect(f, interp(f, {direct(0), direct(24)}, mode)).effect, truth.effect);
      EXPECT_LE(g.mean_error, 0.03) << "frame " << f << " " << mode;
      EXPECT_LE(g.rel_rmse, 0.15) << "frame " << f << " " << mode;
    }
  }
}

// Temporal stability: on the objects that do not move, the interpolated effect changes from
// frame 12 to 13 as the directly applied one does, within 1% of the effect (no flicker).
TEST_F(AnimShot, StableWhereNothingMoves) {
  SceneAsset asset = SceneAsset::load(scene());
  auto a = asset.world_transforms(12.0 / 24.0), b = asset.world_transforms(13.0 / 24.0);
  Effect i12 = effect(12, interp(12, {direct(0), direct(24)})), i13 = effect(13, interp(13, {direct(0), direct(24)}));
  Effect t12 = effect(12, direct(12)), t13 = effect(13, direct(13));
  double flicker = 0, size = 0, moved = 0;
  std::size_t static_samples = 0;
  for (std::size_t i = 0; i < i12.effect.size() && i < i13.effect.size(); ++i) {
    int node = i12.node[i];
    if (node < 0 || node != i13.node[i] || a[std::size_t(node)] != b[std::size_t(node)]) continue;
    ++static_samples;
    glm::dvec3 interpolated = i13.effect[i] - i12.effect[i], truth = t13.effect[i] - t12.effect[i];
    flicker += glm::length(interpolated - truth);
    moved += glm::length(interpolated);
    size += glm::length(t12.effect[i]);
  }
  ASSERT_GT(static_samples, i12.effect.size() / 2);
  ASSERT_GT(size, 0.0);
  EXPECT_GT(moved, 0.0);  // the character's shadow moves: the effect does change
  EXPECT_LE(flicker / size, 0.01);
}

// Outside the keys' range the nearest key is used (clamped): frame 30 after keys 0 and 24 is
// key 24 reprojected, the same edit as interp-keys given key 24 alone.
TEST_F(AnimShot, OutsideTheRangeTheNearestKey) {
  std::string both = interp(30, {direct(0), direct(24)});
  Container f = Container::open(both, "cedit");
  const auto& keys = f.header()["interpolation"]["keys"];
  ASSERT_EQ(keys.size(), 1u);
  EXPECT_EQ(keys[0]["frame"], 24);
  EXPECT_EQ(keys[0]["weight"], 1.0);
  EditData a = read_edit_file(f);
  std::string alone = path("alone30.cedit");
  auto r = run_tool("interp-keys", {scene(), gather(), transport(30), direct(24), "-o", alone, "-q"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EditData b = read_edit_file(Container::open(alone, "cedit"));
  EXPECT_EQ(a.rows, b.rows);
  ASSERT_EQ(a.d.value.size(), b.d.value.size());
  for (std::size_t e = 0; e < a.d.value.size(); ++e) ASSERT_EQ(a.d.value[e], b.d.value[e]);
  EXPECT_FALSE(a.rows.empty());
}

// Keys of another shot (another gather set), two keys of one frame, a key without its frame:
// exit 3 naming the file, nothing written.
TEST_F(AnimShot, KeysThatDoNotBelongAreRefused) {
  test::TempDir bad;
  auto ok = [](const test::RunResult& r) { ASSERT_EQ(r.exit_code, 0) << r.err; };
  ok(run_tool("precompute-transport", {scene(), "--make-gather", "--gather", "512", "-o", bad / "other.gather", "-q"}));
  ok(run_tool("precompute-transport", {scene(), bad / "other.gather", "--res", kRes, "--frame", "0", "--keep", "64", "-o",
                                       bad / "o.transport", "-q"}));
  ok(run_tool("apply-edit", {scene(), bad / "other.gather", bad / "o.transport", spec(), "-o", bad / "o.edit", "-q"}));
  ok(run_tool("compress-edits", {bad / "o.edit", "-o", bad / "o.cedit", "-q"}));
  auto r = run_tool("interp-keys", {scene(), gather(), transport(12), direct(0), bad / "o.cedit", "-o", bad / "x.cedit"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("o.cedit"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("another gather set"), std::string::npos) << r.err;
  r = run_tool("interp-keys", {scene(), gather(), transport(12), direct(0), direct(0), "-o", bad / "x.cedit"});
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.err.find("frame 0"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(bad / "x.cedit"));
  r = run_tool("interp-keys", {scene(), gather(), transport(12), "-o", bad / "x.cedit"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
}

// Disocclusion is counted per view sample (the section), in the header, and shown by inspect.
TEST_F(AnimShot, DisocclusionCountedAndShown) {
  std::string out = interp(12, {direct(0), direct(24)});
  Container f = Container::open(out, "cedit");
  EditData e = read_edit_file(f);
  ASSERT_EQ(e.disocclusion.size(), e.view_count);
  std::size_t some = 0, none = 0;
  for (auto d : e.disocclusion) {
    if (d == EditData::kNoKey) ++none;
    else if (d > 0) ++some;
  }
  EXPECT_GT(some, 0u);  // the character walks and turns between the keys: parts of it are new
  EXPECT_EQ(f.header()["interpolation"]["disoccluded_in_some_keys"], some);
  EXPECT_EQ(f.header()["interpolation"]["disoccluded_in_all_keys"], none);
  test::TempDir dir;
  auto r = run_tool("inspect", {"--image", "disocclusion", "-o", dir / "d.exr", out});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(std::filesystem::exists(dir / "d.exr"));
  r = run_tool("inspect", {"--image", "disocclusion", "-o", dir / "k.exr", direct(0)});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("interp-keys"), std::string::npos) << r.err;
}
