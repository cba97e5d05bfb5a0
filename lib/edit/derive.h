// The per-pair step of apply-edit (DESIGN §4, paper §5.2): the scale S and offset O that make one operation's
// change to one (view sample, gather sample) pair, from the pair's transport T, the light B it carries and the
// relative thresholds ε. Pure functions of their arguments, so every branch of the rule is tested directly.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <span>
#include <vector>

#include "edit/spec.h"

namespace icheat {

// What one operation sees of one pair.
struct PairSource {
  glm::dvec3 t{0.0};             // the pair's transport as the earlier edits of the spec left it
  glm::dvec3 b{0.0};             // B'(g_j): the light at the gather sample after the spec's earlier gather vectors
  glm::dvec3 t_unoccluded{0.0};  // the transport with visibility 1 (add_unoccluded, remove_shadows)
  double r = 0.0;                // distance to the gather sample
  glm::vec3 wi{0.0f};            // unit direction to the gather sample
  double occluder = 0.0;         // remove_shadows: the selection weight of the object blocking the pair (0 if open)
};

// Relative thresholds (DESIGN §4: never an absolute 0 test), set per row and per operation.
struct DeriveThresholds {
  double t_eps = 0.0;    // a transport channel at or below this counts as 0
  double tex_eps = 0.0;  // a transported-light channel (T∘B) at or below this counts as 0
  double b_eps = 0.0;    // a light channel at or below this counts as 0
  double tex_ref = 0.0;  // the row's largest transported light: gamma's white point
  double r_min = 0.0;    // the gather set's r_min: falloff clamps r where T's own 1/r² does
};

struct DerivedPair {
  glm::dvec3 s{1.0}, o{0.0};  // T' = S∘T + O for this operation alone, at full weight
  glm::dvec3 requested{0.0};  // per channel |wanted − original| transported light (lighting-dependent operations)
  glm::dvec3 lost{0.0};       // the part of it no per-channel transport can express, left undone
  int unrepresentable = 0;    // channels left undone (a black source channel)
};

// The largest |S| a lighting-dependent operation stores in a channel. S = tex2/tex1 holds for the light at the gather
// sample it was derived with; a final renderer applies S to the light leaving its own path vertex y near that sample,
// so where a channel's target comes mostly from other channels (tex2 ≫ tex1, a hue turned onto a nearly black
// channel) S would multiply the difference between the two lights by that ratio. The excess goes to the offset
// instead, which the renderer takes at the gather sample itself: the same T' for every B.
inline constexpr double kMaxLightingScale = 16.0;

// Transport-level operations: S = T'/T where |T| > t_eps, else S = 0 and O = T' where T' differs from T.
// Lighting-dependent operations (hsv, gamma): tex1 = T∘B, tex2 = op(tex1); S = tex2/tex1 where |tex1| > tex_eps,
// bounded to ±kMaxLightingScale with O = (tex2 − S∘tex1)/B carrying the rest (S∘T + O = (tex2/tex1)∘T), else
// S = 0 and O = tex2/B where B > b_eps, else (a black source channel) the channel is left undone and counted.
// Never NaN or Inf for finite inputs. Vector operations are not per pair: they return the identity.
DerivedPair derive_scale_offset(const Operation& op, const PairSource& pair, const DeriveThresholds& eps);

// Where T_c(i,j) = 0 (occluded or back-facing pairs) D_c is a don't-care: D∘T = 0 whatever it is. Chooses those
// values (cares[j] == 0) so the row costs the gather Haar basis nothing extra: over the row padded with cared zeros
// to M = haar_size(m), each dyadic block's value is the mean of its children that hold a cared value (pull), and a
// don't-care takes the value of its smallest enclosing block that holds one (push). A block of don't-cares then
// equals its sibling's mean, so its own detail coefficients and its parent's are 0; a row without cared values
// becomes 0. Each value is a convex combination of cared ones (never outside their range); cared values unchanged.
void fill_dont_cares(std::span<double> values, std::span<const std::uint8_t> cares);

// HSV adjustment of a linear RGB triple: hue rotated by `hue_degrees`, saturation and
// value multiplied (saturation clamped to 1).
glm::dvec3 adjust_hsv(glm::dvec3 rgb, double hue_degrees, double saturation, double value);

}  // namespace icheat
