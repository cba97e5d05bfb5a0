// The per-pair derivation of S and O (DESIGN §4, paper §5.2) on hand-chosen pairs: every branch of the rule
// against its analytic value, and no NaN or Inf anywhere in a sweep over magnitudes.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <vector>

#include "edit/derive.h"
#include "wavelet/haar.h"

using namespace icheat;

namespace {

Operation hsv(float hue) {
  Operation op;
  op.kind = Operation::Kind::Hsv;
  op.hue_degrees = hue;
  return op;
}

void expect_near(const glm::dvec3& got, const glm::dvec3& want, double tol, const char* what) {
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(got[c], want[c], tol) << what << " channel " << c;
}

// Thresholds as apply-edit sets them for a row whose largest transport and transported light are both 1.
DeriveThresholds row_thresholds() { return {1e-6, 1e-6, 1e-6, 1.0, 0.1}; }

}  // namespace

TEST(EditDerive, HueRotationIsAnalytic) {
  // Blue (hue 240°) turned by 120° is red; saturation and value keep the extremes.
  expect_near(adjust_hsv({0.1, 0.1, 0.2}, 120, 1, 1), {0.2, 0.1, 0.1}, 1e-15, "blue to red");
  // Hue 210° (r = 0, g = 0.1, b = 0.2) turned by 120° is 330°: (0.2, 0, 0.1).
  expect_near(adjust_hsv({0.0, 0.1, 0.2}, 120, 1, 1), {0.2, 0.0, 0.1}, 1e-15, "210 to 330");
  expect_near(adjust_hsv({0.3, 0.2, 0.1}, 0, 1, 2), {0.6, 0.4, 0.2}, 1e-15, "value doubles");
}

TEST(EditDerive, LightOnTransportedLightIsAScaleWhereTheLightIsNotTiny) {
  // tex1 = T∘B = (0.1, 0.1, 0.2), tex2 = (0.2, 0.1, 0.1): S = tex2/tex1, O = 0.
  PairSource p;
  p.t = {0.2, 0.4, 0.1};
  p.b = {0.5, 0.25, 2.0};
  DerivedPair d = derive_scale_offset(hsv(120), p, row_thresholds());
  expect_near(d.s, {2.0, 1.0, 0.5}, 1e-12, "S");
  expect_near(d.o, {0.0, 0.0, 0.0}, 0.0, "O");
  expect_near(d.requested, {0.1, 0.0, 0.1}, 1e-12, "requested");
  EXPECT_EQ(d.unrepresentable, 0);
}

TEST(EditDerive, TinyTransportedLightIsAnOffsetOverTheLight) {
  // The red channel carries no light (T_r = 0) but B_r = 0.25 is not tiny: tex2_r = 0.2 is reached by S_r = 0 and
  // O_r = tex2_r / B_r = 0.8 (so that O∘B = tex2; O = tex2 would give a finite, wrong 0.05).
  PairSource p;
  p.t = {0.0, 0.4, 0.1};
  p.b = {0.25, 0.25, 2.0};
  DerivedPair d = derive_scale_offset(hsv(120), p, row_thresholds());
  EXPECT_EQ(d.s.x, 0.0);
  EXPECT_NEAR(d.o.x, 0.8, 1e-12);
  EXPECT_NEAR(d.o.x * p.b.x, 0.2, 1e-12);
  expect_near({d.s.y, d.s.z, 0.0}, {0.0, 0.5, 0.0}, 1e-12, "S of the lit channels");
  EXPECT_EQ(d.o.y, 0.0);
  EXPECT_EQ(d.o.z, 0.0);
  EXPECT_EQ(d.unrepresentable, 0);
  // Below the relative threshold counts as tiny too: T_r = 1e-9 behaves as 0.
  p.t.x = 1e-9;
  DerivedPair tiny = derive_scale_offset(hsv(120), p, row_thresholds());
  EXPECT_EQ(tiny.s.x, 0.0);
  EXPECT_NEAR(tiny.o.x * p.b.x, adjust_hsv(p.t * p.b, 120, 1, 1).x, 1e-12);
}

