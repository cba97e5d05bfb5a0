// Edits: identity, algebra, operation definitions, stability, compression error and the
// command-line failure modes of apply-edit and compress-edits.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>

#include "core/error.h"
#include "edit/apply.h"
#include "edit/compress.h"
#include "edit/spec.h"
#include "edit/selection.h"
#include "image/image.h"
#include "image/image_compare.h"
#include "io/container.h"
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

struct Shot : test::Shot {
  std::vector<glm::vec3> b;
};

Shot& cornell() {
  static Shot* shot = [] {
    auto* s = new Shot;
    test::load_shot(*s, scene_file("cornell"), 1024, 32, 24, 5);
    s->b = gather_direct_radiance(*s->frame, s->gather, 16, 9);
    return s;
  }();
  return *shot;
}

EditData apply_text(const std::string& json, ApplyReport* report_out = nullptr, std::vector<glm::vec3>* b = nullptr,
                    const std::string& path = "test.json") {
  Shot& s = cornell();
  EditSpec spec = parse_edit_spec_text(json, path);
  ApplyInputs in{s.asset, *s.frame, s.camera, s.gather, s.views, b ? *b : s.b, path, read_image};
  ApplyReport report;
  EditData e = apply_edit_spec(spec, in, report);
  if (report_out) *report_out = report;
  return e;
}

std::string one_edit(const std::string& view, const std::string& gather, const std::string& op) {
  return R"({"edits": [{"view": )" + view + R"(, "gather": )" + gather + R"(, "op": )" + op + "}]}";
}

// Edited indirect per view sample from dense transport rows: s^v∘Σ(T + D∘T + O)∘B' + o^v.
std::vector<glm::dvec3> edited_image(const EditData& e) {
  Shot& s = cornell();
  std::vector<glm::dvec3> out(s.views.samples.size());
  for (std::size_t i = 0; i < s.views.samples.size(); ++i)
    out[i] = edited_indirect_reference(e, i, transport_row_dense(*s.frame, s.views.samples[i], s.gather), s.b);
  return out;
}

// T(i,j) of every stored entry of a sample-domain edit, RGB interleaved like its values: D is a don't-care where
// a channel's T is 0, and apply-edit chooses it there (smooth rows), so assertions on D skip those channels.
std::vector<double> entry_transport(const EditData& e) {
  Shot& s = cornell();
  std::vector<double> t(e.d.value.size());
  for (std::size_t r = 0; r < e.rows.size(); ++r) {
    auto row = transport_row_dense(*s.frame, s.views.samples[e.rows[r]], s.gather);
    for (std::uint64_t q = e.d.offset[r]; q < e.d.offset[r + 1]; ++q)
      for (int c = 0; c < 3; ++c) t[3 * q + std::size_t(c)] = row[e.d.index[q]][c];
  }
  return t;
}

double relative_l2(const std::vector<glm::dvec3>& a, const std::vector<glm::dvec3>& ref) {
  double num = 0, den = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    glm::dvec3 d = a[i] - ref[i];
    num += glm::dot(d, d);
    den += glm::dot(ref[i], ref[i]);
  }
  return std::sqrt(num / den);
}

}  // namespace

TEST(EditSpec, IdentityOperationsProduceNoRows) {
  for (const char* op : {R"({"type": "scale", "rgb": 1})", R"({"type": "hsv", "hue": 0})", R"({"type": "falloff", "exponent": 2})",
                         R"({"type": "add_unoccluded", "fraction": 0})", R"({"type": "gamma", "gamma": 1})",
                         R"({"type": "directional", "direction": [0,1,0], "scale": 1})",
                         R"({"type": "gather_vector", "albedo_scale": 1})", R"({"type": "view_vector", "offset": 0})"}) {
    EditData e = apply_text(one_edit("\"all\"", "\"all\"", op));
    EXPECT_TRUE(e.identity()) << op;
  }
}

