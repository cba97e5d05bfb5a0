// Transport rows: accuracy against the path tracer's one-bounce indirect, scale
// invariance, finiteness on every bundled scene, and exact sharding.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <filesystem>
#include <numbers>

#include "core/error.h"
#include "core/rng.h"
#include "io/container.h"
#include "shading/lighting.h"
#include "render/render.h"
#include "sampling/gather.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"
#include "shot_fixture.h"
#include "tool_runner.h"
#include "transport/transport.h"
#include "wavelet/haar.h"

using namespace icheat;
namespace fs = std::filesystem;

namespace {

using test::scene_file;

// Uniformly scales a whole scene about the origin (roots' translation and scale).
void scale_scene(SceneAsset& a, float s) {
  for (int r : a.roots) {
    Node& n = a.nodes[r];
    if (n.has_matrix) {
      n.matrix = glm::mat4(glm::mat3(s)) * n.matrix;
    } else {
      n.translation *= s;
      n.scale *= s;
    }
  }
}

using Pipeline = test::Shot;

Pipeline build(const std::string& file, std::size_t m, int w, int h, float scale = 1.0f) {
  Pipeline p;
  test::load_shot(p, file, m, w, h, 7, [&](SceneAsset& a) {
    if (scale != 1.0f) scale_scene(a, scale);
  });
  return p;
}

}  // namespace

class OneBounce : public ::testing::TestWithParam<std::string> {};

TEST_P(OneBounce, TransportTimesGatherRadianceMatchesPathTracer) {
  // Σ_j T(i,j)·B(g_j) with B the direct-lit reflected radiance against the path
  // tracer's indirect layer at --max-bounces 1 (the same light paths: light → g → v).
  const int w = 40, h = 30;
  const std::string name = GetParam();
  Pipeline p = build(scene_file(name), 16384, w, h);
  TransportOptions o;
  o.keep = 0;  // no culling
  TransportRows rows = compute_transport(*p.frame, p.views, p.gather, o);
  auto b = gather_direct_radiance(*p.frame, p.gather, 64, 3);
  auto coefficients = gather_vector_coefficients(b, rows.haar_size);
  auto indirect = multiply_rows(rows, coefficients);
  RenderOptions ro;
  ro.spp = 512;
  ro.max_bounces = 1;
  RenderResult ref = render(*p.frame, *p.asset.camera("", 0.0), w, h, ro);
  double sum_t = 0, sum_ref = 0;
  for (std::size_t i = 0; i < p.views.samples.size(); ++i) {
    std::uint32_t pix = p.views.samples[i].pixel;
    sum_t += indirect[i].x + indirect[i].y + indirect[i].z;
    sum_ref += ref.indirect[pix].x + ref.indirect[pix].y + ref.indirect[pix].z;
  }
  double relative = (sum_t - sum_ref) / sum_ref;
  EXPECT_LT(std::abs(relative), 0.02) << name << ": image mean, transport against the path tracer";
  // Without culling nothing is dropped.
  for (float e : rows.row_error) EXPECT_LE(e, 1e-6f);
}

INSTANTIATE_TEST_SUITE_P(Scenes, OneBounce, ::testing::Values("cornell", "room"));