TEST(EditDerive, AScaleBeyondTheBoundMovesToTheOffset) {
  // Nearly pure red light turned by 60° is yellow: green's target is 1000× its source, S_g = 1000. Stored as the
  // bounded S_g = kMaxLightingScale and the rest as O_g, the pair's T' = S∘T + O is the same: (S∘T + O)∘B = tex2.
  PairSource p;
  p.t = {0.5, 0.5, 0.5};
  p.b = {1.0, 1e-3, 1e-3};
  DerivedPair d = derive_scale_offset(hsv(60), p, row_thresholds());
  glm::dvec3 tex2 = adjust_hsv(p.t * p.b, 60, 1, 1);
  ASSERT_GT(tex2.y / (p.t.y * p.b.y), 100.0);
  EXPECT_EQ(d.s.y, kMaxLightingScale);
  EXPECT_GT(d.o.y, 0.0);
  expect_near((d.s * p.t + d.o) * p.b, tex2, 1e-12, "T'∘B");
  EXPECT_EQ(d.o.x, 0.0);  // red is within the bound: a scale alone
  EXPECT_EQ(d.unrepresentable, 0);
}

TEST(EditDerive, BlackSourceChannelIsLeftUndoneAndReported) {
  // B_r = 0: no per-channel scale or offset of this pair can make red light. The red channel stays the identity and
  // the change it asked for is reported as lost.
  PairSource p;
  p.t = {0.0, 0.4, 0.1};
  p.b = {0.0, 0.25, 2.0};
  DerivedPair d = derive_scale_offset(hsv(120), p, row_thresholds());
  EXPECT_EQ(d.s.x, 1.0);
  EXPECT_EQ(d.o.x, 0.0);
  EXPECT_EQ(d.unrepresentable, 1);
  EXPECT_NEAR(d.lost.x, 0.2, 1e-12);
  EXPECT_NEAR(d.requested.x, 0.2, 1e-12);
  EXPECT_EQ(d.lost.y, 0.0);
  EXPECT_EQ(d.lost.z, 0.0);
}

TEST(EditDerive, GammaIsAboutTheRowsWhitePoint) {
  Operation op;
  op.kind = Operation::Kind::Gamma;
  op.gamma = 0.5f;
  PairSource p;
  p.t = {0.25, 0.04, 1.0};
  p.b = {1.0, 1.0, 1.0};
  DeriveThresholds eps = row_thresholds();
  DerivedPair d = derive_scale_offset(op, p, eps);  // white point 1: tex2 = sqrt(tex1)
  expect_near(d.s, {2.0, 5.0, 1.0}, 1e-12, "S");
  eps.tex_ref = 4.0;  // 4·sqrt(tex1/4) = 2·sqrt(tex1)
  expect_near(derive_scale_offset(op, p, eps).s, {4.0, 10.0, 2.0}, 1e-12, "S at white point 4");
}

