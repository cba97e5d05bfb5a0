// Irradiance cache records: interpolation with gradients, neighbour clamping, the pixel grid.
#include "render/irradiance_cache.h"

#include <algorithm>
#include <cmath>

namespace icheat {
namespace {

// √(1 − cos 20°): a record's normal may be this far from the lookup's.
constexpr float kNormalTolerance = 0.2456f;
// How far two receivers' edited shares may differ, and their scales (relative to the scale above
// 1). The scale is taken where the edit is (weighted by |D|), so a lighting-dependent edit's,
// whose S follows each receiver's own light, varies between neighbours more than the share does.
constexpr float kSignatureTolerance = 0.05f;
constexpr float kScaleTolerance = 0.1f;

}  // namespace

bool EditSignature::compatible(const EditSignature& o) const {
  if (std::abs(edited_weight - o.edited_weight) > kSignatureTolerance) return false;
  glm::vec3 d = glm::abs(mean_scale - o.mean_scale);
  float scale = std::max(1.0f, std::max({std::abs(mean_scale.x), std::abs(mean_scale.y), std::abs(mean_scale.z)}));
  return std::max({d.x, d.y, d.z}) <= kScaleTolerance * scale;
}

IrradianceCache::IrradianceCache(int width, int height, float max_radius_px)
    : width_(width),
      height_(height),
      cols_((width + kCell - 1) / kCell),
      rows_((height + kCell - 1) / kCell),
      max_radius_px_(max_radius_px),
      grid_(std::size_t(cols_) * std::size_t(rows_)) {}

void IrradianceCache::cells_of(const IrradianceRecord& r, int& x0, int& y0, int& x1, int& y1) const {
  // A point within R of the record is at most R/footprint pixels away on screen (the footprint
  // is measured across the view direction, the smallest a pixel covers on the surface); a margin
  // of two pixels covers the jitter of sub-pixel samples and perspective. Twice the radius: relaxed lookups.
  float reach = 2.0f * std::min(r.radius / std::max(r.footprint, 1e-12f), max_radius_px_) + 2.0f;
  x0 = std::clamp(int(std::floor((float(r.px) - reach) / kCell)), 0, cols_ - 1);
  x1 = std::clamp(int(std::floor((float(r.px) + reach) / kCell)), 0, cols_ - 1);
  y0 = std::clamp(int(std::floor((float(r.py) - reach) / kCell)), 0, rows_ - 1);
  y1 = std::clamp(int(std::floor((float(r.py) + reach) / kCell)), 0, rows_ - 1);
}

namespace {

// Σ w_i E_i(x) and Σ w_i over valid records, as lookup and interpolate share.
struct Interpolation {
  glm::dvec3 e{0.0}, e_edit{0.0};
  double total = 0.0;

  void add(const IrradianceRecord& r, glm::vec3 x, glm::vec3 n, const EditSignature& s, float relax) {
    float cosn = glm::dot(n, r.normal);
    if (cosn <= 0.0f) return;
    glm::vec3 d = x - r.position;
    float dist = glm::length(d);
    float w = 1.0f - std::max(dist / (relax * r.radius), std::sqrt(std::max(0.0f, 1.0f - cosn)) / kNormalTolerance);
    if (w <= 0.0f) return;
    // A record in front of x (Ward): its hemisphere sees what x's does not.
    if (glm::dot(d, 0.5f * (n + r.normal)) < -0.05f * r.radius) return;
    if (!s.compatible(r.signature)) return;
    glm::vec3 rot = glm::cross(r.normal, n);
    glm::vec3 ei, ee;
    for (int c = 0; c < 3; ++c) {
      ei[c] = std::max(0.0f, r.e[c] + glm::dot(r.grad_r[std::size_t(c)], rot) + glm::dot(r.grad_t[std::size_t(c)], d));
      ee[c] = std::max(0.0f, r.e_edit[c] + glm::dot(r.grad_r_edit[std::size_t(c)], rot) +
                                 glm::dot(r.grad_t_edit[std::size_t(c)], d));
    }
    e += glm::dvec3(ei) * double(w);
    e_edit += glm::dvec3(ee) * double(w);
    total += w;
  }

  CacheLookup result() const {
    CacheLookup out;
    if (total > 0) {
      out.e = glm::vec3(e / total);
      out.e_edit = glm::vec3(e_edit / total);
      out.weight = float(total);
    }
    return out;
  }
};

}  // namespace

CacheLookup IrradianceCache::lookup(glm::vec3 x, glm::vec3 n, float px, float py, const EditSignature& s,
                                    float relax) const {
  int cx = std::clamp(int(px) / kCell, 0, cols_ - 1), cy = std::clamp(int(py) / kCell, 0, rows_ - 1);
  Interpolation sum;
  for (std::uint32_t i : grid_[std::size_t(cy) * std::size_t(cols_) + std::size_t(cx)]) sum.add(records_[i], x, n, s, relax);
  return sum.result();
}

CacheLookup IrradianceCache::interpolate(const std::vector<IrradianceRecord>& records, glm::vec3 x, glm::vec3 n,
                                         const EditSignature& s) {
  Interpolation sum;
  for (const IrradianceRecord& r : records) sum.add(r, x, n, s, 1.0f);
  return sum.result();
}

void IrradianceCache::add(IrradianceRecord r) {
  int x0, y0, x1, y1;
  auto cells = [&](const IrradianceRecord& rec) { cells_of(rec, x0, y0, x1, y1); };
  // Neighbour clamping: records whose cells this one's reach shares.
  cells(r);
  std::vector<std::uint32_t> seen;
  for (int cy = y0; cy <= y1; ++cy)
    for (int cx = x0; cx <= x1; ++cx)
      for (std::uint32_t i : grid_[std::size_t(cy) * std::size_t(cols_) + std::size_t(cx)]) seen.push_back(i);
  std::sort(seen.begin(), seen.end());
  seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
  for (std::uint32_t i : seen) {
    IrradianceRecord& o = records_[i];
    if (glm::dot(o.normal, r.normal) <= 0.0f) continue;
    float d = glm::length(o.position - r.position);
    r.radius = std::min(r.radius, o.radius + d);
    o.radius = std::min(o.radius, r.radius + d);  // shrinking keeps its grid cells sufficient
  }
  cells(r);
  std::uint32_t index = std::uint32_t(records_.size());
  records_.push_back(r);
  for (int cy = y0; cy <= y1; ++cy)
    for (int cx = x0; cx <= x1; ++cx) grid_[std::size_t(cy) * std::size_t(cols_) + std::size_t(cx)].push_back(index);
}

std::size_t IrradianceCache::bytes() const {
  std::size_t b = records_.capacity() * sizeof(IrradianceRecord) + grid_.capacity() * sizeof(grid_[0]);
  for (auto& c : grid_) b += c.capacity() * sizeof(std::uint32_t);
  return b;
}

}  // namespace icheat