TEST(Transport, CompressedRowsMatchDenseRowsWithinReportedError) {
  // m = 1024: the reported error is the reconstruction error (Parseval). m = 1000 is
  // padded to 1024 columns; the culled row's error then partly falls on the padding,
  // which is discarded, so the sample-domain error is at most the reported one.
  for (std::size_t m : {1024u, 1000u}) {
    Pipeline p = build(scene_file("cornell"), m, 16, 12);
    TransportOptions o;
    o.keep = 50;
    TransportRows rows = compute_transport(*p.frame, p.views, p.gather, o);
    ASSERT_EQ(rows.haar_size, 1024u);
    int checked = 0;
    for (std::size_t r = 0; r < rows.rows(); r += 17) {
      auto dense = transport_row_dense(*p.frame, p.views.samples[r], p.gather);
      CulledRow row;
      auto first = std::ptrdiff_t(rows.row_offset[r]), last = std::ptrdiff_t(rows.row_offset[r + 1]);
      row.index.assign(rows.index.begin() + first, rows.index.begin() + last);
      row.value.assign(rows.value.begin() + 3 * first, rows.value.begin() + 3 * last);
      for (int c = 0; c < 3; ++c) {
        std::vector<double> back(p.gather.size());
        reconstruct(row, 3, c, p.gather.size(), back);
        double err = 0, norm = 0;
        for (std::size_t j = 0; j < dense.size(); ++j) {
          err += (back[j] - dense[j][c]) * (back[j] - dense[j][c]);
          norm += dense[j][c] * dense[j][c];
        }
        if (norm == 0) continue;
        double actual = std::sqrt(err / norm), reported = rows.row_error[3 * r + c];
        // Values are stored as float: allow float rounding on top.
        if (m == 1024) EXPECT_NEAR(actual, reported, 1e-5 + 1e-5 * reported) << "row " << r << " channel " << c;
        else EXPECT_LE(actual, reported + 1e-5) << "row " << r << " channel " << c;
        ++checked;
      }
    }
    EXPECT_GT(checked, 10);
  }
}

TEST(Transport, IsScaleInvariant) {
  TransportOptions o;
  o.keep = 0;
  Pipeline unit = build(scene_file("cornell"), 2048, 12, 9);
  auto base = compute_transport(*unit.frame, unit.views, unit.gather, o);
  for (float s : {1e-3f, 1e3f}) {
    Pipeline scaled = build(scene_file("cornell"), 2048, 12, 9, s);
    auto rows = compute_transport(*scaled.frame, scaled.views, scaled.gather, o);
    ASSERT_EQ(rows.rows(), base.rows()) << s;
    // Compare each row's energy (visibility decisions at exact grazing may flip one
    // pair, so compare the aggregate per row, which is what the image sees).
    double worst = 0;
    for (std::size_t k = 0; k < base.row_energy.size(); ++k) {
      double a = std::sqrt(double(base.row_energy[k])), b = std::sqrt(double(rows.row_energy[k]));
      if (a > 0) worst = std::max(worst, std::abs(a - b) / a);
    }
    EXPECT_LT(worst, 2e-3) << "scale " << s;
  }
}

TEST(Transport, FiniteOnEveryBundledSceneIncludingDegenerateConfigurations) {
  for (const char* name : {"cornell", "room", "stairs", "anim"}) {
    Pipeline p = build(scene_file(name), 512, 16, 12);
    TransportOptions o;
    o.keep = 32;
    auto rows = compute_transport(*p.frame, p.views, p.gather, o);
    for (float v : rows.value) ASSERT_TRUE(std::isfinite(v)) << name;
    for (float e : rows.row_error) ASSERT_TRUE(std::isfinite(e) && e >= 0 && e <= 1.0001f) << name;
  }
  // A gather sample exactly at a view sample and one touching it: finite, zero for the
  // coincident pair (no direction), bounded by r_min for the touching one.
  Pipeline p = build(scene_file("cornell"), 64, 8, 6);
  const ViewSample& v = p.views.samples[p.views.samples.size() / 2];
  p.gather.position[0] = v.surface.position;
  p.gather.position[1] = v.surface.position + v.surface.shading_normal * 1e-7f;
  p.gather.normal[1] = -v.surface.shading_normal;
  auto row = transport_row_dense(*p.frame, v, p.gather);
  for (auto& t : row) ASSERT_TRUE(std::isfinite(t.x) && std::isfinite(t.y) && std::isfinite(t.z));
  EXPECT_EQ(row[0], glm::dvec3(0.0));
  // T ≤ f·ΔA/r_min² for the touching pair: the clamp bounds the singularity.
  double bound = 1.0 / 3.14159 * p.gather.area[1] / (p.gather.r_min * p.gather.r_min);
  EXPECT_LE(row[1].x, bound * 1.01);
}