TEST(EditAlgebra, ScaleThenScaleIsTheProductAndWeightsBlend) {
  EditData a = apply_text(one_edit(R"({"objects": ["box"]})", R"({"objects": ["blue_wall"]})", R"({"type": "scale", "rgb": 2})"));
  std::string two = R"({"edits": [
    {"view": {"objects": ["box"]}, "gather": {"objects": ["blue_wall"]}, "op": {"type": "scale", "rgb": 2}},
    {"view": {"objects": ["box"]}, "gather": {"objects": ["blue_wall"]}, "op": {"type": "scale", "rgb": 3}}]})";
  EditData ab = apply_text(two);
  ASSERT_GT(a.d.index.size(), 100u);
  ASSERT_EQ(a.d.index, ab.d.index);
  std::vector<double> t = entry_transport(a);
  for (std::size_t k = 0; k < a.d.value.size(); ++k) {
    if (t[k] == 0.0) continue;
    EXPECT_NEAR(a.d.value[k], 1.0f, 1e-6f);
    EXPECT_NEAR(ab.d.value[k], 5.0f, 1e-5f);  // S = 3·2 = 6, D = S − 1
  }
  // The stored composition equals sequential application: hsv then scale 3 stores
  // S = 3·S_hsv and O = 3·O_hsv on every pair.
  std::string hsv = R"({"type": "hsv", "hue": 40, "saturation": 1.5})";
  EditData h = apply_text(one_edit(R"({"objects": ["box"]})", R"({"objects": ["blue_wall"]})", hsv));
  EditData h3 = apply_text(R"({"edits": [{"view": {"objects": ["box"]}, "gather": {"objects": ["blue_wall"]}, "op": )" + hsv +
                           R"(}, {"view": {"objects": ["box"]}, "gather": {"objects": ["blue_wall"]}, "op": {"type": "scale", "rgb": 3}}]})");
  ASSERT_EQ(h.d.index, h3.d.index);
  ASSERT_EQ(h.o.offset, h3.o.offset);  // O rows are stored where some offset is nonzero: the same rows in both
  ASSERT_EQ(h.o.index, h3.o.index);
  std::vector<double> th = entry_transport(h);
  for (std::size_t k = 0; k < h.d.value.size(); ++k)
    if (th[k] != 0.0) {
      EXPECT_NEAR(h3.d.value[k] + 1.0f, 3.0f * (h.d.value[k] + 1.0f), 1e-4f * (1 + std::abs(h3.d.value[k])));
    }
  for (std::size_t k = 0; k < h.o.value.size(); ++k)
    EXPECT_NEAR(h3.o.value[k], 3.0f * h.o.value[k], 1e-4f * (1 + std::abs(h3.o.value[k])));
  // Offsets compose as O = S2·O1 + O2: add_unoccluded gives shadowed pairs (T = 0) an offset, a scale after it
  // multiplies that offset. Such pairs must exist, or the loop below checks nothing.
  std::string add = R"({"type": "add_unoccluded", "fraction": 0.5})";
  EditData u = apply_text(one_edit(R"("all")", R"("all")", add));
  EditData u3 = apply_text(R"({"edits": [{"op": )" + add + R"(}, {"op": {"type": "scale", "rgb": 3}}]})");
  ASSERT_EQ(u.rows, u3.rows);
  std::size_t offsets = 0, wrong = 0;
  for (std::size_t r = 0; r < u.rows.size(); ++r) {
    std::map<std::uint32_t, glm::vec3> scaled;  // j -> O of the composed edit
    for (std::uint64_t q = u3.o.offset[r]; q < u3.o.offset[r + 1]; ++q)
      scaled[u3.o.index[q]] = glm::vec3(u3.o.value[3 * q], u3.o.value[3 * q + 1], u3.o.value[3 * q + 2]);
    for (std::uint64_t q = u.o.offset[r]; q < u.o.offset[r + 1]; ++q) {
      glm::vec3 o1(u.o.value[3 * q], u.o.value[3 * q + 1], u.o.value[3 * q + 2]);
      if (o1 == glm::vec3(0.0f)) continue;
      ++offsets;
      auto it = scaled.find(u.o.index[q]);
      ASSERT_NE(it, scaled.end()) << "row " << u.rows[r] << " gather sample " << u.o.index[q];
      for (int c = 0; c < 3; ++c)
        if (std::abs(it->second[c] - 3.0f * o1[c]) > 1e-5f * std::abs(3.0f * o1[c]) + 1e-30f) {
          if (wrong++ == 0) ADD_FAILURE() << "row " << u.rows[r] << " gather sample " << u.o.index[q] << ": O = " << it->second[c] << ", want 3 * " << o1[c];
        }
    }
  }
  EXPECT_EQ(wrong, 0u);
  EXPECT_GT(offsets, 100u);
  // Weight 0 (a region far away) is the identity; weight 1 is the operation.
  EditData far = apply_text(one_edit(R"({"sphere": {"center": [100, 100, 100], "radius": 1, "falloff": 1}})", "\"all\"",
                                     R"({"type": "scale", "rgb": 2})"));
  EXPECT_TRUE(far.identity());
  // A soft region: D = w·(2 − 1) with w the smoothstep weight, strictly between 0 and 1 somewhere.
  EditData soft = apply_text(one_edit(R"({"sphere": {"center": [0, 1, 0], "radius": 0.3, "falloff": 1.5}})", "\"all\"",
                                      R"({"type": "scale", "rgb": 2})"));
  bool partial = false;
  for (float d : soft.d.value) {
    EXPECT_GE(d, -1e-6f);
    EXPECT_LE(d, 1.0f + 1e-6f);
    partial = partial || (d > 0.01f && d < 0.99f);
  }
  EXPECT_TRUE(partial);
}

TEST(EditOperations, FalloffChangesTheDistanceExponent) {
  Shot& s = cornell();
  float k = 0.5f, r_ref = 0.3f;
  EditData e = apply_text(one_edit(R"({"objects": ["cone", "box"]})", R"({"objects": ["sphere"]})",
                                   R"({"type": "falloff", "exponent": 0.5, "reference_distance": 0.3})"));
  ASSERT_FALSE(e.rows.empty());
  std::vector<double> t = entry_transport(e);
  int checked = 0;
  for (std::size_t r = 0; r < e.rows.size(); ++r) {
    glm::vec3 x = s.views.samples[e.rows[r]].surface.position;
    for (std::uint64_t q = e.d.offset[r]; q < e.d.offset[r + 1]; ++q) {
      std::uint32_t j = e.d.index[q];
      double dist = glm::length(s.gather.position[j] - x);
      if (dist < s.gather.r_min || t[3 * q] == 0.0) continue;
      double expected = std::pow(dist / r_ref, 2.0 - k);
      EXPECT_NEAR(e.d.value[3 * q] + 1.0, expected, 1e-4 * expected);
      ++checked;
    }
  }
  EXPECT_GT(checked, 100);
}

