// relight against independent computations: dense transport rows, the path tracer's one-bounce indirect, the
// sample-domain edit formula of DESIGN §4 (exact and compressed), the furnace's multi-bounce limit, and the tool.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <unistd.h>
#include <set>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/hash.h"
#include "core/rng.h"
#include "edit/compress.h"
#include "edit/edit_file.h"
#include "io/container.h"
#include "image/image_compare.h"
#include "relight/relight.h"
#include "wavelet/haar.h"
#include "render/render.h"
#include "shot_fixture.h"
#include "tool_runner.h"

using namespace icheat;
namespace fs = std::filesystem;

namespace {

using test::scene_file;
using test::test_scene_file;

struct Pipeline : test::Shot {
  TransportRows rows;
};

// keep = 0: no culling.
std::unique_ptr<Pipeline> build(SceneAsset asset, std::size_t m, int w, int h, std::size_t keep) {
  auto p = std::make_unique<Pipeline>();
  test::make_shot(*p, std::move(asset), m, w, h);
  TransportOptions o;
  o.keep = keep;
  p->rows = compute_transport(*p->frame, p->views, p->gather, o);
  return p;
}
std::unique_ptr<Pipeline> build(const std::string& file, std::size_t m, int w, int h, std::size_t keep) {
  return build(SceneAsset::load(file), m, w, h, keep);
}

// The walls of the Cornell box (floor, ceiling, back, blue and right walls) wound the other way, their normals
// with them, as an export with flipped faces writes them: every wall's front now faces out of the box.
const char* const kCornellWalls[] = {"floor", "ceiling", "back_wall", "blue_wall", "right_wall"};
SceneAsset cornell_with_flipped_walls() {
  SceneAsset a = SceneAsset::load(scene_file("cornell"));
  int flipped = 0;
  for (const Node& n : a.nodes)
    for (const char* wall : kCornellWalls)
      if (n.name == wall && n.mesh >= 0) {
        for (MeshPrimitive& prim : a.meshes[std::size_t(n.mesh)].primitives) {
          for (std::size_t k = 0; k + 2 < prim.indices.size(); k += 3) std::swap(prim.indices[k + 1], prim.indices[k + 2]);
          for (glm::vec3& normal : prim.normals) normal = -normal;
        }
        ++flipped;
      }
  EXPECT_EQ(flipped, 5);
  return a;
}

bool is_cornell_wall(const SceneAsset& a, int node) {
  for (const char* wall : kCornellWalls)
    if (node >= 0 && a.nodes[std::size_t(node)].name == wall) return true;
  return false;
}

// Σ over view samples of relight's unedited indirect and of the path tracer's one-bounce indirect at their pixels.
// Σ RGB of a relit layer over the view samples, and of the path tracer's same layer at their pixels.
std::pair<double, double> layer_sums(const Pipeline& p, const std::vector<glm::vec3>& relit_layer,
                                     const std::vector<glm::vec3>& path_layer) {
  double relit = 0, path = 0;
  for (std::size_t i = 0; i < p.views.samples.size(); ++i) {
    std::uint32_t pix = p.views.samples[i].pixel;
    relit += double(relit_layer[i].x) + relit_layer[i].y + relit_layer[i].z;
    path += double(path_layer[pix].x) + path_layer[pix].y + path_layer[pix].z;
  }
  return {relit, path};
}
std::pair<double, double> indirect_sums(const Pipeline& p, const RelightImage& img, const RenderResult& ref) {
  return layer_sums(p, img.indirect, ref.indirect);
}

// The path tracer's reference for relight at its default bounce: 512 spp, one indirect bounce.
RenderResult one_bounce_reference(const Pipeline& p, int w, int h) {
  RenderOptions ro;
  ro.spp = 512;
  ro.max_bounces = 1;
  return render(*p.frame, *p.asset.camera("", 0.0), w, h, ro);
}

double mean3(const std::vector<glm::vec3>& v) {
  double s = 0;
  for (auto& x : v) s += double(x.x) + double(x.y) + double(x.z);
  return s / (3.0 * double(v.size()));
}

// A smooth field over the scene (a few low-frequency waves in world space): edits are low-frequency (DESIGN §4).
double smooth(glm::vec3 x, double phase) {
  return 0.5 + 0.5 * std::sin(1.7 * x.x + phase) * std::cos(1.3 * x.y - 0.5 * phase) * std::cos(0.9 * x.z + phase);
}

// A raw edit (kind "edit") on every third view sample: dense smooth D in [-0.6, 0.6] and O ≥ 0 on the scale of
// T, random gather and view vectors.
EditData synthetic_edit(const Pipeline& p) {
  EditData e;
  e.wavelet = false;
  e.view_count = p.views.samples.size();
  e.gather_count = p.gather.size();
  e.haar_size = haar_size(p.gather.size());
  e.width = p.views.width;
  e.height = p.views.height;
  std::size_t m = p.gather.size();
  double o_scale = 0.5 * p.gather.area[0];  // T ≈ f·cos·cos·ΔA/r², f ≈ ρ/π, r ≈ 1
  std::vector<std::uint32_t> all(m);
  for (std::size_t j = 0; j < m; ++j) all[j] = std::uint32_t(j);
  for (std::size_t i = 0; i < e.view_count; i += 3) {
    e.rows.push_back(std::uint32_t(i));
    e.pixels.push_back(p.views.samples[i].pixel);
    std::vector<float> d(3 * m), o(3 * m);
    double phase = 0.37 * double(i);
    for (std::size_t j = 0; j < m; ++j)
      for (int c = 0; c < 3; ++c) {
        d[3 * j + std::size_t(c)] = float(1.2 * smooth(p.gather.position[j], phase + c) - 0.6);
        o[3 * j + std::size_t(c)] = float(o_scale * smooth(p.gather.position[j], 2.0 * phase - c));
      }
    e.d.append_row(all, d);
    e.o.append_row(all, o);
  }
  Rng rng(11, 0);
  auto random_vec = [&](float lo, float hi) {
    return glm::vec3(lo + (hi - lo) * rng.next_float(), lo + (hi - lo) * rng.next_float(),
                     lo + (hi - lo) * rng.next_float());
  };
  for (std::size_t j = 0; j < m; ++j) {
    e.gather_scale.push_back(random_vec(0.5f, 1.5f));
    e.gather_offset.push_back(random_vec(0.0f, 0.05f));
  }
  for (std::size_t i = 0; i < e.view_count; ++i) {
    e.view_scale.push_back(random_vec(0.5f, 1.5f));
    e.view_offset.push_back(random_vec(0.0f, 0.01f));
  }
  return e;
}

}  // namespace