// The vectorised kernel restates Bsdf::eval and the geometric term of DESIGN §3 lane by lane; this keeps the two
// in agreement on every view sample of the glossy stairs and of cornell against a spread of gather samples
// (diffuse, dielectric-layered and metal receivers, grazing and near pairs).
TEST(Transport, LaneKernelEqualsBsdfEvalTimesGeometry) {
  int compared = 0;
  for (const char* name : {"stairs", "cornell"}) {
    Pipeline p = build(scene_file(name), 256, 16, 12);
    double r_min2 = p.gather.r_min * p.gather.r_min;
    for (const ViewSample& v : p.views.samples) {
      ShadingPoint sp = make_shading_point(*p.frame, v.surface, v.wo);
      for (std::size_t j = 0; j < p.gather.size(); ++j) {
        glm::dvec3 t;
        float r;
        glm::vec3 wi;
        bool contributes = unoccluded_pair_transport(sp, p.gather, j, t, r, wi);
        glm::vec3 d = p.gather.position[j] - sp.surface.position;
        double dist = glm::length(glm::dvec3(d));
        glm::vec3 w = d / float(dist);
        double cos_i = glm::dot(sp.n, w), cos_g = glm::dot(sp.ng, w), cos_j = -glm::dot(p.gather.normal[j], w);
        glm::dvec3 expected(0.0);
        if (dist > 0 && cos_i > 0 && cos_g > 0 && cos_j > 0 && glm::dot(sp.n, sp.wo) > 0)
          expected = glm::dvec3(sp.bsdf.eval(sp.n, sp.wo, w)) * cos_i * cos_j * double(p.gather.area[j]) /
                     std::max(dist * dist, r_min2);
        if (!contributes) {
          EXPECT_LE(glm::length(expected), 1e-6 * glm::length(expected) + 1e-12) << name << " pair " << j;
          continue;
        }
        ++compared;
        EXPECT_NEAR(r, dist, 1e-5 * dist);
        for (int c = 0; c < 3; ++c)
          ASSERT_NEAR(t[c], expected[c], 1e-4 * std::abs(expected[c]) + 1e-9 * glm::length(expected))
              << name << " view pixel " << v.pixel << " gather " << j << " channel " << c;
      }
    }
  }
  EXPECT_GT(compared, 10000);
}

TEST(TransportTool, ShardsMergeToTheSingleRunByteForByteAndThreadsDoNotMatter) {
  test::TempDir dir;
  std::string scene = scene_file("cornell");
  auto ok = [](const test::RunResult& r) { return r.exit_code == 0 ? std::string() : r.err; };
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "1024", "-o", dir / "shot.gather"})), "");
  std::vector<std::string> common = {scene, dir / "shot.gather", "--res", "24x18", "--keep", "64", "--quiet"};
  auto with = [&](std::vector<std::string> extra) {
    auto args = common;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "one.transport", "--threads", "1"}))), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "two.transport", "--threads", "2"}))), "");
  EXPECT_EQ(test::read_text(dir / "one.transport"), test::read_text(dir / "two.transport"));
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "a.transport", "--rows", "0:150"}))), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", with({"-o", dir / "b.transport", "--rows", "150:100000"}))), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--merge", dir / "b.transport", dir / "a.transport", "-o", dir / "merged.transport"})), "");
  EXPECT_EQ(test::read_text(dir / "merged.transport"), test::read_text(dir / "one.transport"));
  // A gap is refused with exit 3 and nothing is written.
  auto gap = test::run_tool("precompute-transport", {"--merge", dir / "b.transport", "-o", dir / "gap.transport"});
  EXPECT_EQ(gap.exit_code, 3);
  EXPECT_NE(gap.err.find("gap"), std::string::npos) << gap.err;
  EXPECT_FALSE(fs::exists(dir / "gap.transport"));
  // A gather set of another scene is refused.
  auto other = test::run_tool("precompute-transport", {scene_file("stairs"), dir / "shot.gather", "-o", dir / "x.transport"});
  EXPECT_EQ(other.exit_code, 3);
  EXPECT_NE(other.err.find("another scene"), std::string::npos) << other.err;
}