TEST(EditOperations, HueEditMatchesTheOperationOnTransportedLight) {
  // The edited transported light T'∘B of every representable pair equals hsv(T∘B).
  Shot& s = cornell();
  EditData e = apply_text(one_edit(R"({"objects": ["box"]})", R"({"objects": ["blue_wall"]})",
                                   R"({"type": "hsv", "hue": -100, "saturation": 1.2, "value": 1.5})"));
  ASSERT_FALSE(e.rows.empty());
  int checked = 0;
  for (std::size_t r = 0; r < e.rows.size(); r += 7) {
    auto row = transport_row_dense(*s.frame, s.views.samples[e.rows[r]], s.gather);
    // A raw edit's O row is empty (all offsets 0) or on D's entries.
    bool offsets = e.o.offset[r + 1] > e.o.offset[r];
    if (offsets) {
      ASSERT_EQ(e.o.offset[r + 1] - e.o.offset[r], e.d.offset[r + 1] - e.d.offset[r]);
    }
    for (std::uint64_t q = e.d.offset[r]; q < e.d.offset[r + 1]; ++q) {
      std::uint32_t j = e.d.index[q];
      glm::dvec3 bj(s.b[j]), tex1 = row[j] * bj, wanted = adjust_hsv(tex1, -100, 1.2, 1.5);
      glm::dvec3 d(e.d.value[3 * q], e.d.value[3 * q + 1], e.d.value[3 * q + 2]), o(0.0);
      if (offsets) {
        std::uint64_t p = e.o.offset[r] + (q - e.d.offset[r]);
        ASSERT_EQ(e.o.index[p], j);
        o = glm::dvec3(e.o.value[3 * p], e.o.value[3 * p + 1], e.o.value[3 * p + 2]);
      }
      glm::dvec3 got = (row[j] * (1.0 + d) + o) * bj;
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], wanted[c], 1e-4 * (std::abs(wanted[c]) + 1e-3 * glm::length(tex1)));
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
}

// A lighting-dependent edit sees the light after the gather vectors of the spec's earlier edits (DESIGN §4): after
// a gather vector that recolours the blue wall's light, the hue edit of its bleeding gives hsv(T∘B'), B' the light
// relight applies the edit to, on every pair and so in every edited view sample's sum.
TEST(EditOperations, HueEditAfterAGatherVectorActsOnTheEditedLight) {
  Shot& s = cornell();
  int box = s.asset.find_node("box"), blue_wall = s.asset.find_node("blue_wall");
  ASSERT_GE(box, 0);
  ASSERT_GE(blue_wall, 0);
  std::string spec = R"({"edits": [
    {"gather": {"objects": ["blue_wall"]}, "op": {"type": "gather_vector", "albedo_scale": [2.0, 0.5, 1.0], "emission_offset": [0.0, 0.02, 0.0]}},
    {"view": {"objects": ["box"]}, "gather": {"objects": ["blue_wall"]}, "op": {"type": "hsv", "hue": -100, "saturation": 1.2, "value": 1.5}}]})";
  ApplyReport report;
  EditData e = apply_text(spec, &report);
  ASSERT_FALSE(e.rows.empty());
  ASSERT_EQ(e.gather_scale.size(), s.gather.size());
  EXPECT_EQ(report.unrepresentable_pairs, 0u);
  std::size_t checked = 0, recoloured = 0;
  for (std::size_t i = 0; i < s.views.samples.size(); ++i) {
    if (s.views.samples[i].surface.node != box) continue;
    auto row = transport_row_dense(*s.frame, s.views.samples[i], s.gather);
    glm::dvec3 wanted(0.0), unedited(0.0);
    for (std::size_t j = 0; j < s.gather.size(); ++j) {
      glm::dvec3 light = glm::dvec3(s.b[j]) * glm::dvec3(e.gather_scale[j]) + glm::dvec3(e.gather_offset[j]);
      glm::dvec3 tex = row[j] * light;
      wanted += s.gather.node[j] == blue_wall ? adjust_hsv(tex, -100, 1.2, 1.5) : tex;
      unedited += tex;
    }
    glm::dvec3 got = edited_indirect_reference(e, i, row, s.b);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], wanted[c], 1e-4 * glm::length(wanted)) << "view sample " << i;
    recoloured += glm::length(wanted - unedited) > 1e-2 * glm::length(unedited);
    ++checked;
  }
  EXPECT_GT(checked, 20u);
  EXPECT_GT(recoloured, checked / 4);  // the hue edit changes these sums: the comparison can fail
}

