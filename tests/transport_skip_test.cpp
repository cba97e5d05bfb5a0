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
#include "transport/cluster_visibility.h"
#include "transport/skip.h"
#include "transport/transport.h"
#include "wavelet/haar.h"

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
  // Cluster visibility decided pairs of the computed rows, and saved rays by it.
  EXPECT_GT(stats.clusters.visible, 0u);
  EXPECT_GT(stats.clusters.pairs_decided, stats.clusters.probe_rays);
  // Without it, computed rows are exactly the full transport's.
  SkipOptions rows_only = skip;
  rows_only.cluster_ratio = 0;
  SkipStats rows_only_stats;
  TransportRows traced = compute_transport_skipping(*s.frame, s.views, s.gather, options, rows_only, rows_only_stats);
  EXPECT_EQ(rows_only_stats.clusters.visible + rows_only_stats.clusters.occluded, 0u);
  EXPECT_LT(skipped.stats.rays, traced.stats.rays);
  for (std::size_t r = 0; r < full.rows(); ++r) {
    if (traced.row_source[r] != std::uint8_t(RowSource::kComputed)) continue;
    ASSERT_EQ(traced.row_offset[r + 1] - traced.row_offset[r], full.row_offset[r + 1] - full.row_offset[r]) << r;
    for (auto k = traced.row_offset[r], f = full.row_offset[r]; k < traced.row_offset[r + 1]; ++k, ++f) {
      ASSERT_EQ(traced.index[k], full.index[f]);
      ASSERT_EQ(traced.value[3 * k], full.value[3 * f]);
    }
  }
  auto b = gather_direct_radiance(*s.frame, s.gather, 16, 3);
  auto coefficients = gather_vector_coefficients(b, full.haar_size);
  Compared e = compare(multiply_rows(skipped, coefficients), multiply_rows(full, coefficients));
  EXPECT_LT(std::abs(e.relative_mean), 0.01);
  EXPECT_LT(e.relative_rmse, 0.02);
}

INSTANTIATE_TEST_SUITE_P(BundledScenes, SkippedRows, ::testing::Values("cornell", "room"));