TEST(Relight, SparseSynthesisAndProductMatchTheWaveletModule) {
  // The matrix update's row synthesis against reconstruct(), the hot product against multiply_rows(), on random
  // sparse rows, with and without padding (m = 1000 pads to M = 1024).
  for (std::size_t m : {1000u, 1024u}) {
    std::size_t M = haar_size(m);
    Rng rng(5, m);
    TransportRows rows;
    rows.gather_count = m;
    rows.haar_size = M;
    SparseHaarSynthesizer synthesizer(m);
    std::vector<double> fast(3 * m), slow(m);
    for (int r = 0; r < 40; ++r) {
      CulledRow row;
      for (std::uint32_t k = 0; k < M; ++k)
        if (rng.next_float() < (r % 4 == 0 ? 1.0f : 0.05f)) {  // some dense rows, most sparse
          row.index.push_back(k);
          for (int c = 0; c < 3; ++c) row.value.push_back(2.0f * rng.next_float() - 1.0f);
        }
      synthesizer.synthesize(row.index.data(), row.value.data(), row.index.size(), fast.data());
      for (int c = 0; c < 3; ++c) {
        reconstruct(row, 3, c, m, slow);
        for (std::size_t j = 0; j < m; ++j) ASSERT_NEAR(fast[std::size_t(c) * m + j], slow[j], 1e-9) << m << " " << j;
      }
      // The matrix update's fused form: E = D∘T + O with this row as T, the previous as D and O (sparse, dense).
      if (r > 0) {
        CulledRow prev;
        auto first = std::ptrdiff_t(rows.row_offset[std::size_t(r) - 1]), last = std::ptrdiff_t(rows.index.size());
        prev.index.assign(rows.index.begin() + first, rows.index.begin() + last);
        prev.value.assign(rows.value.begin() + 3 * first, rows.value.begin() + 3 * last);
        std::vector<double> fused(3 * m), t(m), d(m);
        SparseHaarSynthesizer::Row t_row{row.index.data(), row.value.data(), row.index.size()};
        SparseHaarSynthesizer::Row p_row{prev.index.data(), prev.value.data(), prev.index.size()};
        synthesizer.synthesize_update(t_row, p_row, p_row, fused.data());
        for (int c = 0; c < 3; ++c) {
          reconstruct(row, 3, c, m, t);
          reconstruct(prev, 3, c, m, d);
          for (std::size_t j = 0; j < m; ++j)
            ASSERT_NEAR(fused[std::size_t(c) * m + j], d[j] * t[j] + d[j], 1e-9) << m << " " << j;
        }
      }
      rows.index.insert(rows.index.end(), row.index.begin(), row.index.end());
      rows.value.insert(rows.value.end(), row.value.begin(), row.value.end());
      rows.row_offset.push_back(rows.index.size());
    }
    std::vector<glm::vec3> b(m);
    for (auto& x : b) x = glm::vec3(rng.next_float(), rng.next_float(), rng.next_float());
    auto w = gather_vector_coefficients(b, M);
    auto reference = multiply_rows(rows, w);
    auto product = sparse_product(rows, pack_coefficients(w));
    for (std::size_t r = 0; r < reference.size(); ++r)
      for (int c = 0; c < 3; ++c) ASSERT_NEAR(product[r][c], reference[r][c], 1e-5f * (1 + std::abs(reference[r][c])));
    // Compact rows (half floats scaled per row): within the measured rounding error, by Cauchy–Schwarz
    // |Δ_r,c| ≤ ε_r,c·||row_r,c||·||B_c||; half precision bounds ε by about 2^-11.
    CompactRows compact = compact_rows(rows);
    auto approx = sparse_product(compact, pack_coefficients(w));
    glm::dvec3 b_norm2(0.0);
    for (auto& x : b) b_norm2 += glm::dvec3(x) * glm::dvec3(x);
    for (std::size_t r = 0; r < reference.size(); ++r)
      for (int c = 0; c < 3; ++c) {
        double row_norm2 = 0;
        for (auto k = rows.row_offset[r]; k < rows.row_offset[r + 1]; ++k)
          row_norm2 += double(rows.value[3 * k + std::size_t(c)]) * rows.value[3 * k + std::size_t(c)];
        double eps = compact.row_error[3 * r + std::size_t(c)];
        EXPECT_LE(eps, 1e-3);
        EXPECT_GT(eps, 0.0);  // random values are not all representable
        EXPECT_LE(std::abs(approx[r][c] - reference[r][c]),
                  eps * std::sqrt(row_norm2 * b_norm2[c]) * 1.01 + 1e-5 * (1 + std::abs(reference[r][c])));
      }
  }
  // Values a half float holds exactly (normal and subnormal relative to the row's scale) round-trip exactly.
  TransportRows exact;
  exact.gather_count = exact.haar_size = 8;
  exact.index = {0, 3, 7};
  exact.value = {1.0f, -0.5f, 0.25f, 0.125f, 0x1p-20f, -0x1p-16f, 4.0f, 0.0f, -2.0f};
  exact.row_offset = {0, 3};
  CompactRows c = compact_rows(exact);
  EXPECT_EQ(c.row_scale[0], 4.0f);  // a power of two: value / scale stays exact
  EXPECT_EQ(c.row_error[0] + c.row_error[1] + c.row_error[2], 0.0f);
  std::vector<PackedCoefficient> unit(8, PackedCoefficient{{1.0f, 1.0f, 1.0f}, 0.0f});
  EXPECT_EQ(sparse_product(c, unit)[0], glm::vec3(1.0f + 0.125f + 4.0f, -0.5f + 0x1p-20f, 0.25f - 0x1p-16f - 2.0f));
  TransportRows wide;
  wide.gather_count = wide.haar_size = 131072;
  EXPECT_THROW(compact_rows(wide), std::invalid_argument);
}