TEST(EditStability, TinyAndHugeLightBlackChannelsAndFullMasks) {
  Shot& s = cornell();
  std::string spec = one_edit(R"({"objects": ["box"]})", R"({"objects": ["blue_wall"]})", R"({"type": "hsv", "hue": 120})");
  EditData base = apply_text(spec);
  for (double level : {1e-30, 1e30}) {
    std::vector<glm::vec3> b = s.b;
    for (auto& x : b) x = glm::vec3(glm::dvec3(x) * level);
    ApplyReport report;
    EditData e = apply_text(spec, &report, &b);
    for (float x : e.d.value) ASSERT_TRUE(std::isfinite(x)) << level;
    for (float x : e.o.value) ASSERT_TRUE(std::isfinite(x)) << level;
    // The derivation is relative, so the edit is the same at any light level, except for
    // gather samples whose B falls below float range at 1e-30 (denormals): compare the
    // pairs both edits store, and require nearly all of them to be shared.
    ASSERT_EQ(e.rows, base.rows) << level;
    std::size_t shared = 0;
    for (std::size_t r = 0; r < e.rows.size(); ++r) {
      std::uint64_t a = e.d.offset[r], b0 = base.d.offset[r];
      while (a < e.d.offset[r + 1] && b0 < base.d.offset[r + 1]) {
        if (e.d.index[a] < base.d.index[b0]) { ++a; continue; }
        if (e.d.index[a] > base.d.index[b0]) { ++b0; continue; }
        for (int c = 0; c < 3; ++c)
          EXPECT_NEAR(e.d.value[3 * a + c], base.d.value[3 * b0 + c], 1e-3f * (1 + std::abs(base.d.value[3 * b0 + c])));
        ++shared, ++a, ++b0;
      }
    }
    EXPECT_GE(double(shared), 0.97 * double(base.d.index.size())) << level;
  }
  // A black source channel: light with no red cannot be turned red by any per-channel
  // scale or offset; it is left undone and reported, never NaN.
  std::vector<glm::vec3> blue_only = s.b;
  for (auto& x : blue_only) x = glm::vec3(0.0f, 0.0f, x.z);
  ApplyReport report;
  EditData e = apply_text(spec, &report, &blue_only);
  EXPECT_GT(report.unrepresentable_pairs, 0u);
  EXPECT_GT(report.to_json()["unrepresentable_fraction"].get<double>(), 0.1);
  EXPECT_FALSE(report.worst_pixels.empty());
  for (float x : e.d.value) ASSERT_TRUE(std::isfinite(x));
  for (float x : e.o.value) ASSERT_TRUE(std::isfinite(x));
  // Masks of all 0 and all 1.
  test::TempDir dir;
  auto write_mask = [&](const std::string& name, unsigned char v) {
    // A 32x24 8-bit grey PGM read by OpenImageIO.
    std::ofstream f(dir / name, std::ios::binary);
    f << "P5\n32 24\n255\n";
    for (int k = 0; k < 32 * 24; ++k) f.put(char(v));
    return dir / name;
  };
  std::string zero = write_mask("zero.pgm", 0), one = write_mask("one.pgm", 255);
  EXPECT_TRUE(apply_text(one_edit(R"({"mask": ")" + zero + "\"}", "\"all\"", R"({"type": "scale", "rgb": 2})")).identity());
  EditData all = apply_text(one_edit(R"({"mask": ")" + one + "\"}", "\"all\"", R"({"type": "scale", "rgb": 2})"));
  // Every row with any transport is edited (rows that receive nothing have nothing to scale).
  std::size_t receiving = 0;
  for (const auto& v : s.views.samples) {
    auto row = transport_row_dense(*s.frame, v, s.gather);
    receiving += std::any_of(row.begin(), row.end(), [](const glm::dvec3& t) { return t != glm::dvec3(0.0); });
  }
  EXPECT_EQ(all.rows.size(), receiving);
  // D = 1 (S = 2), or 0 on channels whose transport is below 1e-6 of the row's largest; where T = 0 it is a
  // don't-care chosen between those.
  std::vector<double> t = entry_transport(all);
  std::size_t ones = 0, transporting = 0;
  for (std::size_t k = 0; k < all.d.value.size(); ++k) {
    float d = all.d.value[k];
    if (t[k] == 0.0) {
      EXPECT_TRUE(d >= 0.0f && d <= 1.0f) << d;
      continue;
    }
    EXPECT_TRUE(d == 1.0f || d == 0.0f) << d;
    ones += d == 1.0f;
    ++transporting;
  }
  EXPECT_GE(double(ones), 0.95 * double(transporting));
}

// read_edit_file checks every row of a raw edit (borrowed from the mapping, in one parallel pass) and names the
// first bad one; a good file's rows are borrowed, not copied, and equal what was written.
TEST(EditFile, RawRowsAreBorrowedAndTheFirstBadRowIsNamed) {
  test::TempDir dir;
  EditData e;
  e.view_count = 400;
  e.gather_count = 64;
  e.haar_size = 64;
  e.width = 20;
  e.height = 20;
  for (std::uint32_t r = 0; r < 300; ++r) {  // enough rows for several parallel chunks
    e.rows.push_back(r);
    e.pixels.push_back(r);
    std::vector<std::uint32_t> index;
    std::vector<float> rgb;
    for (std::uint32_t j = r % 7; j < 64; j += 1 + r % 5) {
      index.push_back(j);
      rgb.insert(rgb.end(), {0.5f * float(j), -1.0f, float(r)});
    }
    e.d.append_row(index, rgb);
    e.o.append_row({}, {});
  }
  write_edit_file(dir / "good.edit", e);
  {
    Container f = Container::open(dir / "good.edit", "edit");
    EditData back = read_edit_file(f, "edit");
    EXPECT_TRUE(back.d.index.borrowed());
    EXPECT_TRUE(back.d.value.borrowed());
    EXPECT_EQ(back.d.index, e.d.index);
    EXPECT_EQ(back.d.value, e.d.value);
    EXPECT_EQ(back.d.offset, e.d.offset);
  }
  auto failure = [&](const EditData& bad, const std::string& name) {
    write_edit_file(dir / name, bad);
    try {
      Container f = Container::open(dir / name, "edit");
      read_edit_file(f, "edit");
    } catch (const InputError& error) {
      return std::string(error.what());
    }
    return std::string("no error");
  };
  auto with_row = [&](std::size_t row, std::vector<std::uint32_t> index, std::vector<float> rgb) {
    EditData bad = e;
    bad.d = SparseRgbRows{};
    for (std::size_t r = 0; r < e.rows.size(); ++r) {
      std::vector<std::uint32_t> idx(e.d.index.begin() + e.d.offset[r], e.d.index.begin() + e.d.offset[r + 1]);
      std::vector<float> val(e.d.value.begin() + 3 * e.d.offset[r], e.d.value.begin() + 3 * e.d.offset[r + 1]);
      if (r == row || r == row + 40) idx = index, val = rgb;  // a later bad row must not be the one named
      bad.d.append_row(idx, val);
    }
    return bad;
  };
  float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  EXPECT_NE(failure(with_row(217, {3, 9}, {1, 2, 3, 4, nan, 6}), "nan.edit").find("d_value holds a non-finite value in row 217"),
            std::string::npos);
  EXPECT_NE(failure(with_row(5, {3}, {1, -inf, 3}), "inf.edit").find("non-finite value in row 5"), std::string::npos);
  EXPECT_NE(failure(with_row(123, {9, 3}, {1, 2, 3, 4, 5, 6}), "order.edit").find("d_index is not ascending in row 123"),
            std::string::npos);
  EXPECT_NE(failure(with_row(250, {3, 3}, {1, 2, 3, 4, 5, 6}), "repeat.edit").find("not ascending in row 250"),
            std::string::npos);
  EXPECT_NE(failure(with_row(77, {3, 64}, {1, 2, 3, 4, 5, 6}), "range.edit").find("d_index 64 is out of range"),
            std::string::npos);
}