TEST(SkippedRows, PackedStraightFromCulledRowsArePackRowsOfTheFloatRows) {
  // Packing the culled rows as they lie gives the bytes of packing the assembled float rows, for skipped rows, for a
  // shard of them, and for every row computed (E = 0); the rows beside the packed ones keep their offsets, errors,
  // energies, sources and statistics, without coefficients.
  test::Shot s;
  test::load_shot(s, test::scene_file("room"), 1024, 40, 30);
  TransportOptions options;
  options.keep = 64;
  PackOptions pack;
  for (double e : {kDefaultSkipError, 0.0})
    for (std::size_t begin : {std::size_t(0), std::size_t(333)}) {
      SCOPED_TRACE("E " + std::to_string(e) + ", first row " + std::to_string(begin));
      TransportOptions o = options;
      o.row_begin = begin;
      o.row_end = begin ? 901 : o.row_end;
      SkipOptions skip;
      skip.error = e;
      SkipStats float_stats, packed_stats;
      TransportRows rows = compute_transport_skipping(*s.frame, s.views, s.gather, o, skip, float_stats);
      SkippedTransport t = compute_transport_skipping(*s.frame, s.views, s.gather, o, skip, packed_stats, pack);
      ASSERT_TRUE(t.packed.has_value());
      if (e > 0) {
        EXPECT_GT(packed_stats.interpolated, 0u);
      }
      EXPECT_EQ(packed_stats.interpolated, float_stats.interpolated);
      EXPECT_EQ(packed_stats.clusters.pairs_decided, float_stats.clusters.pairs_decided);
      PackedRows reference = pack_rows(rows, pack);
      const PackedRows& p = *t.packed;
      EXPECT_EQ(p.gather_count, reference.gather_count);
      EXPECT_EQ(p.haar_size, reference.haar_size);
      EXPECT_EQ(p.row_begin, reference.row_begin);
      EXPECT_TRUE(p.row_offset == reference.row_offset);
      EXPECT_TRUE(p.words == reference.words);
      EXPECT_TRUE(p.rank == reference.rank);
      EXPECT_TRUE(p.basis == reference.basis);
      EXPECT_TRUE(p.encode_error == reference.encode_error);
      EXPECT_TRUE(p.row_error == reference.row_error);
      EXPECT_TRUE(p.row_energy == reference.row_energy);
      EXPECT_TRUE(p.row_source == reference.row_source);
      EXPECT_EQ(p.word_offset, reference.word_offset);
      EXPECT_EQ(t.rows.row_begin, rows.row_begin);
      EXPECT_EQ(t.rows.row_offset, rows.row_offset);
      EXPECT_EQ(t.rows.row_error, rows.row_error);
      EXPECT_EQ(t.rows.row_energy, rows.row_energy);
      EXPECT_EQ(t.rows.row_source, rows.row_source);
      EXPECT_EQ(t.rows.stats.pairs, rows.stats.pairs);
      EXPECT_EQ(t.rows.stats.rays, rows.stats.rays);
      EXPECT_TRUE(t.rows.index.empty() && t.rows.value.empty());
      // Without packing, the float rows themselves.
      SkipStats plain_stats;
      SkippedTransport plain = compute_transport_skipping(*s.frame, s.views, s.gather, o, skip, plain_stats, std::nullopt);
      EXPECT_FALSE(plain.packed.has_value());
      EXPECT_EQ(plain.rows.index, rows.index);
      EXPECT_EQ(plain.rows.value, rows.value);
    }
}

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
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "2048", "-o", dir / "shot.gather"})), "");
  std::vector<std::string> common = {scene, dir / "shot.gather", "--res", "40x30", "--keep", "64", "--quiet"};
  auto with = [&](std::vector<std::string> extra) {
    auto args = common;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "one.transport", "--threads", "1"}))), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "two.transport", "--threads", "2"}))), "");
  EXPECT_EQ(test::read_text(dir / "one.transport"), test::read_text(dir / "two.transport"));
  // Clusters were decided (else the comparisons below say nothing about them); merging sums the shards' counts.
  nlohmann::json one = Container::open(dir / "one.transport", "transport").header();
  EXPECT_GT(one["cluster_decisions_visible"].get<std::uint64_t>(), 0u);
  EXPECT_GT(one["cluster_decisions_hidden"].get<std::uint64_t>(), 0u);
  EXPECT_GT(one["cluster_pairs_decided"].get<std::uint64_t>(), one["cluster_probe_rays"].get<std::uint64_t>());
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
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "2048", "-o", dir / "shot.gather"})), "");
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
      EXPECT_GT(file.header["cluster_pairs_decided"].get<std::uint64_t>(), 0u);  // rows and clusters were skipped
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

// ------------------------------------------------------------------ cluster visibility

TEST(ClusterVisibility, SpheresBoundTheirSamplesAndNodesAreTheHaarSupports) {
  test::Shot s;
  test::load_shot(s, test::scene_file("cornell"), 1000, 8, 6);  // m not a power of two: padded supports
  GatherClusters tree(s.gather);
  ASSERT_EQ(tree.haar_size, 1024u);
  std::size_t first, last;
  tree.range(1, first, last);
  EXPECT_EQ(first, 0u);
  EXPECT_EQ(last, 1000u);
  for (std::size_t node = 1; node < tree.haar_size; ++node) {
    tree.range(node, first, last);
    if (last <= first) continue;
    float slack = 1e-5f * (1.0f + glm::length(tree.center[node]));
    for (std::size_t j = first; j < last; ++j)
      ASSERT_LE(glm::length(s.gather.position[j] - tree.center[node]), tree.radius[node] + slack) << node << " " << j;
    std::size_t f0, l0, f1, l1;
    tree.range(2 * node, f0, l0);
    tree.range(2 * node + 1, f1, l1);
    // The children tile the parent (the right one may be empty, past m).
    EXPECT_EQ(f0, first);
    if (l1 > f1) {
      EXPECT_EQ(l0, f1);
      EXPECT_EQ(l1, last);
    } else {
      EXPECT_EQ(l0, last);
    }
  }
}