// The packed product's builds (AVX-512, FMA/F16C and scalar) give the same bytes, and equal the decoded rows' product in
// double within float rounding, for rows of rank 1, 2 and 3 and of every length around the kernels' blocks.
TEST(Relight, PackedProductBuildsAgreeAndMatchDecodedRows) {
  const std::size_t m = 700, M = haar_size(m);
  Rng rng(11, 3);
  TransportRows rows;
  rows.gather_count = m;
  rows.haar_size = M;
  const std::size_t lengths[] = {0, 1, 7, 8, 9, 15, 16, 17, 31, 33, 500, M};
  for (int rank = 1; rank <= 3; ++rank)
    for (std::size_t count : lengths) {
      glm::vec3 u0(0.2f, 0.5f, 0.9f), u1(1.0f, 1.0f, 1.0f);
      std::vector<std::uint32_t> index(M);
      for (std::size_t k = 0; k < M; ++k) index[k] = std::uint32_t(k);
      for (std::size_t k = 0; k + 1 < M; ++k) std::swap(index[k], index[k + rng.next_u32() % (M - k)]);
      index.resize(count);
      std::sort(index.begin(), index.end());
      for (std::uint32_t i : index) {
        float s = rng.next_float() - 0.5f, t = rng.next_float() - 0.5f;
        glm::vec3 v = rank == 1 ? s * u0
                      : rank == 2 ? s * u0 + t * u1
                                  : glm::vec3(s, t, rng.next_float() - 0.5f);
        rows.index.push_back(i);
        rows.value.insert(rows.value.end(), {v.x, v.y, v.z});
      }
      rows.row_offset.push_back(rows.index.size());
    }
  rows.row_error.assign(3 * rows.rows(), 0.0f);
  rows.row_energy.assign(3 * rows.rows(), 0.0f);
  PackedRows packed = pack_rows(rows);
  std::set<int> ranks(packed.rank.begin(), packed.rank.end());
  EXPECT_EQ(ranks, (std::set<int>{1, 2, 3}));
  std::vector<glm::vec3> b(m);
  for (auto& x : b) x = glm::vec3(rng.next_float(), rng.next_float(), rng.next_float());
  auto w = gather_vector_coefficients(b, M);
  auto reference = multiply_rows(unpack_rows(packed), w);
  auto scalar = sparse_product(packed, pack_coefficients(w), PackedKernel::Scalar);
  ASSERT_EQ(scalar.size(), reference.size());
  for (std::size_t r = 0; r < reference.size(); ++r)
    for (int c = 0; c < 3; ++c) ASSERT_NEAR(scalar[r][c], reference[r][c], 1e-5f * (1 + std::abs(reference[r][c]))) << r;
  for (PackedKernel kernel : {PackedKernel::Auto, PackedKernel::Avx512, PackedKernel::Fma}) {
    if (!packed_kernel_available(kernel)) continue;
    auto product = sparse_product(packed, pack_coefficients(w), kernel);
    for (std::size_t r = 0; r < reference.size(); ++r) ASSERT_EQ(product[r], scalar[r]) << "row " << r;
  }
}

TEST(Relight, UneditedEqualsDenseTransportTimesGatherRadiance) {
  auto p = build(scene_file("cornell"), 1024, 16, 12, 0);
  RelightOptions o;
  o.bounces = 0;  // T's one indirect bounce, as the reference
  o.gather_samples = 4;
  o.view_samples = 4;
  Relighter relighter(*p->frame, p->gather, p->views, p->rows, nullptr, o);
  RelightImage img = relighter.relight();
  // B(g) is gather_direct_radiance, the radiance every estimator shares.
  auto b = gather_direct_radiance(*p->frame, p->gather, o.gather_samples, o.seed);
  ASSERT_EQ(img.gather_radiance.size(), b.size());
  for (std::size_t j = 0; j < b.size(); ++j) ASSERT_EQ(img.gather_radiance[j], b[j]) << j;
  for (std::size_t i = 0; i < p->views.samples.size(); ++i) {
    auto row = transport_row_dense(*p->frame, p->views.samples[i], p->gather);
    glm::dvec3 sum(0.0), scale(0.0);
    for (std::size_t j = 0; j < row.size(); ++j) {
      sum += row[j] * glm::dvec3(b[j]);
      scale += glm::abs(row[j] * glm::dvec3(b[j]));
    }
    for (int c = 0; c < 3; ++c) {
      double err = std::abs(double(img.indirect[i][c]) - sum[c]);
      ASSERT_LE(err, 1e-5 * scale[c] + 1e-9) << "row " << i << " channel " << c;
    }
    ASSERT_EQ(img.edited_indirect[i], img.indirect[i]);  // no edit
  }
  EXPECT_GT(mean3(img.indirect), 0.0);
  // Compact rows: within their measured rounding error (|Δ| ≤ ε·||T_i||·||B||), and they were used.
  o.compact = true;
  Relighter compact(*p->frame, p->gather, p->views, p->rows, nullptr, o);
  ASSERT_NE(compact.compact_transport(), nullptr);
  EXPECT_EQ(compact.coefficient_bytes(), 8.0);
  RelightImage cimg = compact.relight();
  glm::dvec3 b_norm2(0.0);
  for (auto& x : b) b_norm2 += glm::dvec3(x) * glm::dvec3(x);
  for (std::size_t i = 0; i < p->views.samples.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      double eps = compact.compact_transport()->row_error[3 * i + std::size_t(c)];
      double bound = eps * std::sqrt(double(p->rows.row_energy[3 * i + std::size_t(c)]) * b_norm2[c]);
      EXPECT_LE(std::abs(cimg.indirect[i][c] - img.indirect[i][c]), 1.01 * bound + 1e-5 * std::abs(img.indirect[i][c]))
          << "row " << i;
    }
  // Packed rows (the transport file's default encoding), streamed as stored, with `rows` holding only their offsets
  // (as relight reads a packed file): the relit image equals the float rows' within the reported encoding error.
  PackedRows packed = pack_rows(p->rows);
  TransportRows shell = p->rows;
  shell.index.clear();
  shell.value.clear();
  Relighter packed_relighter(*p->frame, p->gather, p->views, shell, nullptr, o, &packed);
  ASSERT_EQ(packed_relighter.packed_transport(), &packed);
  EXPECT_LE(packed_relighter.coefficient_bytes(), 6.0);
  RelightImage pimg = packed_relighter.relight();
  double sum_float = 0, sum_packed = 0;
  for (std::size_t i = 0; i < p->views.samples.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      double eps = packed.encode_error[3 * i + std::size_t(c)];
      double bound = eps * std::sqrt(double(p->rows.row_energy[3 * i + std::size_t(c)]) * b_norm2[c]);
      EXPECT_LE(std::abs(pimg.indirect[i][c] - img.indirect[i][c]), 1.01 * bound + 1e-5 * std::abs(img.indirect[i][c]))
          << "row " << i;
      sum_float += img.indirect[i][c];
      sum_packed += pimg.indirect[i][c];
    }
  EXPECT_NEAR(sum_packed / sum_float, 1.0, 1e-3);
}

class RelightAgainstPathTracer : public ::testing::TestWithParam<const char*> {};