TEST(TransportFile, ViewsOnlyReadsTheViewSamplesOfTheWholeReadAndNoRows) {
  test::TempDir dir;
  std::string scene = scene_file("cornell");
  auto ok = [](const test::RunResult& r) { return r.exit_code == 0 ? std::string() : r.err; };
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "256", "-o", dir / "shot.gather"})), "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", "16x12", "--keep", "32", "-o",
                                                         dir / "f.transport", "--quiet"})),
            "");
  Container file = Container::open(dir / "f.transport", "transport");
  TransportFile all = read_transport_file(file), views = read_transport_file(file, TransportRead::ViewsOnly);
  ASSERT_GT(all.views.samples.size(), 0u);
  ASSERT_GT(all.rows.index.size(), 0u);
  EXPECT_TRUE(views.rows.index.empty());
  EXPECT_EQ(views.rows.rows(), 0u);
  EXPECT_EQ(views.views.width, all.views.width);
  EXPECT_EQ(views.views.pixel_sample, all.views.pixel_sample);
  ASSERT_EQ(views.views.samples.size(), all.views.samples.size());
  for (std::size_t i = 0; i < all.views.samples.size(); ++i) {
    EXPECT_EQ(views.views.samples[i].pixel, all.views.samples[i].pixel);
    EXPECT_EQ(views.views.samples[i].surface.triangle, all.views.samples[i].surface.triangle);
    EXPECT_EQ(views.views.samples[i].surface.position, all.views.samples[i].surface.position);
    EXPECT_EQ(views.views.samples[i].wo, all.views.samples[i].wo);
  }
}

// The two faces of a thin slab (a table top: the unit square at y = 0.01 facing up, at
// y = 0 facing down). The faces see entirely different light, so a cluster holding both
// smears one face's transport over the other when culled. With the orientation weight
// the cluster tree splits them apart first (the reason it exists, see
// kDefaultClusterNormalWeight); a purely spatial tree splits the 0.01 thickness only in
// clusters narrower than that. Counts, over clusters of `size` consecutive samples
// (subtrees of the balanced tree), the samples whose face is the minority of their cluster.
TEST(GatherClusterTree, SeparatesSurfacesOfDifferentOrientation) {
  auto mixed_clusters = [](double weight, std::size_t size) {
    GatherSet s;
    Rng rng(7, 0);
    for (std::size_t k = 0; k < 8192; ++k) {
      bool top = k % 2 == 0;
      s.position.push_back(glm::vec3(rng.next_float(), top ? 0.01f : 0.0f, rng.next_float()));
      s.normal.push_back(glm::vec3(0, top ? 1 : -1, 0));
    }
    std::size_t m = s.position.size();
    s.triangle.assign(m, 0);
    s.bary.assign(m, glm::vec2(0.0f));
    s.area.assign(m, 1.0f / float(m));
    s.albedo.assign(m, glm::vec3(0.5f));
    s.emission.assign(m, glm::vec3(0.0f));
    s.node.assign(m, 0);
    s.material.assign(m, 0);
    s.reflectance.assign(m, AlbedoTable{});
    s.area_at_creation.assign(m, 1.0f / float(m));
    s.triangle_area.assign(m, 1.0f);
    s.side.assign(m, 1);
    s.cluster_normal_weight = weight;
    order_by_cluster_tree(s);
    int minority = 0;
    for (std::size_t c = 0; c + size <= m; c += size) {
      int floors = 0;
      for (std::size_t k = c; k < c + size; ++k) floors += s.normal[k].y > 0.0f;
      minority += std::min(floors, int(size) - floors);
    }
    return double(minority) / double(m);  // 0 = every cluster holds one face
  };
  // From clusters of 1024 down (the normal split comes once the boxes are narrower than its
  // 2·0.25·√2 extent) one face per cluster, but for the remainders of unequal counts.
  for (std::size_t size : {16, 256, 1024}) {
    EXPECT_LT(mixed_clusters(kDefaultClusterNormalWeight, size), 0.02) << "clusters of " << size;
    EXPECT_GT(mixed_clusters(0.0, size), 0.2) << "clusters of " << size;  // 0.5 is a random mix
  }
}

