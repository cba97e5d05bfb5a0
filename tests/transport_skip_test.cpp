// Skipped transport rows (transport/skip.h): --skip-error 0 is the transport without skipping, byte for byte; skipped
// rows keep the relit one-bounce indirect within the bounds against computing every row; threads and shards
// give the same bytes; an edit applied on a skipped transport relights as on the full one within the reported error.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "image/image_compare.h"
#include "io/container.h"
#include "sampling/gather.h"
#include "shot_fixture.h"
#include "tool_runner.h"
#include "transport/skip.h"
#include "transport/transport.h"

using namespace icheat;
namespace fs = std::filesystem;

namespace {

std::string ok(const test::RunResult& r) { return r.exit_code == 0 ? std::string() : r.err; }

struct Compared {
  double relative_mean = 0, relative_rmse = 0;
};

// The image measures of bench/image_error.cpp over the view samples' one-bounce indirect Σ_j T(i,j)∘B(g_j).
Compared compare(const std::vector<glm::vec3>& a, const std::vector<glm::vec3>& b) {
  RgbImage ia{int(a.size()), 1, a}, ib{int(b.size()), 1, b};
  ImageError e = compare_images(ia, ib, "one-bounce indirect");
  return {e.relative_mean_difference, e.relative_rmse};
}

}  // namespace

class SkippedRows : public ::testing::TestWithParam<std::string> {};

TEST_P(SkippedRows, RelitIndirectMeetsTheBoundsAgainstEveryRowComputed) {
  test::Shot s;
  test::load_shot(s, test::scene_file(GetParam()), 2048, 96, 72);
  TransportOptions options;
  options.keep = 256;
  TransportRows full = compute_transport(*s.frame, s.views, s.gather, options);
  SkipOptions skip;
  skip.error = kDefaultSkipError;
  SkipStats stats;
  TransportRows skipped = compute_transport_skipping(*s.frame, s.views, s.gather, options, skip, stats);
  ASSERT_EQ(skipped.rows(), full.rows());
  ASSERT_EQ(skipped.row_source.size(), full.rows());
  std::size_t interpolated = 0;
  for (auto r : skipped.row_source) interpolated += r == std::uint8_t(RowSource::kInterpolated);
  EXPECT_EQ(interpolated, stats.interpolated);
  EXPECT_EQ(stats.computed + stats.interpolated, full.rows());  // one shard: every row is one or the other
  // The scenes are mostly smooth walls: at least a third of the rows are skipped, or the test measures nothing.
  EXPECT_GT(double(interpolated), full.rows() / 3.0);
  // Computed rows are exactly the full transport's.
  for (std::size_t r = 0; r < full.rows(); ++r) {
    if (skipped.row_source[r] != std::uint8_t(RowSource::kComputed)) continue;
    ASSERT_EQ(skipped.row_offset[r + 1] - skipped.row_offset[r], full.row_offset[r + 1] - full.row_offset[r]) << r;
    for (auto k = skipped.row_offset[r], f = full.row_offset[r]; k < skipped.row_offset[r + 1]; ++k, ++f) {
      ASSERT_EQ(skipped.index[k], full.index[f]);
      ASSERT_EQ(skipped.value[3 * k], full.value[3 * f]);
    }
  }
  auto b = gather_direct_radiance(*s.frame, s.gather, 16, 3);
  auto coefficients = gather_vector_coefficients(b, full.haar_size);
  Compared e = compare(multiply_rows(skipped, coefficients), multiply_rows(full, coefficients));
  EXPECT_LT(std::abs(e.relative_mean), 0.01);
  EXPECT_LT(e.relative_rmse, 0.02);
}

INSTANTIATE_TEST_SUITE_P(BundledScenes, SkippedRows, ::testing::Values("cornell", "room"));

TEST(SkippedRowsTool, SkipErrorZeroIsTheTransportWithoutSkipping) {
  // The row sections of --skip-error 0 are compute_transport's, and the file carries nothing of skipping: no
  // row_source section, no skip fields, no --skip-error in its command line (so it is the file of a run before the
  // option existed, byte for byte).
  test::TempDir dir;
  std::string scene = test::scene_file("cornell");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "512", "-o", dir / "shot.gather"})), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", "24x18", "--keep", "64",
                                                        "--skip-error", "0", "-o", dir / "zero.transport", "--quiet"})), "");
  Container zero = Container::open(dir / "zero.transport", "transport");
  EXPECT_EQ(zero.find("row_source"), nullptr);
  EXPECT_FALSE(zero.header().contains("skip_error"));
  EXPECT_FALSE(zero.header().contains("rows_interpolated"));
  EXPECT_EQ(zero.header()["command_line"].get<std::string>().find("--skip-error"), std::string::npos);

  SceneAsset asset = SceneAsset::load(scene);
  SceneFrame frame(asset, 0.0);
  Container gather_file = Container::open(dir / "shot.gather", "gather");
  GatherSet gather = read_gather_set(gather_file);
  evaluate_gather_set(gather, frame);
  ViewSet views = trace_view_samples(frame, *asset.camera("", 0.0), 24, 18);
  TransportOptions options;
  options.keep = 64;
  TransportRows rows = compute_transport(frame, views, gather, options);
  test::TempDir mine;
  write_transport_file(mine / "rows.transport", views, rows, zero.header());
  Container reference = Container::open(mine / "rows.transport", "transport");
  ASSERT_EQ(reference.sections().size(), zero.sections().size());
  for (const auto& section : reference.sections()) {
    const SectionInfo* other = zero.find(section.name);
    ASSERT_NE(other, nullptr) << section.name;
    auto a = reference.bytes(section), z = zero.bytes(*other);
    EXPECT_TRUE(a.size() == z.size() && std::equal(a.begin(), a.end(), z.begin())) << section.name;
  }
  // The default skips rows and says so.
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", "48x36", "--keep", "64",
                                                        "-o", dir / "skip.transport", "--quiet"})), "");
  Container skipped = Container::open(dir / "skip.transport", "transport");
  EXPECT_NE(skipped.find("row_source"), nullptr);
  EXPECT_EQ(skipped.header()["skip_error"].get<double>(), kDefaultSkipError);
  EXPECT_GT(skipped.header()["rows_interpolated"].get<std::size_t>(), 0u);
}