// Eq. 5: a matrix edit that is the same for every view sample is a gather vector, and one that is the same for
// every gather sample a view vector. apply-edit folds them (judged on pairs with T != 0: D on T = 0 is free), so
// the file holds no rows, and the edited image equals the one of the equivalent vector edit.
TEST(EditVectors, ConstantColumnsAndRowsBecomeVectors) {
  ApplyReport columns_report, rows_report;
  EditData columns = apply_text(one_edit(R"("all")", R"({"objects": ["blue_wall"]})", R"({"type": "scale", "rgb": 2})"),
                                &columns_report);
  EditData gather_vector =
      apply_text(one_edit(R"("all")", R"({"objects": ["blue_wall"]})", R"({"type": "gather_vector", "albedo_scale": 2})"));
  EXPECT_TRUE(columns.rows.empty());
  EXPECT_GT(columns_report.constant_columns, 0u);
  ASSERT_EQ(columns.gather_scale.size(), gather_vector.gather_scale.size());
  for (std::size_t j = 0; j < columns.gather_scale.size(); ++j)
    EXPECT_EQ(columns.gather_scale[j], gather_vector.gather_scale[j]) << "gather sample " << j;

  EditData rows = apply_text(one_edit(R"({"objects": ["cone"]})", R"("all")", R"({"type": "scale", "rgb": 3})"),
                             &rows_report);
  EditData view_vector =
      apply_text(one_edit(R"({"objects": ["cone"]})", R"("all")", R"({"type": "view_vector", "scale": 3})"));
  EXPECT_TRUE(rows.rows.empty());
  EXPECT_GT(rows_report.constant_rows, 0u);
  auto folded = edited_image(rows), vector = edited_image(view_vector), unedited = edited_image(EditData{});
  EXPECT_LT(relative_l2(folded, vector), 1e-6);
  EXPECT_GT(relative_l2(folded, unedited), 1e-2);  // the edit changes the image: the comparison can fail

  // A soft view selection varies down the columns: nothing folds, the rows stay.
  ApplyReport soft_report;
  EditData soft = apply_text(
      one_edit(R"({"sphere": {"center": [0, 1, 0], "radius": 0.5, "falloff": 0.5}})", R"({"objects": ["blue_wall"]})",
               R"({"type": "scale", "rgb": 2})"),
      &soft_report);
  EXPECT_EQ(soft_report.constant_columns, 0u);
}

TEST(EditCompression, EditedIndirectWithinOnePercentAtK100) {
  Shot& s = cornell();
  for (const char* name : {"fig2b_hue", "fig2c_falloff", "fig2d_bleeding"}) {
    std::string path = std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/edits/" + name + ".json";
    EditSpec spec = parse_edit_spec(path);
    ApplyInputs in{s.asset, *s.frame, s.camera, s.gather, s.views, s.b, path, read_image};
    ApplyReport report;
    EditData raw = apply_edit_spec(spec, in, report);
    ASSERT_FALSE(raw.rows.empty()) << name;
    nlohmann::json creport;
    EditCompressOptions options;
    options.keep = 100;
    EditData c = compress_edit(raw, options, creport);
    EditData back = decompress_edit(c);
    auto exact = edited_image(raw), compressed = edited_image(back);
    double err = relative_l2(compressed, exact);
    EXPECT_LE(err, 0.01) << name;
  }
}

// Where T = 0 (occluded or back-facing pairs) D is a don't-care: apply-edit fills it from the row's cared values
// instead of the hsv rule's S = 0 (D = −1). Such entries exist, none keeps D = −1, the edited image is unchanged
// (D∘T = 0), and a lossless compression needs fewer Haar coefficients than with D = −1 or D = 0 there.
TEST(EditCompression, DontCareScalesMakeRowsCheaper) {
  std::string path = std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/edits/fig2b_hue.json";
  Shot& s = cornell();
  ApplyInputs in{s.asset, *s.frame, s.camera, s.gather, s.views, s.b, path, read_image};
  ApplyReport report;
  EditData filled = apply_edit_spec(parse_edit_spec(path), in, report);
  std::vector<double> t = entry_transport(filled);
  EditData minus_one = filled, zero = filled;
  std::size_t dont_cares = 0, old_rule = 0;
  for (std::size_t q = 0; q < filled.d.index.size(); ++q) {
    if (t[3 * q] != 0.0 || t[3 * q + 1] != 0.0 || t[3 * q + 2] != 0.0) continue;
    ++dont_cares;
    old_rule += filled.d.value[3 * q] == -1.0f && filled.d.value[3 * q + 1] == -1.0f && filled.d.value[3 * q + 2] == -1.0f;
    for (int c = 0; c < 3; ++c) {
      minus_one.d.value.owned()[3 * q + std::size_t(c)] = -1.0f;
      zero.d.value.owned()[3 * q + std::size_t(c)] = 0.0f;
    }
  }
  ASSERT_GT(dont_cares, 100u);
  EXPECT_EQ(old_rule, 0u);
  auto exact = edited_image(filled);
  EXPECT_LT(relative_l2(edited_image(minus_one), exact), 1e-12);  // the choice changes nothing exactly
  // What compression spends: the Haar coefficients a lossless cedit keeps (K = 0 keeps every nonzero one).
  auto coefficients = [&](const EditData& raw) {
    nlohmann::json creport;
    EditCompressOptions options;
    options.keep = 0;
    EditData c = compress_edit(raw, options, creport);
    EXPECT_LT(relative_l2(edited_image(decompress_edit(c)), exact), 1e-4);  // lossless up to the half storage
    return c.d.index.size();
  };
  std::size_t c_filled = coefficients(filled), c_minus_one = coefficients(minus_one), c_zero = coefficients(zero);
  EXPECT_LT(c_filled, c_minus_one);
  EXPECT_LT(c_filled, c_zero);
}