// A non-power-of-two m: the basis pads the index to M = haar_size(m) and splits it at M/2, M/4, ...; the tree
// splits at the same points, so every Haar support holds the samples of one cluster. A cluster is one side of an
// axis-aligned cut of its parent in (position, normal): for each support whose halves both hold samples, some
// coordinate separates the halves. The count-median split (500 | 500 at the root for m = 1000) fails this from the
// first level. m = 1024 (balanced median splits), 1000, and 513 (the root splits 512 | 1).
TEST(GatherClusterTree, EveryHaarSupportOfThePaddedBasisIsOneCluster) {
  SceneAsset asset = SceneAsset::load(scene_file("cornell"));
  SceneFrame frame(asset, 0.0);
  for (std::size_t m : {1000u, 1024u, 513u}) {
    GatherSet g = make_gather_set(frame, m, 7);
    const std::size_t M = haar_size(m);
    auto coordinate = [&](std::size_t j, int c) { return c < 3 ? g.position[j][c] : g.normal[j][c - 3]; };
    std::size_t splits = 0;
    for (std::size_t size = M; size >= 2; size /= 2)
      for (std::size_t lo = 0; lo + size / 2 < m; lo += size) {
        std::size_t mid = lo + size / 2, hi = std::min(lo + size, m);
        bool separated = false;
        for (int c = 0; c < 6 && !separated; ++c) {
          float left = -INFINITY, right = INFINITY;
          for (std::size_t j = lo; j < mid; ++j) left = std::max(left, coordinate(j, c));
          for (std::size_t j = mid; j < hi; ++j) right = std::min(right, coordinate(j, c));
          separated = left <= right;
        }
        ASSERT_TRUE(separated) << "m = " << m << ": the halves of support [" << lo << ", " << lo + size
                               << ") are not two clusters";
        ++splits;
      }
    EXPECT_EQ(splits, m - 1) << "a binary tree over m leaves";
  }
}

// Correctly wound scenes reflect on their fronts everywhere: walls lit on both sides (room's back wall and ceiling
// get the sun outside and the fill light inside) and objects no light reaches directly (cornell's ceiling above its
// lamp) keep their winding.
TEST(GatherSides, BundledScenesKeepEveryFront) {
  for (const char* name : {"cornell", "room", "stairs", "anim"}) {
    SceneAsset asset = SceneAsset::load(scene_file(name));
    SceneFrame frame(asset, 0.0);
    GatherSet g = make_gather_set(frame, 4096, 7);
    std::size_t back = 0;
    for (auto side : g.side) back += side != 1;
    EXPECT_EQ(back, 0u) << name;
  }
}

// The reflecting side is part of the gather file; files from before it was recorded read as fronts, and a value
// other than ±1 is refused naming the file.
TEST(GatherSides, AreStoredAndChecked) {
  SceneAsset asset = SceneAsset::load(scene_file("cornell"));
  SceneFrame frame(asset, 0.0);
  GatherSet g = make_gather_set(frame, 64, 7);
  for (std::size_t j = 0; j < g.size(); j += 3) g.side[j] = -1;
  ContainerWriter w("gather", nlohmann::json::object());
  add_gather_sections(w, g);
  Container file = Container::from_bytes(w.serialize(), "mem.gather", "gather");
  GatherSet back = read_gather_set(file);
  EXPECT_EQ(back.side, g.side);
  // The same file without its 'side' section, or with a value that is not a side.
  auto rewritten = [&](const std::vector<std::int8_t>* side) {
    ContainerWriter copy("gather", file.header());
    for (const SectionInfo& info : file.sections())
      if (info.name != "side") copy.add_bytes(info.name, info.dtype, info.shape, file.bytes(info));
    if (side) copy.add("side", *side);
    return Container::from_bytes(copy.serialize(), "old.gather", "gather");
  };
  GatherSet old = read_gather_set(rewritten(nullptr));
  EXPECT_EQ(old.side, std::vector<std::int8_t>(g.size(), 1));
  std::vector<std::int8_t> bad = g.side;
  bad[5] = 0;
  try {
    read_gather_set(rewritten(&bad));
    ADD_FAILURE() << "side 0 was accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.describe(), "old.gather: gather sample 5 has side 0 (1 = front, -1 = back)");
  }
  // Re-evaluated at a frame, a sample's normal points out of its side.
  GatherSet evaluated = back;
  evaluate_gather_set(evaluated, frame);
  for (std::size_t j = 0; j < g.size(); ++j) {
    SurfacePoint sp = frame.surface(g.triangle[j], g.bary[j].x, g.bary[j].y);
    EXPECT_GT(float(g.side[j]) * glm::dot(evaluated.normal[j], sp.geometric_normal), 0.0f) << j;
  }
}

