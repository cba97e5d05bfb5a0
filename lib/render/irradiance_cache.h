// The irradiance cache of final gathering (Ward, Rubinstein and Clear 1988; gradients of Ward
// and Heckbert 1992; the smooth weight, pixel bounds on record spacing and neighbour clamping
// of Tabellion and Lamorlette 2004). Records are looked up through a screen-space grid: every
// record lies at a pixel's first hit and its radius is bounded in pixels, so the records that can
// cover a point are registered in the grid cells its radius reaches.
#pragma once

#include <array>
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

namespace icheat {

// What an edit does to a receiver, as far as a record's validity is concerned: the share of its
// interpolation weight on edited view samples and its mean scale over the gather set. Records
// interpolate only between receivers whose signatures agree (DESIGN §4, "Estimators that must agree").
struct EditSignature {
  float edited_weight = 0.0f;
  glm::vec3 mean_scale{1.0f};
  bool compatible(const EditSignature& o) const;
};

struct IrradianceRecord {
  glm::vec3 position{0.0f}, normal{0.0f};  // normal on the side the record was gathered from
  float radius = 0.0f;                     // validity radius (world units)
  float footprint = 0.0f;                  // a pixel's width at the record (world units)
  int px = 0, py = 0;                      // the pixel whose centre ray made it
  // Irradiance, unedited and edited, with per-channel translational and rotational gradients.
  glm::vec3 e{0.0f}, e_edit{0.0f};
  std::array<glm::vec3, 3> grad_t{}, grad_r{}, grad_t_edit{}, grad_r_edit{};
  EditSignature signature;
};

struct CacheLookup {
  glm::vec3 e{0.0f}, e_edit{0.0f};
  float weight = 0.0f;  // Σ w_i; 0: no valid record
};

class IrradianceCache {
 public:
  // `max_radius_px`: the largest radius a record may have, in pixels (the grid's reach).
  IrradianceCache(int width, int height, float max_radius_px);

  // Interpolates the valid records at x (normal n, seen through pixel (px, py)):
  // w_i = 1 − max(d/(relax·R_i), √(1 − n·n_i)/√(1 − cos 20°)), records in front of x rejected.
  // relax > 1 widens the radii (a sub-pixel sample between records), at most 2.
  CacheLookup lookup(glm::vec3 x, glm::vec3 n, float px, float py, const EditSignature& s, float relax = 1.0f) const;
  // The same interpolation over `records` alone (no grid, no neighbour clamping): for a few
  // records kept beside the cache.
  static CacheLookup interpolate(const std::vector<IrradianceRecord>& records, glm::vec3 x, glm::vec3 n,
                                 const EditSignature& s);
  // Adds a record after clamping its radius against its neighbours' (R_i ≤ R_j + ‖x_i − x_j‖
  // both ways, Tabellion and Lamorlette): deterministic in the order of the calls.
  void add(IrradianceRecord r);

  const std::vector<IrradianceRecord>& records() const { return records_; }
  std::size_t bytes() const;

 private:
  static constexpr int kCell = 8;  // grid cell, pixels
  void cells_of(const IrradianceRecord& r, int& x0, int& y0, int& x1, int& y1) const;
  int width_, height_, cols_, rows_;
  float max_radius_px_;
  std::vector<IrradianceRecord> records_;
  std::vector<std::vector<std::uint32_t>> grid_;
};

}  // namespace icheat