// The cedit's half-float storage: what compress_edit keeps in memory is what the file holds (bit for bit, so a
// preview from memory and from the file agree), the file takes about half the bytes of float storage, and the
// rounding shows in the row errors and stays far below the culling's effect on the image.
TEST(EditCompression, HalfStorageRoundTripsExactlyAndReportsItsRounding) {
  Shot& s = cornell();
  std::string path = std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/edits/fig2b_hue.json";
  ApplyInputs in{s.asset, *s.frame, s.camera, s.gather, s.views, s.b, path, read_image};
  ApplyReport report;
  EditData raw = apply_edit_spec(parse_edit_spec(path), in, report);
  ASSERT_FALSE(raw.rows.empty());
  nlohmann::json unused;
  EditCompressOptions half_options, float_options;
  float_options.half_storage = false;
  EditData half = compress_edit(raw, half_options, unused), exact = compress_edit(raw, float_options, unused);
  fs::path dir = fs::temp_directory_path() / "icheat_half_storage";
  fs::create_directories(dir);
  write_edit_file((dir / "half.cedit").string(), half);
  write_edit_file((dir / "float.cedit").string(), exact);
  Container file = Container::open((dir / "half.cedit").string(), "cedit");
  EditData back = read_edit_file(file, "cedit");
  EXPECT_TRUE(back.half_storage);
  EXPECT_EQ(file.section("d_index").dtype, DType::U16);  // M = 1024
  for (auto [read, kept] : {std::pair{&back.d, &half.d}, std::pair{&back.o, &half.o}}) {
    ASSERT_EQ(read->index, kept->index);
    ASSERT_EQ(read->value.size(), kept->value.size());
    for (std::size_t k = 0; k < read->value.size(); ++k) ASSERT_EQ(read->value[k], kept->value[k]) << "value " << k;
  }
  double size_ratio = double(fs::file_size(dir / "half.cedit")) / double(fs::file_size(dir / "float.cedit"));
  EXPECT_LT(size_ratio, 0.6);
  double largest_rounding = 0;
  for (std::size_t k = 0; k < half.d.error.size(); ++k) {
    EXPECT_GE(half.d.error[k], exact.d.error[k] * (1 - 1e-6f)) << "row error " << k;
    largest_rounding = std::max(largest_rounding, double(half.d.error[k] - exact.d.error[k]));
  }
  EXPECT_LT(largest_rounding, 2e-3);
  double image = relative_l2(edited_image(decompress_edit(half)), edited_image(decompress_edit(exact)));
  EXPECT_LT(image, 1e-3);
  EXPECT_GT(image, 0.0);  // the rounding is real: the comparison can fail
  fs::remove_all(dir);
}

// compress_edit culls rows straight from their entries (RowCompressor::compress_sparse); each must be exactly what
// RowCompressor::compress gives on the row densified, as compress_edit did before, for every mode, and for an edit
// built in memory with scattered entries, an all-+0 row and a row of -0. Indices that do not ascend are refused.
TEST(EditCompression, RowsAreTheDenseCompressorsBitForBit) {
  Shot& s = cornell();
  std::vector<EditData> edits;
  for (const char* name : {"fig2b_hue", "fig2c_falloff"}) {
    std::string path = std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/edits/" + name + ".json";
    ApplyInputs in{s.asset, *s.frame, s.camera, s.gather, s.views, s.b, path, read_image};
    ApplyReport report;
    edits.push_back(apply_edit_spec(parse_edit_spec(path), in, report));
    ASSERT_FALSE(edits.back().rows.empty()) << name;
  }
  EditData odd = edits[0];
  odd.rows.clear();
  odd.pixels.clear();
  odd.d = SparseRgbRows{};
  odd.o = SparseRgbRows{};
  std::size_t m = odd.gather_count;
  auto add = [&](std::uint32_t row, std::vector<std::uint32_t> idx, std::vector<float> d, std::vector<float> o) {
    odd.rows.push_back(row);
    odd.pixels.push_back(row);
    odd.d.append_row(idx, d);
    odd.o.append_row(idx, o);
  };
  std::uint32_t last = std::uint32_t(m - 1);
  add(1, {3, 5, 9}, {7, 8, 9, 1, 2, 3, 0.5f, 0, -0.0f}, std::vector<float>(9, 0.0f));
  add(2, {0, 1, 2, last}, std::vector<float>(12, 0.0f), std::vector<float>(12, -0.0f));
  add(3, {2, 4, last}, {0.25f, -0.0f, 1, 0, 0, 0, 3, 2, 1}, {-0.0f, 1, 0, 0, 0, 0, 0, 0, -2});
  edits.push_back(odd);

  for (const EditData& raw : edits) {
    std::size_t mm = raw.gather_count;
    RowCompressor reference(mm, 3);
    std::vector<double> dense(3 * mm);
    for (std::size_t keep : {std::size_t{100}, std::size_t{0}, std::size_t{3}}) {
      for (double max_error : {-1.0, 0.05}) {
        EditCompressOptions options;
        options.keep = keep;
        options.max_error = max_error;
        options.half_storage = false;  // the culled values themselves (half storage rounds them afterwards)
        nlohmann::json report;
        EditData c = compress_edit(raw, options, report);
        ASSERT_EQ(c.rows.size(), raw.rows.size());  // no constant rows here
        CullOptions cull;
        cull.keep = keep;
        cull.max_error = max_error;
        for (std::size_t k = 0; k < c.rows.size(); ++k) {
          ASSERT_EQ(c.rows[k], raw.rows[k]);
          for (int which = 0; which < 2; ++which) {
            const SparseRgbRows& in = which ? raw.o : raw.d;
            const SparseRgbRows& got = which ? c.o : c.d;
            std::fill(dense.begin(), dense.end(), 0.0);
            for (std::uint64_t e = in.offset[k]; e < in.offset[k + 1]; ++e)
              for (std::size_t ch = 0; ch < 3; ++ch) dense[ch * mm + in.index[e]] = in.value[3 * e + ch];
            const double* rows[3] = {dense.data(), dense.data() + mm, dense.data() + 2 * mm};
            CulledRow expected;
            reference.compress(rows, cull, expected);
            std::vector<std::uint32_t> index(got.index.begin() + std::ptrdiff_t(got.offset[k]),
                                             got.index.begin() + std::ptrdiff_t(got.offset[k + 1]));
            ASSERT_EQ(index, expected.index) << "row " << k << (which ? " O" : " D");
            for (std::size_t v = 0; v < expected.value.size(); ++v)
              ASSERT_EQ(std::bit_cast<std::uint32_t>(got.value[3 * got.offset[k] + v]),
                        std::bit_cast<std::uint32_t>(expected.value[v]))
                  << "row " << k << " value " << v;
            for (int ch = 0; ch < 3; ++ch)
              EXPECT_EQ(got.error[3 * k + std::size_t(ch)], float(expected.stored_error[ch])) << "row " << k;
          }
        }
      }
    }
  }

  // A row whose indices repeat or descend is not an edit row: refused, not silently reordered.
  EditData unsorted = odd;
  unsorted.rows = {7};
  unsorted.pixels = {7};
  unsorted.d = SparseRgbRows{};
  unsorted.o = SparseRgbRows{};
  unsorted.d.append_row({5, 3, 9}, std::vector<float>(9, 1.0f));
  unsorted.o.append_row({}, {});
  nlohmann::json report;
  EXPECT_THROW(compress_edit(unsorted, EditCompressOptions{}, report), RuntimeError);
}