// The gather-to-gather transfer is T's kernel with gather receivers: every entry against the formula
//   F_c(j,l) = a_j,c(cosθ_j)/π · cosθ_j · cosθ_l · V(j,l) · ΔA_l / max(r², r_min²)
// evaluated independently in double, with V from SceneFrame::visible, for 16 receivers of the cornell set
// (a tile that is not the first, and the last, partial one).
TEST(Transport, GatherTransferRowsEqualTheFormula) {
  SceneAsset asset = SceneAsset::load(scene_file("cornell"));
  SceneFrame frame(asset, 0.0);
  GatherSet g = make_gather_set(frame, 1000, 7);
  const std::size_t m = g.size();
  std::vector<double> rows(16 * 3 * m, -1.0);
  std::size_t pairs = 0, visible = 0, disagree = 0;
  for (auto [first, count] : {std::pair<std::size_t, int>{320, 16}, {992, 8}}) {
    gather_transfer_rows(frame, g, first, count, rows.data());
    for (int a = 0; a < count; ++a) {
      std::size_t j = first + std::size_t(a);
      for (std::size_t l = 0; l < m; ++l) {
        glm::dvec3 d = glm::dvec3(g.position[l]) - glm::dvec3(g.position[j]);
        double r2 = glm::dot(d, d), r = std::sqrt(r2);
        glm::dvec3 expected(0.0);
        if (r2 > 0) {
          double cos_j = glm::dot(glm::dvec3(g.normal[j]), d) / r, cos_l = -glm::dot(glm::dvec3(g.normal[l]), d) / r;
          if (cos_j > 0 && cos_l > 0 && frame.visible(g.position[j], g.normal[j], g.position[l], g.normal[l])) {
            expected = glm::dvec3(g.reflectance[j].at(float(cos_j))) / std::numbers::pi * cos_j * cos_l *
                       double(g.area[l]) / std::max(r2, g.r_min * g.r_min);
            ++visible;
          }
        }
        ++pairs;
        for (int c = 0; c < 3; ++c) {
          double got = rows[(3 * std::size_t(a) + std::size_t(c)) * m + l];
          ASSERT_GE(got, 0.0) << "entry not written: receiver " << j << ", source " << l;
          // Packet and single-ray tracing may decide a grazing ray differently; those count, nothing else.
          if (std::abs(got - expected[c]) > 1e-5 * expected[c] + 1e-12) ++disagree;
        }
      }
    }
  }
  EXPECT_GT(visible, pairs / 4);
  EXPECT_LE(disagree, pairs / 1000) << "of " << pairs << " pairs";
  EXPECT_THROW(gather_transfer_rows(frame, g, 0, 17, rows.data()), std::invalid_argument);
  EXPECT_THROW(gather_transfer_rows(frame, g, 992, 9, rows.data()), std::invalid_argument);
}

