// The global photon map of final gathering (DESIGN §10, "Final gathering"): photons shot from
// every light in proportion to its power and stored where they land on a diffuse surface after
// at least one reflection, so a density estimate at a gather hit y gives the light leaving y
// that has reflected before reaching it. Direct light at y is not in the map: the gather
// integrator adds it by next-event estimation (classic two-pass). Irradiance is estimated once
// at the hits of every fourth emitted photon (Christensen 1999) from the other photons' hits, so a
// gather ray's lookup is a nearest-neighbour search.
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <vector>

#include "scene/scene.h"
#include "shading/lighting.h"

namespace icheat {

struct PhotonMapOptions {
  std::size_t photons = 50000;   // photons emitted (all lights together)
  int k = 64;                    // nearest photons per density estimate
  int max_bounces = -1;          // the renderer's indirect bounce count (-1 unlimited): photons stop at it
  int roulette_start = 3;        // reflections before Russian roulette may stop a photon
  std::uint64_t seed = 1;
};

class PhotonMap {
 public:
  // Deterministic for any thread count: photon i draws from its own random stream and the map
  // keeps photons in emission order.
  PhotonMap(const SceneFrame& frame, const PhotonMapOptions& options);
  ~PhotonMap();
  PhotonMap(const PhotonMap&) = delete;
  PhotonMap& operator=(const PhotonMap&) = delete;

  // Irradiance at x on the side of a surface whose normal (on that side) is ng: the precomputed
  // estimate nearest x among those on a compatible surface, 0 if none is near.
  glm::vec3 irradiance(glm::vec3 x, glm::vec3 ng) const;
  // The k-nearest estimate itself: Σ Φ_p w_p / (π r²/3) over the k nearest photons arriving on a
  // compatible surface, w_p = 1 − d_p/r the cone filter (Jensen), r the distance to the k-th.
  glm::vec3 estimate(glm::vec3 x, glm::vec3 ng) const;

  std::size_t size() const { return position_.size() + estimate_position_.size(); }  // photons stored
  std::size_t bytes() const;  // photons and k-d tree

 private:
  // The estimate with r, the disc's radius, and maybe_cut: whether the disc may reach past x's
  // surface (then worth probing).
  glm::vec3 estimate(glm::vec3 x, glm::vec3 ng, float& r, bool& maybe_cut) const;
  struct Tree;
  std::vector<glm::vec3> position_, power_, normal_;
  std::vector<glm::vec3> estimate_position_, estimate_normal_, estimate_e_;  // at the sites
  std::unique_ptr<Tree> tree_, estimate_tree_;
  int k_;
};

}  // namespace icheat