TEST_P(RelightAgainstPathTracer, UneditedMatchesOneBounceIndirectAtDefaultCulling) {
  const int w = 40, h = 30;
  // keep 1024 of 16384 (precompute-transport's default): culled rows, as relight reads them. With a purely spatial
  // cluster tree, culling biased room by +12% (sun patch on the floor beside the walls); the orientation-aware tree
  // brings it to about -0.3% of the unculled rows (see kDefaultClusterNormalWeight).
  const std::string scene = GetParam();
  auto p = build(scene_file(scene), 16384, w, h, 1024);
  RelightOptions o;
  o.bounces = 0;  // T's one indirect bounce, as the reference
  Relighter relighter(*p->frame, p->gather, p->views, p->rows, nullptr, o);
  RelightImage img = relighter.relight();
  RenderResult ref = one_bounce_reference(*p, w, h);
  auto [relit, path] = indirect_sums(*p, img, ref);
  auto [relit_direct, path_direct] = layer_sums(*p, img.direct, ref.direct);
  double relative = (relit - path) / path, relative_direct = (relit_direct - path_direct) / path_direct;
  EXPECT_LT(std::abs(relative), 0.02) << scene << ": indirect mean, relight against the path tracer";
  EXPECT_LT(std::abs(relative_direct), 0.01) << scene << ": direct mean, relight against the path tracer";
}

INSTANTIATE_TEST_SUITE_P(BundledScenes, RelightAgainstPathTracer, ::testing::Values("cornell", "room"));

// Reflection is two-sided for gather samples too: with every wall's front facing out of the box, the gather samples
// on the walls reflect on their backs (the side the light arrives from), so relight's one-bounce indirect matches the
// path tracer's as it does on the correctly wound box. Reflecting on the fronts left the walls without B(g) and
// the image about 69% too dark.
TEST(RelightFlippedWinding, MatchesThePathTracersOneBounceIndirect) {
  const int w = 40, h = 30;
  auto p = build(cornell_with_flipped_walls(), 16384, w, h, 1024);
  // Every wall sample reflects into the box; every other object keeps its front.
  std::size_t wall_samples = 0;
  for (std::size_t j = 0; j < p->gather.size(); ++j) {
    bool wall = is_cornell_wall(p->asset, p->gather.node[j]);
    wall_samples += wall;
    ASSERT_EQ(p->gather.side[j], wall ? -1 : 1) << "sample " << j;
    if (wall) {
      ASSERT_GT(glm::dot(p->gather.normal[j], glm::vec3(0.0f, 1.0f, 0.0f) - p->gather.position[j]), 0.0f) << j;
    }
  }
  EXPECT_GT(wall_samples, p->gather.size() / 2);
  RelightOptions o;
  o.bounces = 0;  // T's one indirect bounce, as the reference
  Relighter relighter(*p->frame, p->gather, p->views, p->rows, nullptr, o);
  RelightImage img = relighter.relight();
  RenderResult ref = one_bounce_reference(*p, w, h);
  auto [relit, path] = indirect_sums(*p, img, ref);
  EXPECT_LT(std::abs(relit - path) / path, 0.02) << "relight " << relit << ", path tracer " << path;
}

// m = 1000 is padded to a basis of 1024, and the cluster tree splits where the padded basis does (see
// GatherClusterTree.EveryHaarSupportOfThePaddedBasisIsOneCluster): relight matches the path tracer as at powers of
// two, and culling to 128 coefficients of 1024 stays close to keeping all.
TEST(Relight, NonPowerOfTwoGatherCountMatchesThePathTracer) {
  const int w = 40, h = 30;
  auto all = build(scene_file("cornell"), 1000, w, h, 0);
  auto culled = build(scene_file("cornell"), 1000, w, h, 128);
  ASSERT_EQ(all->rows.haar_size, 1024u);
  RelightOptions o;
  o.bounces = 0;  // T's one indirect bounce, as the reference
  RelightImage a = Relighter(*all->frame, all->gather, all->views, all->rows, nullptr, o).relight();
  RelightImage c = Relighter(*culled->frame, culled->gather, culled->views, culled->rows, nullptr, o).relight();
  RenderResult ref = one_bounce_reference(*all, w, h);
  auto [relit, path] = indirect_sums(*all, a, ref);
  EXPECT_LT(std::abs(relit - path) / path, 0.02) << "relight " << relit << ", path tracer " << path;
  double kept = indirect_sums(*culled, c, ref).first;
  // -2.9% here; about -4% with a count-median tree, whose clusters the Haar supports straddled.
  EXPECT_LT(std::abs(kept - relit) / relit, 0.035) << "K = 128: " << kept << ", all coefficients " << relit;
}

// The gather-to-gather transfer reflects on the same sides: with one more bounce (F) the flipped box relights like
// the correctly wound one. The two are the same surfaces, sampled at other points (the barycentrics follow the
// winding), so they agree within sampling noise, not bit for bit.
TEST(RelightFlippedWinding, BouncesRelightLikeTheWoundBox) {
  auto wound = build(scene_file("cornell"), 4096, 24, 18, 0);
  auto flipped = build(cornell_with_flipped_walls(), 4096, 24, 18, 0);
  RelightOptions o;
  o.bounces = 2;
  RelightImage a = Relighter(*wound->frame, wound->gather, wound->views, wound->rows, nullptr, o).relight();
  RelightImage b = Relighter(*flipped->frame, flipped->gather, flipped->views, flipped->rows, nullptr, o).relight();
  double ga = mean3(a.gather_radiance), gb = mean3(b.gather_radiance);
  double ia = mean3(a.indirect), ib = mean3(b.indirect);
  EXPECT_NEAR(gb, ga, 0.02 * ga) << "B(g) after two bounces";
  EXPECT_NEAR(ib, ia, 0.02 * ia) << "indirect";
  // And the bounces matter here: without F the indirect is clearly darker.
  o.bounces = 0;
  RelightImage c = Relighter(*flipped->frame, flipped->gather, flipped->views, flipped->rows, nullptr, o).relight();
  EXPECT_LT(mean3(c.indirect), 0.9 * ib);
}