// The packed encoding (transport/packed_rows.h): what a file stores by default, read back as stored (Packed) or
// decoded (Everything) within its reported error; the float encoding of container 1.2 stays readable, bit for bit;
// converting by --merge gives the bytes a run with that encoding writes.
TEST(TransportFile, PackedRowsRoundTripWithinTheirReportedErrorAndFloatRowsStayExact) {
  test::TempDir dir;
  std::string scene = scene_file("cornell");
  auto ok = [](const test::RunResult& r) { return r.exit_code == 0 ? std::string() : r.err; };
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "256", "-o", dir / "shot.gather"})), "");
  std::vector<std::string> common = {scene, dir / "shot.gather", "--res", "16x12", "--keep", "32", "--quiet"};
  auto run = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = common;
    args.insert(args.end(), extra.begin(), extra.end());
    return ok(test::run_tool("precompute-transport", args));
  };
  ASSERT_EQ(run({"-o", dir / "packed.transport"}), "");
  ASSERT_EQ(run({"--row-encoding", "float", "-o", dir / "float.transport"}), "");
  Container packed_file = Container::open(dir / "packed.transport", "transport");
  Container float_file = Container::open(dir / "float.transport", "transport");
  EXPECT_EQ(packed_file.header().value("row_encoding", ""), "packed16");
  EXPECT_EQ(packed_file.find("coef_index"), nullptr);
  EXPECT_EQ(float_file.find("coef_words"), nullptr);
  TransportFile exact = read_transport_file(float_file);
  TransportFile decoded = read_transport_file(packed_file);
  TransportFile stored = read_transport_file(packed_file, TransportRead::Packed);
  ASSERT_FALSE(exact.packed);
  ASSERT_TRUE(decoded.packed && stored.packed);
  EXPECT_TRUE(stored.rows.index.empty());
  ASSERT_EQ(stored.rows.row_offset, exact.rows.row_offset);
  // The float file holds the rows a packed one was made from: packing them again gives the stored words.
  PackedRows again = pack_rows(exact.rows);
  EXPECT_EQ(again.words, stored.packed->words);
  EXPECT_EQ(again.basis, stored.packed->basis);
  // Bytes: 2 + 2·rank per coefficient; the decoded rows within the reported error, per row and channel.
  std::uint64_t words = 0, rank1 = 0;
  for (std::size_t r = 0; r < stored.packed->rows(); ++r) {
    std::uint64_t count = exact.rows.row_offset[r + 1] - exact.rows.row_offset[r];
    words += count * (1u + stored.packed->rank[r]);
    rank1 += stored.packed->rank[r] == 1;
    double err[3] = {0, 0, 0}, energy[3] = {0, 0, 0};
    for (std::uint64_t k = exact.rows.row_offset[r]; k < exact.rows.row_offset[r + 1]; ++k) {
      ASSERT_EQ(decoded.rows.index[k], exact.rows.index[k]);
      for (int c = 0; c < 3; ++c) {
        double d = double(decoded.rows.value[3 * k + std::size_t(c)]) - exact.rows.value[3 * k + std::size_t(c)];
        err[c] += d * d;
        energy[c] += double(exact.rows.value[3 * k + std::size_t(c)]) * exact.rows.value[3 * k + std::size_t(c)];
      }
    }
    for (int c = 0; c < 3; ++c) {
      double reported = stored.packed->encode_error[3 * r + std::size_t(c)];
      EXPECT_LE(reported, PackOptions{}.tolerance) << "row " << r;
      if (energy[c] > 0) {
        EXPECT_NEAR(std::sqrt(err[c] / energy[c]), reported, 1e-6 + 1e-3 * reported) << "row " << r;
      }
    }
  }
  EXPECT_EQ(words, stored.packed->words.size());
  EXPECT_GT(rank1, stored.packed->rows() / 2) << "cornell's receivers are mostly Lambertian: one colour per row";
  // Converting either way gives the other run's bytes.
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--merge", dir / "float.transport", "--row-encoding", "packed",
                                                         "-o", dir / "converted.transport"})), "");
  Container converted = Container::open(dir / "converted.transport", "transport");
  TransportFile c = read_transport_file(converted, TransportRead::Packed);
  ASSERT_TRUE(c.packed);
  EXPECT_EQ(c.packed->words, stored.packed->words);
  EXPECT_EQ(c.packed->encode_error, stored.packed->encode_error);
  // A packed row whose index is past the basis: the checksums hold, decoding refuses it, naming the file.
  PackedRows broken = pack_rows(exact.rows);
  std::vector<std::uint16_t>& w = broken.words.owned();
  w[0] = std::uint16_t(exact.rows.haar_size);
  write_transport_file(dir / "broken.transport", exact.views, broken, packed_file.header());
  Container broken_file = Container::open(dir / "broken.transport", "transport");
  try {
    read_transport_file(broken_file);
    ADD_FAILURE() << "an index past the basis was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("past the basis"), std::string::npos) << e.what();
  }
}