TEST(EditDerive, TransportOperations) {
  DeriveThresholds eps = row_thresholds();
  PairSource p;
  p.t = {0.2, 0.4, 1e-9};
  Operation scale;
  scale.kind = Operation::Kind::Scale;
  scale.rgb = {2.0f, 3.0f, 4.0f};
  DerivedPair d = derive_scale_offset(scale, p, eps);
  expect_near(d.s, {2.0, 3.0, 1.0}, 1e-12, "scale (a channel below ε changes by less than ε: left alone)");
  expect_near(d.o, {0.0, 0.0, 0.0}, 0.0, "scale O");

  // An occluded pair (T = 0) gets its fraction of the unoccluded transport as an offset.
  Operation add;
  add.kind = Operation::Kind::AddUnoccluded;
  add.rgb = glm::vec3(0.5f);
  p.t = glm::dvec3(0.0);
  p.t_unoccluded = {0.3, 0.2, 0.1};
  d = derive_scale_offset(add, p, eps);
  expect_near(d.s, {0.0, 0.0, 0.0}, 0.0, "add_unoccluded S");
  expect_near(d.o, {0.15, 0.1, 0.05}, 1e-12, "add_unoccluded O");

  Operation remove;
  remove.kind = Operation::Kind::RemoveShadows;
  p.occluder = 1.0;
  expect_near(derive_scale_offset(remove, p, eps).o, p.t_unoccluded, 1e-12, "remove_shadows by a selected occluder");
  p.occluder = 0.0;
  d = derive_scale_offset(remove, p, eps);
  expect_near(d.s, {1.0, 1.0, 1.0}, 0.0, "remove_shadows, occluder not selected");
  expect_near(d.o, {0.0, 0.0, 0.0}, 0.0, "remove_shadows, occluder not selected");

  // Falloff exponent 2 -> 0.5 about r_ref = 0.3: S = (r / r_ref)^1.5, r clamped at r_min.
  Operation falloff;
  falloff.kind = Operation::Kind::Falloff;
  falloff.exponent = 0.5f;
  falloff.reference_distance = 0.3f;
  p.t = glm::dvec3(0.5);
  p.r = 0.6;
  EXPECT_NEAR(derive_scale_offset(falloff, p, eps).s.x, std::pow(2.0, 1.5), 1e-6);
  p.r = 0.01;  // below r_min = 0.1
  EXPECT_NEAR(derive_scale_offset(falloff, p, eps).s.x, std::pow(0.1 / 0.3, 1.5), 1e-6);

  // Directional: the full scale along the direction, none across it.
  Operation dir;
  dir.kind = Operation::Kind::Directional;
  dir.direction = {1.0f, 0.0f, 0.0f};
  dir.exponent = 2.0f;
  dir.rgb = glm::vec3(3.0f);
  p.wi = {1.0f, 0.0f, 0.0f};
  expect_near(derive_scale_offset(dir, p, eps).s, glm::dvec3(3.0), 1e-6, "directional along");
  p.wi = {0.0f, 1.0f, 0.0f};
  expect_near(derive_scale_offset(dir, p, eps).s, glm::dvec3(1.0), 1e-12, "directional across");

  Operation vector;
  vector.kind = Operation::Kind::GatherVector;
  vector.rgb = glm::vec3(2.0f);
  d = derive_scale_offset(vector, p, eps);
  expect_near(d.s, glm::dvec3(1.0), 0.0, "vector operations are not per pair");
}

TEST(EditDerive, NeverNaNOrInf) {
  Operation gamma_up, gamma_down;
  gamma_up.kind = gamma_down.kind = Operation::Kind::Gamma;
  gamma_up.gamma = 2.2f;
  gamma_down.gamma = 0.3f;
  Operation ops[] = {hsv(120), hsv(-100), gamma_up, gamma_down};
  int checked = 0;
  for (const Operation& op : ops)
    for (double tb : {0.0, 1e-300, 1e-30, 1e-6, 1.0, 1e30})
      for (double t : {0.0, 1e-12, 0.5})
        for (double eps_scale : {0.0, 1e-300, 1e-6, 1.0}) {
          PairSource p;
          p.t = {t, 0.5 * t, 0.0};
          p.b = {tb, 0.0, 2.0 * tb};
          DeriveThresholds eps{eps_scale, eps_scale * tb, eps_scale * tb, tb, 0.1};
          DerivedPair d = derive_scale_offset(op, p, eps);
          for (int c = 0; c < 3; ++c) {
            ASSERT_TRUE(std::isfinite(d.s[c]) && std::isfinite(d.o[c]) && std::isfinite(d.lost[c]) &&
                        std::isfinite(d.requested[c]))
                << "t " << t << " b " << tb << " eps " << eps_scale << " channel " << c;
          }
          ++checked;
        }
  EXPECT_EQ(checked, 4 * 6 * 3 * 4);
}