TEST(Relight, EditedEqualsSampleDomainFormulaAndCompressedStaysWithinItsError) {
  auto p = build(scene_file("cornell"), 1024, 16, 12, 0);
  std::size_t n = p->views.samples.size(), m = p->gather.size();
  EditData raw = synthetic_edit(*p);
  RelightOptions o;
  o.bounces = 0;  // T's one indirect bounce, as the reference
  o.gather_samples = 4;
  o.view_samples = 4;
  o.edit_keep = 0;  // E uncut: only float rounding separates relight from the formula
  Relighter exact(*p->frame, p->gather, p->views, p->rows, &raw, o);
  RelightImage img = exact.relight();
  ASSERT_NE(exact.edit_update(), nullptr);
  EXPECT_EQ(exact.edit_update()->view_rows.size(), raw.rows.size());

  // Over packed rows alone (as relight reads a packed file), the matrix update decodes just the edited rows: the
  // same E as over all rows decoded.
  {
    PackedRows packed = pack_rows(p->rows);
    TransportRows shell = p->rows, decoded = unpack_rows(packed);
    shell.index.clear();
    shell.value.clear();
    Relighter over_packed(*p->frame, p->gather, p->views, shell, &raw, o, &packed);
    Relighter over_decoded(*p->frame, p->gather, p->views, decoded, &raw, o);
    ASSERT_NE(over_packed.edit_update(), nullptr);
    EXPECT_EQ(over_packed.edit_update()->e.index, over_decoded.edit_update()->e.index);
    EXPECT_EQ(over_packed.edit_update()->e.value, over_decoded.edit_update()->e.value);
    EXPECT_EQ(over_packed.edit_update()->e.row_offset, over_decoded.edit_update()->e.row_offset);
  }

  // DESIGN §4 in the sample domain, in double, from dense rows: s^v∘Σ_j (T + D∘T + O)∘(s^g∘B + o^g) + o^v.
  const auto& b = img.gather_radiance;
  std::vector<glm::dvec3> b_prime(m);
  glm::dvec3 b_prime_norm2(0.0);
  for (std::size_t j = 0; j < m; ++j) {
    b_prime[j] = glm::dvec3(b[j]) * glm::dvec3(raw.gather_scale[j]) + glm::dvec3(raw.gather_offset[j]);
    b_prime_norm2 += b_prime[j] * b_prime[j];
  }
  std::vector<std::vector<glm::dvec3>> dense_t(n);
  std::vector<int> edited_row(n, -1);
  for (std::size_t r = 0; r < raw.rows.size(); ++r) edited_row[raw.rows[r]] = int(r);
  std::vector<glm::dvec3> reference(n);
  double edit_effect = 0;
  for (std::size_t i = 0; i < n; ++i) {
    dense_t[i] = transport_row_dense(*p->frame, p->views.samples[i], p->gather);
    glm::dvec3 sum(0.0), scale(0.0);
    for (std::size_t j = 0; j < m; ++j) {
      glm::dvec3 t = dense_t[i][j];
      if (int r = edited_row[i]; r >= 0) {
        std::size_t k = raw.d.offset[std::size_t(r)] + j;  // dense rows: entry j is gather sample j
        glm::dvec3 d(raw.d.value[3 * k], raw.d.value[3 * k + 1], raw.d.value[3 * k + 2]);
        glm::dvec3 off(raw.o.value[3 * k], raw.o.value[3 * k + 1], raw.o.value[3 * k + 2]);
        t = t + d * t + off;
      }
      sum += t * b_prime[j];
      scale += glm::abs(t * b_prime[j]);
    }
    reference[i] = glm::dvec3(raw.view_scale[i]) * sum + glm::dvec3(raw.view_offset[i]);
    glm::dvec3 unedited(0.0);
    for (std::size_t j = 0; j < m; ++j) unedited += dense_t[i][j] * glm::dvec3(b[j]);
    for (int c = 0; c < 3; ++c) {
      double tolerance = 1e-5 * (double(raw.view_scale[i][c]) * scale[c] + double(raw.view_offset[i][c])) + 1e-9;
      double err = std::abs(double(img.edited_indirect[i][c]) - reference[i][c]);
      ASSERT_LE(err, tolerance) << "row " << i << " channel " << c;
      edit_effect = std::max(edit_effect, std::abs(reference[i][c] - unedited[c]));
    }
  }
  EXPECT_GT(edit_effect, 1e-3);  // the edit changes the image: the comparison can fail

  // E culled to fewer coefficients: the change per row is bounded by the reported cull error (Cauchy–Schwarz,
  // Parseval): |ΔB_i,c| ≤ s^v_i,c · ε_E,c·||E_i,c|| · ||B'_c||.
  {
    RelightOptions culled = o;
    culled.edit_keep = 64;
    Relighter cut(*p->frame, p->gather, p->views, p->rows, &raw, culled);
    RelightImage cimg = cut.relight();
    const TransportRows& e = cut.edit_update()->e;
    double largest = 0;
    for (std::size_t r = 0; r < raw.rows.size(); ++r) {
      std::size_t i = raw.rows[r];
      EXPECT_LE(e.row_offset[r + 1] - e.row_offset[r], 64u);
      for (int c = 0; c < 3; ++c) {
        double bound = double(raw.view_scale[i][c]) * double(e.row_error[3 * r + std::size_t(c)]) *
                       std::sqrt(double(e.row_energy[3 * r + std::size_t(c)])) * std::sqrt(b_prime_norm2[c]);
        double diff = std::abs(double(cimg.edited_indirect[i][c]) - double(img.edited_indirect[i][c]));
        largest = std::max(largest, diff);
        EXPECT_LE(diff, bound * 1.001 + 1e-5 * std::abs(reference[i][c]) + 1e-9) << "row " << i << " channel " << c;
      }
    }
    EXPECT_GT(largest, 0.0);
  }

  // The edit in the Haar basis without culling (a cedit keeping every coefficient) takes the matrix update's other
  // path (all three rows synthesized from coefficients): the same image to float tolerance.
  {
    nlohmann::json unused;
    EditCompressOptions all;
    all.keep = 0;
    all.half_storage = false;
    EditData lossless = compress_edit(raw, all, unused);
    Relighter haar(*p->frame, p->gather, p->views, p->rows, &lossless, o);
    RelightImage himg = haar.relight();
    for (std::size_t i = 0; i < n; ++i)
      for (int c = 0; c < 3; ++c)
        ASSERT_NEAR(himg.edited_indirect[i][c], reference[i][c], 2e-5 * std::abs(reference[i][c]) + 1e-7)
            << "row " << i << " channel " << c;
  }

  // The same edit compressed to Haar (K = 100 of M = 1024): per row, ΔE = δD∘T + δO with ||δD|| = ε_D·||D||
  // (the cedit's reported error), so |ΔB_i,c| ≤ s^v_i,c · (ε_D·||D||·max|T| + ε_O·||O||) · ||B'||.
  nlohmann::json report;
  EditCompressOptions k100;
  k100.keep = 100;
  EditData cedit = compress_edit(raw, k100, report);
  ASSERT_TRUE(cedit.wavelet);
  ASSERT_EQ(cedit.rows, raw.rows);  // no row is constant: none became a vector
  Relighter compressed(*p->frame, p->gather, p->views, p->rows, &cedit, o);
  RelightImage cimg = compressed.relight();
  double largest = 0;
  for (std::size_t i = 0; i < n; ++i) {
    int r = edited_row[i];
    for (int c = 0; c < 3; ++c) {
      double diff = std::abs(double(cimg.edited_indirect[i][c]) - double(img.edited_indirect[i][c]));
      double bound = 0;
      if (r >= 0) {
        double d_norm2 = 0, o_norm2 = 0, t_max = 0;
        for (std::size_t j = 0; j < m; ++j) {
          std::size_t k = raw.d.offset[std::size_t(r)] + j;
          d_norm2 += double(raw.d.value[3 * k + std::size_t(c)]) * raw.d.value[3 * k + std::size_t(c)];
          o_norm2 += double(raw.o.value[3 * k + std::size_t(c)]) * raw.o.value[3 * k + std::size_t(c)];
          t_max = std::max(t_max, std::abs(dense_t[i][j][c]));
        }
        double eps_d = cedit.d.error[3 * std::size_t(r) + std::size_t(c)];
        double eps_o = cedit.o.error[3 * std::size_t(r) + std::size_t(c)];
        bound = double(raw.view_scale[i][c]) * (eps_d * std::sqrt(d_norm2) * t_max + eps_o * std::sqrt(o_norm2)) *
                std::sqrt(b_prime_norm2[c]);
      }
      // Rows without an edit differ only by float rounding.
      EXPECT_LE(diff, bound + 2e-5 * std::abs(reference[i][c]) + 1e-9) << "row " << i << " channel " << c;
      largest = std::max(largest, diff);
    }
  }
  EXPECT_GT(largest, 0.0);  // K = 100 of 1024 loses something
}