// Resampling a painted mask: a 2x box filter down is the mean of each 2x2 block (exact), a
// constant stays constant either way, enlarging interpolates between neighbours, and the
// mean is kept down and up.
TEST(MaskResampling, BoxFilterDownBilinearUp) {
  FloatImage a{4, 2, 1, {"Y"}, {0, 1, 2, 3, 4, 5, 6, 7}};
  FloatImage half = resample(a, 2, 1);
  ASSERT_EQ(half.pixels.size(), 2u);
  EXPECT_FLOAT_EQ(half.pixels[0], (0 + 1 + 4 + 5) / 4.0f);
  EXPECT_FLOAT_EQ(half.pixels[1], (2 + 3 + 6 + 7) / 4.0f);
  FloatImage third = resample(FloatImage{3, 1, 1, {"Y"}, {3, 6, 9}}, 1, 1);  // a non-integer factor: area weights
  EXPECT_FLOAT_EQ(third.pixels[0], 6.0f);
  FloatImage two = resample(FloatImage{3, 3, 1, {"Y"}, std::vector<float>(9, 0.25f)}, 2, 2);
  for (float v : two.pixels) EXPECT_FLOAT_EQ(v, 0.25f);
  FloatImage up = resample(FloatImage{2, 1, 1, {"Y"}, {0, 1}}, 4, 1);
  EXPECT_FLOAT_EQ(up.pixels[0], 0.0f);   // clamped at the outer centre
  EXPECT_FLOAT_EQ(up.pixels[1], 0.25f);  // centre 0.75 px into the left pixel's cell
  EXPECT_FLOAT_EQ(up.pixels[2], 0.75f);
  EXPECT_FLOAT_EQ(up.pixels[3], 1.0f);
  EXPECT_TRUE(same_aspect(FloatImage{320, 240, 1, {}, {}}, 160, 120));
  EXPECT_TRUE(same_aspect(FloatImage{1920, 1080, 1, {}, {}}, 1366, 768));
  EXPECT_FALSE(same_aspect(FloatImage{320, 240, 1, {}, {}}, 160, 160));
}