namespace {

struct ClusteredRows {
  std::vector<CulledRow> rows;
  std::vector<ClusterCounts> counts;
  TransportStats stats;
};

ClusteredRows clustered_rows(const test::Shot& s, const ClusterVisibility* cv) {
  std::vector<std::size_t> samples(s.views.samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) samples[i] = i;
  ClusteredRows out;
  out.rows.resize(samples.size());
  if (cv) out.counts.resize(samples.size());
  CullOptions cull;
  cull.keep = 128;
  compute_culled_rows(*s.frame, s.views, s.gather, samples, cull, out.rows, out.stats, cv, out.counts);
  return out;
}

void expect_same_rows(const std::vector<CulledRow>& a, const std::vector<CulledRow>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t r = 0; r < a.size(); ++r) {
    ASSERT_EQ(a[r].index, b[r].index) << r;
    ASSERT_EQ(a[r].value, b[r].value) << r;
  }
}

ClusterCounts total(const std::vector<ClusterCounts>& counts) {
  ClusterCounts t;
  for (const auto& c : counts) t += c;
  return t;
}

}  // namespace

TEST(ClusterVisibility, NoFarClusterTracesEveryPairAsWithout) {
  test::Shot s;
  test::load_shot(s, test::scene_file("cornell"), 1024, 16, 12);
  GatherClusters tree(s.gather);
  ClusterVisibility cv;
  cv.clusters = &tree;
  cv.size_ratio = 1e-9;
  ClusteredRows exact = clustered_rows(s, nullptr), none = clustered_rows(s, &cv);
  expect_same_rows(exact.rows, none.rows);
  EXPECT_EQ(none.stats.rays, exact.stats.rays);
  EXPECT_EQ(total(none.counts).visible + total(none.counts).occluded, 0u);
}

TEST(ClusterVisibility, InsideAConvexEnclosureEveryDecisionIsVisibleAndTheRowsAreExact) {
  // Every pair of points on the inside of a convex surface sees the other: a wrong "hidden" decision would zero
  // pairs, a right "visible" one gives exactly the traced value.
  test::Shot s;
  test::load_shot(s, test::test_scene_file("furnace"), 2048, 16, 16);
  GatherClusters tree(s.gather);
  ClusterVisibility cv;
  cv.clusters = &tree;
  cv.size_ratio = 0.5;
  cv.min_samples = 16;
  ClusteredRows exact = clustered_rows(s, nullptr), decided = clustered_rows(s, &cv);
  ASSERT_EQ(exact.stats.visible, exact.stats.rays);  // the premise: no traced pair is occluded
  expect_same_rows(exact.rows, decided.rows);
  ClusterCounts t = total(decided.counts);
  EXPECT_GT(t.visible, 0u);
  EXPECT_EQ(t.occluded, 0u);
  EXPECT_GT(t.pairs_decided, 0u);
  // Decisions replaced rays: fewer were traced, probes included.
  EXPECT_LT(decided.stats.rays + t.pairs_decided / 2, exact.stats.rays);
  EXPECT_LE(t.probe_rays, decided.stats.rays);
}

TEST(ClusterVisibility, RowsAreTheSameWhateverSamplesAreTracedBesideThem) {
  // Decisions are per receiver: the rows of every other sample, traced alone, are the rows traced among all.
  test::Shot s;
  test::load_shot(s, test::scene_file("room"), 1024, 16, 12);
  GatherClusters tree(s.gather);
  ClusterVisibility cv;
  cv.clusters = &tree;
  cv.size_ratio = 0.5;
  cv.min_samples = 8;
  ClusteredRows all = clustered_rows(s, &cv);
  ClusterCounts t = total(all.counts);
  EXPECT_GT(t.visible, 0u);
  EXPECT_GT(t.occluded, 0u);  // room has walls between clusters and receivers
  std::vector<std::size_t> odd;
  for (std::size_t i = 1; i < s.views.samples.size(); i += 2) odd.push_back(i);
  std::vector<CulledRow> rows(odd.size());
  std::vector<ClusterCounts> counts(odd.size());
  TransportStats stats;
  CullOptions cull;
  cull.keep = 128;
  compute_culled_rows(*s.frame, s.views, s.gather, odd, cull, rows, stats, &cv, counts);
  for (std::size_t k = 0; k < odd.size(); ++k) {
    ASSERT_EQ(rows[k].index, all.rows[odd[k]].index) << odd[k];
    ASSERT_EQ(rows[k].value, all.rows[odd[k]].value) << odd[k];
    EXPECT_EQ(counts[k].pairs_decided, all.counts[odd[k]].pairs_decided);
  }
}