TEST(Relight, FurnaceMultiBounceConvergesToLeOverOneMinusRho) {
  // ρ = 0.5, Le = 1: B(g) → ρ·Le/(1 − ρ) = 1 (own emission excluded) and the view radiance Le + ρ·Le + ρ·B → 2.0;
  // with T's one indirect bounce alone (bounces 0) it is Le·(1 + ρ + ρ²) = 1.75 (DESIGN §10). The default, bounces
  // until converged, is the limit.
  auto p = build(test_scene_file("furnace"), 2048, 16, 16, 256);
  for (auto [bounces, expected] : {std::pair{0, 1.75}, {6, 2.0}, {kConverged, 2.0}}) {
    RelightOptions o;
    o.bounces = bounces;
    Relighter relighter(*p->frame, p->gather, p->views, p->rows, nullptr, o);
    RelightImage img = relighter.relight();
    // Each bounce shrinks the change by ρ = 0.5: 1e-4 is reached after about log2(1e4) ≈ 13 of them.
    if (bounces == kConverged) {
      EXPECT_GE(img.bounces, 10);
      EXPECT_LE(img.bounces, 20);
    } else {
      EXPECT_EQ(img.bounces, bounces);
    }
    double beauty = mean3(img.emitted) + mean3(img.direct) + mean3(img.edited_indirect);
    double b = mean3(img.gather_radiance);
    EXPECT_NEAR(beauty, expected, 0.02 * expected) << "bounces " << bounces;
    if (bounces > 0) {
      EXPECT_NEAR(b, 1.0, 0.02);
    }
  }
}

TEST(Relight, SweptLightMatchesFullRelightAndOverridesAreChecked) {
  auto p = build(scene_file("room"), 1024, 16, 12, 128);
  RelightOptions o;
  o.bounces = 0;  // T's one indirect bounce, as the reference
  o.gather_samples = 2;
  o.view_samples = 2;
  Relighter relighter(*p->frame, p->gather, p->views, p->rows, nullptr, o);
  ASSERT_GE(p->frame->lights.size(), 2u);
  std::size_t fill = find_light(p->frame->lights, "fill_light", "room");
  // Scale mode over 20 frames passes through exactly 1× at frame 9: the cached-plus-swept decomposition must give
  // the full relight's image there.
  RelightImage full = relighter.relight();
  float intensity = p->frame->lights[fill].intensity;
  RelightImage at_one;
  SweepStats s = run_sweep(relighter, fill, SweepMode::Scale, 20, [&](int f, const RelightImage& img) {
    if (f == 9) {
      at_one = img;
    }
  });
  EXPECT_EQ(s.frames, 20);
  EXPECT_EQ(p->frame->lights[fill].intensity, intensity);  // restored after the sweep
  ASSERT_EQ(at_one.edited_indirect.size(), full.edited_indirect.size());
  for (std::size_t i = 0; i < full.edited_indirect.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(at_one.direct[i][c], full.direct[i][c], 1e-5f * (1 + full.direct[i][c])) << i;
      EXPECT_NEAR(at_one.edited_indirect[i][c], full.edited_indirect[i][c], 1e-5f * (1 + full.edited_indirect[i][c]));
    }
  // Rotation keeps the light's height and distance from the vertical axis through the centre.
  PunctualLight base = p->frame->lights[fill];
  glm::vec3 centre(1.0f, 2.0f, 3.0f);
  PunctualLight quarter = swept_light(base, centre, SweepMode::Rotate, 1, 4);
  EXPECT_FLOAT_EQ(quarter.position.y, base.position.y);
  glm::vec2 a(base.position.x - centre.x, base.position.z - centre.z), b(quarter.position.x - centre.x,
                                                                          quarter.position.z - centre.z);
  EXPECT_NEAR(glm::length(a), glm::length(b), 1e-4f);
  EXPECT_NEAR(glm::dot(a, b), 0.0f, 1e-4f * glm::dot(a, a) + 1e-6f);

  // Overrides: syntax is a usage error, an unknown light an input error listing the known ones.
  auto o1 = parse_light_override("sun:color=1,0.5,0.25");
  EXPECT_EQ(o1.light, "sun");
  EXPECT_EQ(o1.value, glm::vec3(1.0f, 0.5f, 0.25f));
  for (const char* bad : {"sun", "sun:intensity", ":intensity=1", "sun:intensity=-1", "sun:color=1,2",
                          "sun:glow=1", "sun:position=1,2,x", "sun:direction=0,0,0"})
    EXPECT_THROW(parse_light_override(bad), UsageError) << bad;
  std::vector<PunctualLight> lights = p->frame->lights;
  try {
    apply_light_overrides(lights, {parse_light_override("moon:intensity=1")}, "room.gltf");
    FAIL() << "an unknown light was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.fact()).find("sun"), std::string::npos) << e.fact();
    EXPECT_NE(std::string(e.fact()).find("fill_light"), std::string::npos) << e.fact();
  }
  EXPECT_THROW(apply_light_overrides(lights, {parse_light_override("sun:position=0,1,0")}, "room.gltf"), InputError);
  apply_light_overrides(lights, {parse_light_override("fill_light:intensity=0")}, "room.gltf");
  EXPECT_EQ(lights[fill].intensity, 0.0f);
}

