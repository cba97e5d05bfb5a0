// S and O of one operation on one pair (DESIGN §4): the tiny-denominator rule, and HSV.
#include "edit/derive.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "wavelet/haar.h"

namespace icheat {
namespace {

// The transport an operation wants, T' (transport-level operations).
glm::dvec3 transport_target(const Operation& op, const PairSource& pair, double r_min) {
  const glm::dvec3& t = pair.t;
  switch (op.kind) {
    case Operation::Kind::Scale: return t * glm::dvec3(op.rgb);
    case Operation::Kind::AddUnoccluded: return t + glm::dvec3(op.rgb) * pair.t_unoccluded;
    case Operation::Kind::Falloff: {
      // The geometric term's exponent 2 → k about the reference distance: T·(r/r_ref)^(2−k),
      // with r clamped at r_min exactly as T's own 1/r² is, so units stay.
      double r = std::max(pair.r, r_min);
      return t * std::pow(r / double(op.reference_distance), 2.0 - double(op.exponent));
    }
    case Operation::Kind::RemoveShadows:
      // Pairs blocked by a selected occluder get their unoccluded transport.
      if (pair.occluder > 0) return t + pair.occluder * (pair.t_unoccluded - t);
      return t;
    case Operation::Kind::Directional: {
      double lobe = std::pow(std::max(0.0, double(glm::dot(pair.wi, op.direction))), double(op.exponent));
      return t * (glm::dvec3(1.0) + (glm::dvec3(op.rgb) - 1.0) * lobe);
    }
    default: return t;
  }
}

// The transported light a lighting-dependent operation wants, tex2 = op(tex1).
glm::dvec3 light_target(const Operation& op, const glm::dvec3& tex1, double tex_ref) {
  if (op.kind == Operation::Kind::Hsv) return adjust_hsv(tex1, op.hue_degrees, op.saturation, op.value);
  double ref = std::max(tex_ref, 1e-300);
  return {ref * std::pow(tex1.x / ref, double(op.gamma)), ref * std::pow(tex1.y / ref, double(op.gamma)),
          ref * std::pow(tex1.z / ref, double(op.gamma))};
}

}  // namespace

DerivedPair derive_scale_offset(const Operation& op, const PairSource& pair, const DeriveThresholds& eps) {
  DerivedPair out;
  if (!op.is_matrix()) return out;
  if (!op.lighting_dependent()) {
    glm::dvec3 target = transport_target(op, pair, eps.r_min);
    for (int c = 0; c < 3; ++c) {
      if (std::abs(pair.t[c]) > eps.t_eps) {
        out.s[c] = target[c] / pair.t[c];
      } else if (std::abs(target[c] - pair.t[c]) > eps.t_eps) {
        out.s[c] = 0.0;
        out.o[c] = target[c];
      }
    }
    return out;
  }
  // Paper §5.2: tex1 = T∘B, tex2 = op(tex1); S = tex2/tex1 where tex1 is not tiny (beyond ±kMaxLightingScale the
  // excess as an offset), else S = 0 and O = tex2/B where B is not tiny, else unrepresentable.
  glm::dvec3 tex1 = pair.t * pair.b, tex2 = light_target(op, tex1, eps.tex_ref);
  for (int c = 0; c < 3; ++c) {
    double change = std::abs(tex2[c] - tex1[c]);
    out.requested[c] = change;
    if (std::abs(tex1[c]) > eps.tex_eps) {
      out.s[c] = tex2[c] / tex1[c];
      if (std::abs(out.s[c]) > kMaxLightingScale && pair.b[c] > eps.b_eps) {
        // The same T' = S∘T + O at this pair: the scale beyond the bound S_b as the offset
        // (S − S_b)∘T = (tex2 − S_b∘tex1)/B.
        double bounded = std::clamp(out.s[c], -kMaxLightingScale, kMaxLightingScale);
        out.o[c] = (tex2[c] - bounded * tex1[c]) / pair.b[c];
        out.s[c] = bounded;
      }
    } else if (pair.b[c] > eps.b_eps) {
      out.s[c] = 0.0;
      out.o[c] = tex2[c] / pair.b[c];
    } else if (change > eps.tex_eps) {
      out.lost[c] = change;  // a black source channel: left undone
      ++out.unrepresentable;
    }
  }
  return out;
}

void fill_dont_cares(std::span<double> values, std::span<const std::uint8_t> cares) {
  if (cares.size() != values.size()) throw std::invalid_argument("fill_dont_cares: one care flag per value");
  std::size_t m = values.size(), M = haar_size(m);
  // A complete binary tree in heap order: node 1 the root, leaves M..2M-1 (leaf M + j is column j).
  thread_local std::vector<double> mean;
  thread_local std::vector<std::uint8_t> held;
  mean.assign(2 * M, 0.0);
  held.assign(2 * M, 0);
  for (std::size_t j = 0; j < M; ++j) {
    bool cared = j >= m || cares[j];  // padding columns are the zeros the basis adds
    held[M + j] = cared;
    mean[M + j] = j < m && cared ? values[j] : 0.0;
  }
  for (std::size_t k = M - 1; k >= 1; --k) {
    std::size_t l = 2 * k, r = l + 1;
    held[k] = held[l] || held[r];
    mean[k] = held[l] && held[r] ? 0.5 * (mean[l] + mean[r]) : held[l] ? mean[l] : mean[r];
  }
  // Down from the root: a block without cared values takes its parent's (0, no change, under a root without any).
  for (std::size_t k = 1; k < M; ++k)
    for (std::size_t c : {2 * k, 2 * k + 1})
      if (!held[c]) mean[c] = held[k] ? mean[k] : 0.0, held[c] = held[k];
  for (std::size_t j = 0; j < m; ++j)
    if (!cares[j]) values[j] = held[M + j] ? mean[M + j] : 0.0;
}

glm::dvec3 adjust_hsv(glm::dvec3 c, double hue_degrees, double saturation, double value) {
  double mx = std::max({c.x, c.y, c.z}), mn = std::min({c.x, c.y, c.z});
  double v = mx, d = mx - mn;
  double s = mx > 0 ? d / mx : 0.0;
  double h = 0.0;
  if (d > 0) {
    if (mx == c.x) h = std::fmod((c.y - c.z) / d, 6.0);
    else if (mx == c.y) h = (c.z - c.x) / d + 2.0;
    else h = (c.x - c.y) / d + 4.0;
  }
  h = std::fmod(h * 60.0 + hue_degrees, 360.0);
  if (h < 0) h += 360.0;
  s = std::min(1.0, s * saturation);
  v *= value;
  double chroma = v * s, hp = h / 60.0, x = chroma * (1.0 - std::abs(std::fmod(hp, 2.0) - 1.0));
  glm::dvec3 rgb;
  if (hp < 1) rgb = {chroma, x, 0};
  else if (hp < 2) rgb = {x, chroma, 0};
  else if (hp < 3) rgb = {0, chroma, x};
  else if (hp < 4) rgb = {0, x, chroma};
  else if (hp < 5) rgb = {x, 0, chroma};
  else rgb = {chroma, 0, x};
  return rgb + (v - chroma);
}

}  // namespace icheat