TEST(EditDerive, DontCaresFillFromTheirEnclosingHaarBlocks) {
  constexpr double x = 99.0;  // a don't-care's value before the fill: must not survive
  std::vector<double> v = {1, x, 3, x, x, x, x, x};
  std::vector<std::uint8_t> cares = {1, 0, 1, 0, 0, 0, 0, 0};
  fill_dont_cares(v, cares);
  EXPECT_EQ(v, (std::vector<double>{1, 1, 3, 3, 2, 2, 2, 2}));
  // Only the scaling coefficient and the detail between the two cared values remain.
  std::vector<double> w = v;
  haar_forward(w);
  for (std::size_t k = 0; k < w.size(); ++k) {
    if (k != 0 && k != 2) {
      EXPECT_NEAR(w[k], 0.0, 1e-15) << "coefficient " << k;
    }
  }
  EXPECT_NE(w[2], 0.0);

  // m = 6 is padded with cared zeros to M = 8.
  v = {1, x, 1, 1, 1, x};
  cares = {1, 0, 1, 1, 1, 0};
  fill_dont_cares(v, cares);
  EXPECT_EQ(v, (std::vector<double>{1, 1, 1, 1, 1, 1}));
  // No cared value: no change (0). Every value cared: untouched.
  v = {x, x, x, x};
  cares = {0, 0, 0, 0};
  fill_dont_cares(v, cares);
  EXPECT_EQ(v, (std::vector<double>{0, 0, 0, 0}));
  v = {4, 5, 6};
  cares = {1, 1, 1};
  fill_dont_cares(v, cares);
  EXPECT_EQ(v, (std::vector<double>{4, 5, 6}));
}

TEST(EditDerive, DontCareBlocksCostNoHaarDetail) {
  // Random rows and masks: every filled value lies within the cared values' range, cared values are unchanged, and
  // every detail coefficient whose block has a half without cared values is 0.
  std::uint64_t state = 12345;
  auto next = [&] { return (state = state * 6364136223846793005ull + 1442695040888963407ull) >> 33; };
  const std::size_t m = 64;
  int zero_details = 0;
  for (int trial = 0; trial < 200; ++trial) {
    std::vector<double> v(m), before;
    std::vector<std::uint8_t> cares(m);
    double lo = 1e300, hi = -1e300;
    for (std::size_t j = 0; j < m; ++j) {
      cares[j] = next() % 3 == 0;
      v[j] = cares[j] ? double(next() % 1000) / 100.0 - 5.0 : 1e6;
      if (cares[j]) lo = std::min(lo, v[j]), hi = std::max(hi, v[j]);
    }
    before = v;
    fill_dont_cares(v, cares);
    for (std::size_t j = 0; j < m; ++j) {
      if (cares[j]) {
        EXPECT_EQ(v[j], before[j]);
      } else if (lo <= hi) {
        EXPECT_GE(v[j], lo - 1e-12);
        EXPECT_LE(v[j], hi + 1e-12);
      }
    }
    std::vector<double> w = v;
    haar_forward(w);
    for (std::size_t k = 1; k < m; ++k) {
      std::size_t level = std::bit_width(k) - 1, width = m >> level, first = (k - (std::size_t(1) << level)) * width;
      auto any_cared = [&](std::size_t a, std::size_t b) {
        return std::any_of(cares.begin() + std::ptrdiff_t(a), cares.begin() + std::ptrdiff_t(b), [](std::uint8_t c) { return c != 0; });
      };
      if (!any_cared(first, first + width / 2) || !any_cared(first + width / 2, first + width)) {
        EXPECT_NEAR(w[k], 0.0, 1e-9) << "trial " << trial << " coefficient " << k;
        ++zero_details;
      }
    }
  }
  EXPECT_GT(zero_details, 1000);
}