// The emitters' direct light is traced by a Relighter's first frame and kept; a later frame under other punctual
// lights must give the bytes a fresh Relighter gives under those lights, and the emitters' part must be there.
TEST(Relight, KeptEmitterLightGivesAFreshRelightersBytesUnderNewLights) {
  auto p = build(scene_file("stairs"), 512, 16, 12, 64);
  ASSERT_FALSE(p->frame->emitters.empty());
  ASSERT_FALSE(p->frame->lights.empty());
  RelightOptions o;
  o.bounces = 2;
  o.gather_samples = 4;
  o.view_samples = 20;  // more than one packet of shadow rays
  auto same = [](const std::vector<glm::vec3>& a, const std::vector<glm::vec3>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(glm::vec3)) == 0;
  };
  std::vector<PunctualLight> base = p->frame->lights;
  Relighter kept(*p->frame, p->gather, p->views, p->rows, nullptr, o);
  RelightImage first = kept.relight();
  for (float scale : {0.0f, 3.0f}) {
    p->frame->lights = base;
    p->frame->lights[0].intensity *= scale;
    RelightImage later = kept.relight();
    Relighter fresh_relighter(*p->frame, p->gather, p->views, p->rows, nullptr, o);
    RelightImage fresh = fresh_relighter.relight();
    EXPECT_TRUE(same(later.direct, fresh.direct)) << scale;
    EXPECT_TRUE(same(later.gather_radiance, fresh.gather_radiance)) << scale;
    EXPECT_TRUE(same(later.edited_indirect, fresh.edited_indirect)) << scale;
    if (scale == 0.0f) {
      EXPECT_GT(mean3(later.direct), 0.0);  // the emitter alone still lights the stairs
    }
    EXPECT_NE(mean3(later.direct), mean3(first.direct)) << scale;
  }
  p->frame->lights = base;
  EXPECT_TRUE(same(kept.relight().direct, first.direct));
}