// fig2d's painted floor mask (320x240) applied to a 160x120 shot: the view weights are the
// 320x240 shot's weights box-filtered to 160x120 wherever the 2x2 block sees the floor, and
// their sums agree over the frame.
TEST(MaskResampling, Fig2dMaskAtHalfResolutionMatchesTheFullOne) {
  std::string path = std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/edits/fig2d_bleeding.json";
  EditSpec spec = parse_edit_spec(path);
  Shot& s = cornell();
  SelectionContext c{s.asset, *s.frame, s.camera, 0.0, path, read_image};
  ViewSet full = trace_view_samples(*s.frame, s.camera, 320, 240), half = trace_view_samples(*s.frame, s.camera, 160, 120);
  std::vector<float> wf = view_weights(spec.edits[0].view, c, full), wh = view_weights(spec.edits[0].view, c, half);
  std::vector<float> full_at(320 * 240, -1.0f);
  for (std::size_t i = 0; i < full.samples.size(); ++i) full_at[full.samples[i].pixel] = wf[i];
  std::size_t compared = 0, painted = 0;
  double sum_half = 0, sum_full = 0;
  for (std::size_t i = 0; i < half.samples.size(); ++i) {
    std::uint32_t p = half.samples[i].pixel, x = p % 160, y = p / 160;
    float block[4] = {full_at[(2 * y) * 320 + 2 * x], full_at[(2 * y) * 320 + 2 * x + 1],
                      full_at[(2 * y + 1) * 320 + 2 * x], full_at[(2 * y + 1) * 320 + 2 * x + 1]};
    if (std::min({block[0], block[1], block[2], block[3]}) < 0) continue;  // a pixel that sees nothing
    sum_half += wh[i];
    double mean = (block[0] + block[1] + block[2] + block[3]) / 4.0;
    sum_full += mean;
    // Compared where the block and the half-size sample are all selected or all not: at the floor's edge the
    // object selection cuts the mask at another pixel boundary.
    bool all_or_none = (block[0] > 0) == (wh[i] > 0) && (block[1] > 0) == (block[0] > 0) &&
                       (block[2] > 0) == (block[0] > 0) && (block[3] > 0) == (block[0] > 0);
    if (!all_or_none) continue;
    ++compared;
    painted += wh[i] > 0;
    ASSERT_NEAR(wh[i], mean, 1e-5) << "pixel " << x << "," << y;
  }
  EXPECT_GT(painted, 1000u);  // the mask selects a good part of the floor
  EXPECT_GT(compared, half.samples.size() * 9 / 10);
  EXPECT_NEAR(sum_half, sum_full, 0.01 * sum_full);
}

TEST(EditTools, BadInputsExitThreeWithFileAndLineAndWriteNothing) {
  test::TempDir dir;
  std::string scene = scene_file("cornell");
  auto run = [](std::vector<std::string> args) { return test::run_tool(args[0], {args.begin() + 1, args.end()}); };
  ASSERT_EQ(run({"precompute-transport", "--make-gather", scene, "--gather", "256", "-o", dir / "g.gather", "-q"}).exit_code, 0);
  ASSERT_EQ(run({"precompute-transport", "--make-gather", scene, "--gather", "300", "-o", dir / "g2.gather", "-q"}).exit_code, 0);
  ASSERT_EQ(run({"precompute-transport", scene, dir / "g.gather", "--res", "16x12", "-o", dir / "f.transport", "-q"}).exit_code, 0);
  auto spec = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return dir / name;
  };
  // A painted mask of another aspect ratio than the shot cannot be resampled to it.
  write_png(dir / "square.png", 10, 10, 1, std::vector<float>(100, 1.0f), 0.0f);
  struct Case {
    std::string spec_text, fragment;
  };
  std::vector<Case> cases = {
      {"{\"edits\": [\n  {\"op\": {\"type\": \"scale\"}\n  ,]}", ":3:"},  // malformed JSON: file:line:column
      {"{\"edits\": [\n {\"view\": {\"objects\": [\"no_such_thing\"]},\n  \"op\": {\"type\": \"scale\", \"rgb\": 2}}]}",
       "unknown object 'no_such_thing'"},
      {"{\"edits\": [\n {\"view\": {\"materials\": [\"unobtainium\"]},\n  \"op\": {\"type\": \"scale\", \"rgb\": 2}}]}",
       "unknown material 'unobtainium'"},
      {"{\"edits\": [{\"op\": {\"type\": \"falloff\",\n \"exponent\": 99}}]}", "out of range"},
      {"{\"edits\": [{\"op\": {\"type\": \"sharpen\"}}]}", "unknown operation 'sharpen'"},
      {"{\"edits\": [{\"view\": {\"mask\": \"" + (dir / "square.png") +
           "\"}, \"op\": {\"type\": \"scale\", \"rgb\": 2}}]}",
       "mask is 10x10, the shot's view samples are 16x12: another aspect ratio"},
  };
  for (std::size_t k = 0; k < cases.size(); ++k) {
    std::string path = spec("bad" + std::to_string(k) + ".json", cases[k].spec_text);
    auto r = run({"apply-edit", scene, dir / "g.gather", dir / "f.transport", path, "-o", dir / "out.edit"});
    EXPECT_EQ(r.exit_code, 3) << cases[k].spec_text << "\n" << r.err;
    EXPECT_NE(r.err.find("apply-edit: error: "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(cases[k].fragment), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "out.edit"));
  }
  // Line numbers point at the offending value.
  auto r = run({"apply-edit", scene, dir / "g.gather", dir / "f.transport", dir / "bad1.json", "-o", dir / "out.edit"});
  EXPECT_NE(r.err.find("bad1.json:2"), std::string::npos) << r.err;
  // A transport from another gather set.
  std::string ok = spec("ok.json", R"({"edits": [{"op": {"type": "scale", "rgb": 2}}]})");
  r = run({"apply-edit", scene, dir / "g2.gather", dir / "f.transport", ok, "-o", dir / "out.edit"});
  EXPECT_EQ(r.exit_code, 3);
  EXPECT_NE(r.err.find("another gather set"), std::string::npos) << r.err;
  // compress-edits refuses a transport as input, and a failed budget is exit 4.
  ASSERT_EQ(run({"apply-edit", scene, dir / "g.gather", dir / "f.transport", ok, "-o", dir / "ok.edit", "-q"}).exit_code, 0);
  r = run({"compress-edits", dir / "f.transport", "-o", dir / "x.cedit"});
  EXPECT_EQ(r.exit_code, 3);
  r = run({"compress-edits", dir / "ok.edit", "--keep", "1", "--error-budget", "0.0001", "-o", dir / "x.cedit"});
  EXPECT_EQ(r.exit_code, 4) << r.err;
  EXPECT_FALSE(fs::exists(dir / "x.cedit"));
  EXPECT_EQ(run({"compress-edits", dir / "ok.edit", "-o", dir / "ok.cedit", "-q"}).exit_code, 0);
}