namespace {

// Σ over the image of the one-bounce indirect light Σ_j T(i,j)·B(g_j), relative to the path tracer's at
// --max-bounces 1 (the same light paths: light → g → v).
double one_bounce_against_path_tracer(const Pipeline& p, const TransportOptions& o, const RenderResult& ref) {
  TransportRows rows = compute_transport(*p.frame, p.views, p.gather, o);
  auto b = gather_direct_radiance(*p.frame, p.gather, 64, 3);
  auto indirect = multiply_rows(rows, gather_vector_coefficients(b, rows.haar_size));
  double sum_t = 0, sum_ref = 0;
  for (std::size_t i = 0; i < p.views.samples.size(); ++i) {
    std::uint32_t pix = p.views.samples[i].pixel;
    sum_t += indirect[i].x + indirect[i].y + indirect[i].z;
    sum_ref += ref.indirect[pix].x + ref.indirect[pix].y + ref.indirect[pix].z;
  }
  return (sum_t - sum_ref) / sum_ref;
}

}  // namespace

TEST(NearField, RemovesTheBoundedPairsDeficitOnGlossyReceivers) {
  // The stairs' glossy steps and statue stand beside other surfaces: pairs closer than r_min, bounded at r_min, give
  // them less than their light. The near field integrates those surfaces by rays instead.
  const int w = 40, h = 30;
  Pipeline p = build(scene_file("stairs"), 4096, w, h);
  RenderOptions ro;
  ro.spp = 512;
  ro.max_bounces = 1;
  ro.pixel_centre = true;  // the points the view samples are
  RenderResult ref = render(*p.frame, *p.asset.camera("", 0.0), w, h, ro);
  TransportOptions o;
  o.keep = 0;
  double bounded = one_bounce_against_path_tracer(p, o, ref);
  o.near_field.radius = 2.0;
  double near = one_bounce_against_path_tracer(p, o, ref);
  // Within the one-bounce test's 2% plus the near field's own noise at this size, and under half the bounded deficit.
  EXPECT_LT(std::abs(near), 0.025) << "near field " << near << ", bounded " << bounded;
  EXPECT_LT(std::abs(near), 0.5 * std::abs(bounded)) << "near field " << near << ", bounded " << bounded;
}

TEST(NearField, RowsAreTheSameWhicheverSamplesAreComputedBesideThem) {
  test::Shot s;
  test::load_shot(s, scene_file("stairs"), 1024, 16, 12);
  TransportOptions o;
  o.keep = 128;
  o.near_field.radius = 2.0;
  TransportRows full = compute_transport(*s.frame, s.views, s.gather, o);
  o.near_field = {};
  TransportRows off = compute_transport(*s.frame, s.views, s.gather, o);
  EXPECT_NE(full.value, off.value);  // the near field changed the rows
  std::vector<std::size_t> odd;
  for (std::size_t i = 1; i < s.views.samples.size(); i += 2) odd.push_back(i);
  std::vector<CulledRow> rows(odd.size());
  TransportStats stats;
  CullOptions cull;
  cull.keep = 128;
  NearField near;
  near.radius = 2.0;
  compute_culled_rows(*s.frame, s.views, s.gather, odd, cull, rows, stats, nullptr, {}, near);
  for (std::size_t k = 0; k < odd.size(); ++k) {
    std::size_t r = odd[k];
    std::vector<std::uint32_t> index(full.index.begin() + std::ptrdiff_t(full.row_offset[r]),
                                     full.index.begin() + std::ptrdiff_t(full.row_offset[r + 1]));
    std::vector<float> value(full.value.begin() + std::ptrdiff_t(3 * full.row_offset[r]),
                             full.value.begin() + std::ptrdiff_t(3 * full.row_offset[r + 1]));
    ASSERT_EQ(rows[k].index, index) << r;
    ASSERT_EQ(rows[k].value, value) << r;
  }
}