// F written by one run and read by the next gives the same frame, bit for bit; a file made for another key is not
// used, and a damaged one is refused naming it.
TEST(Relight, CachedGatherTransferGivesTheComputedFramesBytes) {
  auto p = build(scene_file("cornell"), 256, 8, 6, 32);
  fs::path dir = fs::temp_directory_path() / ("icheat_bounce_cache_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::string cache = (dir / "f.gtransfer").string();
  RelightOptions o;
  o.bounces = 3;
  o.gather_samples = 2;
  o.view_samples = 2;
  RelightImage computed = Relighter(*p->frame, p->gather, p->views, p->rows, nullptr, o).relight();
  o.bounce_cache = cache;
  o.bounce_cache_key = {{"case", 1}};
  Relighter writer(*p->frame, p->gather, p->views, p->rows, nullptr, o);
  ASSERT_TRUE(fs::exists(cache));
  EXPECT_GT(writer.transfer_seconds(), 0.0);
  Relighter reader(*p->frame, p->gather, p->views, p->rows, nullptr, o);
  EXPECT_EQ(reader.transfer_seconds(), 0.0);  // read, not computed
  RelightImage read = reader.relight();
  ASSERT_EQ(read.edited_indirect.size(), computed.edited_indirect.size());
  EXPECT_EQ(std::memcmp(read.edited_indirect.data(), computed.edited_indirect.data(),
                        computed.edited_indirect.size() * sizeof(glm::vec3)), 0);
  EXPECT_EQ(read.bounces, computed.bounces);
  EXPECT_FALSE(read_gather_transfer_file(cache, {{"case", 2}}));
  EXPECT_FALSE(read_gather_transfer_file((dir / "none").string(), {{"case", 1}}));
  {
    std::fstream f(cache, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-8, std::ios::end);
    f.put('\x5a');
  }
  try {
    read_gather_transfer_file(cache, {{"case", 1}});
    FAIL() << "a damaged file was read";
  } catch (const InputError& e) {
    EXPECT_NE(e.describe().find("f.gtransfer"), std::string::npos) << e.describe();
  }
  fs::remove_all(dir);
}

// The area-light samples of one call trace their shadow rays as packets; the estimate must be the one that tracing
// each ray alone (SceneFrame::visible) and summing in sample order gives.
TEST(DirectLighting, PacketedEmitterRaysEqualOneRayAtATime) {
  auto p = build(scene_file("stairs"), 64, 24, 18, 16);
  const SceneFrame& f = *p->frame;
  DirectOptions o;
  o.emitter_samples = 37;  // two full packets and a partial one
  o.include_punctual = false;
  std::size_t shadowed = 0, lit = 0;
  for (std::size_t i = 0; i < p->views.samples.size(); ++i) {
    ShadingPoint sp = make_shading_point(f, p->views.samples[i].surface, p->views.samples[i].wo);
    Rng a(5, i), b(5, i);
    glm::vec3 packeted = direct_lighting(f, sp, a, o);
    glm::vec3 sum(0.0f);
    for (int k = 0; k < o.emitter_samples; ++k) {
      float u_pick = (float(k) + b.next_float()) / float(o.emitter_samples);
      float u1 = b.next_float(), u2 = b.next_float();
      EmitterSample s = sample_emitter(f, u_pick, u1, u2);
      glm::vec3 d = s.position - sp.surface.position;
      float r2 = glm::dot(d, d);
      if (!(r2 > 0)) continue;
      glm::vec3 wi = d / std::sqrt(r2);
      float cos_e = -glm::dot(s.normal, wi);
      if (glm::dot(sp.ng, wi) <= 0) continue;
      if (cos_e <= 0 && !f.emitters[s.emitter].double_sided) continue;
      if (!f.visible(sp.surface.position, sp.ng, s.position, s.normal)) {
        ++shadowed;
        continue;
      }
      ++lit;
      glm::vec3 reflect = sp.bsdf.eval(sp.n, sp.wo, wi) * std::max(0.0f, glm::dot(sp.n, wi));
      sum += reflect * s.radiance * (std::abs(cos_e) / (r2 * s.pdf_area));
    }
    glm::vec3 one_at_a_time = glm::vec3(0.0f) + sum / float(o.emitter_samples);
    EXPECT_EQ(std::memcmp(&packeted, &one_at_a_time, sizeof(glm::vec3)), 0) << i;
  }
  EXPECT_GT(shadowed, 0u);  // both outcomes are exercised
  EXPECT_GT(lit, 0u);
}

TEST(RelightTool, WritesThePreviewAndRefusesMismatchedInputs) {
  test::TempDir dir;
  std::string scene = scene_file("room");
  auto ok = [](const test::RunResult& r) { return r.exit_code == 0 ? std::string() : r.err; };
  ASSERT_EQ(ok(test::run_tool("precompute-transport",
                              {"--make-gather", scene, "--gather", "512", "-o", dir / "shot.gather", "--quiet"})),
            "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {"--make-gather", scene, "--gather", "512", "--seed", "2", "-o",
                                                       dir / "other.gather", "--quiet"})),
            "");
  ASSERT_EQ(ok(test::run_tool("precompute-transport", {scene, dir / "shot.gather", "--res", "24x18", "--keep", "64",
                                                       "-o", dir / "f0000.transport", "--quiet"})),
            "");
  std::vector<std::string> inputs = {scene, dir / "shot.gather", dir / "f0000.transport"};
  auto with = [&](std::vector<std::string> extra, std::vector<std::string> in = {}) {
    auto args = in.empty() ? inputs : in;
    args.insert(args.end(), extra.begin(), extra.end());
    return args;
  };
  auto r = test::run_tool("relight", with({"-o", dir / "p.exr", "--png", dir / "p.png", "--json", "--quiet",
                                           "--light", "sun:intensity=4", "--sweep", "3", "--sweep-out", dir / "sweep"}));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(dir / "p.exr"));
  EXPECT_TRUE(fs::exists(dir / "p.png"));
  for (const char* f : {"f0000.exr", "f0001.exr", "f0002.exr"}) EXPECT_TRUE(fs::exists(dir / "sweep/" + f)) << f;
  auto summary = nlohmann::json::parse(r.out);
  // --keep 64: every row holds at most 64 coefficients. The rates are machine figures: present and numbers (a
  // non-finite value would be written as null).
  EXPECT_GT(summary["coefficients_per_row"].get<double>(), 32.0);
  EXPECT_LE(summary["coefficients_per_row"].get<double>(), 64.0);
  EXPECT_TRUE(summary["product"]["bytes_per_second"].is_number());
  EXPECT_TRUE(summary["sweep"]["frames_per_second"].is_number());
  EXPECT_EQ(summary["sweep"]["light"], "sun");
  // Every layer is there; without an edit the edited layer is the unedited one.
  RgbImage beauty = read_exr_rgb(dir / "p.exr"), indirect = read_exr_rgb(dir / "p.exr", "indirect"),
           edited = read_exr_rgb(dir / "p.exr", "edited_indirect"), direct = read_exr_rgb(dir / "p.exr", "direct");
  EXPECT_EQ(beauty.width, 24);
  EXPECT_EQ(indirect.pixels, edited.pixels);
  double mean_beauty = 0;
  for (auto& v : beauty.pixels) mean_beauty += v.x;
  EXPECT_GT(mean_beauty, 0.0);

  // The same bytes for any thread count (DESIGN §7): the same command line, so the same metadata, twice.
  {
    auto one = test::run_tool("relight", with({"-o", dir / "t.exr", "--threads", "1", "--quiet"}));
    ASSERT_EQ(one.exit_code, 0) << one.err;
    std::string bytes = test::read_text(dir / "t.exr");
    auto two = test::run_tool("relight", with({"-o", dir / "t.exr", "--threads", "2", "--quiet"}));
    ASSERT_EQ(two.exit_code, 0) << two.err;
    EXPECT_FALSE(bytes.empty());
    EXPECT_EQ(bytes, test::read_text(dir / "t.exr"));
  }

  // An edit for this transport applies; one whose header names another transport is refused. Files of toolchains
  // before content hashes record the legacy "<input>_file_hash", XXH3 of the whole file: still matched, and refused
  // when it names another file.
  {
    auto t = Container::open(dir / "f0000.transport", "transport");
    EditData e;
    e.view_count = t.header_field("view_count").get<std::size_t>();
    e.gather_count = 512;
    e.haar_size = 512;
    e.width = 24;
    e.height = 18;
    e.view_scale.assign(e.view_count, glm::vec3(2.0f));
    e.header[content_hash_key("transport")] = content_hash_hex(t);
    e.header[content_hash_key("gather")] = content_hash_hex(Container::open(dir / "shot.gather", "gather"));
    write_edit_file(dir / "double.edit", e);
    e.header[content_hash_key("transport")] = "0123456789abcdef";
    write_edit_file(dir / "stale.edit", e);
    e.header.erase(content_hash_key("transport"));
    e.header.erase(content_hash_key("gather"));
    e.header["transport_file_hash"] = hex64(hash_file(dir / "f0000.transport"));
    e.header["gather_file_hash"] = hex64(hash_file(dir / "shot.gather"));
    write_edit_file(dir / "legacy.edit", e);
    e.header["gather_file_hash"] = hex64(hash_file(dir / "other.gather"));
    write_edit_file(dir / "legacy_stale.edit", e);
  }
  auto legacy_run = test::run_tool("relight", with({"--edit", dir / "legacy.edit", "-o", dir / "l.exr", "--quiet"}));
  ASSERT_EQ(legacy_run.exit_code, 0) << legacy_run.err;
  auto edited_run = test::run_tool("relight", with({"--edit", dir / "double.edit", "-o", dir / "e.exr", "--quiet"}));
  ASSERT_EQ(edited_run.exit_code, 0) << edited_run.err;
  RgbImage doubled = read_exr_rgb(dir / "e.exr", "edited_indirect"), base = read_exr_rgb(dir / "e.exr", "indirect");
  for (std::size_t k = 0; k < base.pixels.size(); ++k)
    EXPECT_NEAR(doubled.pixels[k].x, 2.0f * base.pixels[k].x, 1e-6f + 1e-6f * base.pixels[k].x);

  // Mismatches: exit 3, the file and the fact named, nothing written.
  test::TempDir empty;
  struct Case {
    std::vector<std::string> args;
    int code;
    std::string fact;
  };
  std::vector<Case> cases = {
      {with({"-o", empty / "x.exr"}, {scene, dir / "other.gather", dir / "f0000.transport"}), 3,
       dir / "f0000.transport" + ": was made with another gather set"},
      {with({"-o", empty / "x.exr"}, {scene_file("cornell"), dir / "shot.gather", dir / "f0000.transport"}), 3,
       dir / "shot.gather" + ": was made from another scene"},
      {with({"--edit", dir / "stale.edit", "-o", empty / "x.exr"}), 3,
       dir / "stale.edit" + ": was made for another transport"},
      {with({"--edit", dir / "legacy_stale.edit", "-o", empty / "x.exr"}), 3,
       dir / "legacy_stale.edit" + ": was made for another gather set (gather_file_hash"},
      {with({"--light", "moon:intensity=2", "-o", empty / "x.exr"}), 3, "no punctual light 'moon' (its lights: sun"},
      {with({"--light", "sun:intensity=bright", "-o", empty / "x.exr"}), 2, "--light 'sun:intensity=bright'"},
      {with({"--sweep", "2", "--sweep-light", "moon", "--sweep-out", empty / "s"}), 3, "no punctual light 'moon'"},
  };
  for (const auto& c : cases) {
    auto run = test::run_tool("relight", c.args);
    EXPECT_EQ(run.exit_code, c.code) << run.err;
    EXPECT_EQ(run.err.rfind("relight: error: ", 0), 0u) << run.err;
    EXPECT_NE(run.err.find(c.fact), std::string::npos) << run.err;
    EXPECT_TRUE(empty.entries().empty()) << "a failing relight left output behind: " << run.err;
  }
}