TEST(SkippedRowsTool, ThreadsAndShardsGiveTheSameBytes) {
  test::TempDir dir;
  std::string scene = test::scene_file("room");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "512", "-o", dir / "shot.gather"})), "");
  std::vector<std::string> common = {scene, dir / "shot.gather", "--res", "40x30", "--keep", "64", "--quiet"};
  auto with = [&](std::vector<std::string> extra) {
    auto args = common;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "one.transport", "--threads", "1"}))), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "two.transport", "--threads", "2"}))), "");
  EXPECT_EQ(test::read_text(dir / "one.transport"), test::read_text(dir / "two.transport"));
  // Shard boundaries inside a lattice cell: each shard computes the neighbours it needs beyond its rows.
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "a.transport", "--rows", "0:333"}))), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "b.transport", "--rows", "333:701"}))), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "c.transport", "--rows", "701:100000"}))), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--merge", dir / "c.transport", dir / "a.transport",
                                                        dir / "b.transport", "-o", dir / "merged.transport"})), "");
  EXPECT_EQ(test::read_text(dir / "merged.transport"), test::read_text(dir / "one.transport"));
  // A skipped shard and an unskipped one are different runs.
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "z.transport", "--rows", "333:100000", "--skip-error", "0"}))), "");
  auto mixed = test::run_tool("precompute-transport", {"--merge", dir / "a.transport", dir / "z.transport", "-o", dir / "mixed.transport"});
  EXPECT_EQ(mixed.exit_code, 3) << mixed.err;
  EXPECT_FALSE(fs::exists(dir / "mixed.transport"));
}

TEST(SkippedRowsTool, AnEditOnSkippedRowsRelightsAsOnEveryRowWithinTheReportedError) {
  test::TempDir dir;
  std::string scene = test::scene_file("cornell");
  std::string spec = std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/edits/fig2c_falloff.json";
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "512", "-o", dir / "shot.gather"})), "");
  double reported = 0;
  std::vector<RgbImage> edited, unedited;
  for (std::string e : {"0", "default"}) {
    std::string t = dir / (e + ".transport"), edit = dir / (e + ".edit"), cedit = dir / (e + ".cedit"), img = dir / (e + ".exr");
    std::vector<std::string> args = {scene, dir / "shot.gather", "--res", "48x36", "--keep", "128", "-o", t, "--quiet"};
    if (e == "0") args.insert(args.end(), {"--skip-error", "0"});
    ASSERT_EQ(ok(test::run_tool("precompute-transport", args)), "");
    ASSERT_EQ(ok(test::run_tool("apply-edit", {scene, dir / "shot.gather", t, spec, "-o", edit, "--quiet"})), "");
    ASSERT_EQ(ok(test::run_tool("compress-edits", {edit, "-o", cedit, "--quiet"})), "");
    ASSERT_EQ(ok(test::run_tool("relight", {scene, dir / "shot.gather", t, "--edit", cedit, "-o", img, "--quiet"})), "");
    edited.push_back(read_exr_rgb(img, "edited_indirect"));
    unedited.push_back(read_exr_rgb(img, "indirect"));
    if (e != "0") {
      // The error the file reports for its rows: the RMS of row_error over rows and channels.
      TransportFile file = read_transport_file(Container::open(t, "transport"));
      ASSERT_FALSE(file.rows.row_source.empty());
      double sum = 0;
      for (float x : file.rows.row_error) sum += double(x) * x;
      reported = std::sqrt(sum / double(file.rows.row_error.size()));
    }
  }
  ImageError base = compare_images(unedited[1], unedited[0], "indirect");
  ImageError edit = compare_images(edited[1], edited[0], "edited_indirect");
  // The edit changes the image (else the comparison says nothing about it).
  ImageError effect = compare_images(edited[0], unedited[0], "edit effect");
  EXPECT_GT(effect.relative_rmse, 0.01);
  EXPECT_LT(base.relative_rmse, reported);
  EXPECT_LT(edit.relative_rmse, reported);
  EXPECT_LT(std::abs(edit.relative_mean_difference), reported);
}
