// g(y): the gather column of a surface point, the nearest gather sample whose normal is compatible with the point's
// (DESIGN §4). One k-d tree over the gather set's positions, shared by the edited path tracer (the column whose edit
// acts on what leaves y) and the transport's near field (the column a short ray's hit is added to, DESIGN §3).
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <memory>

#include "sampling/gather.h"

namespace icheat {

class GatherColumns {
 public:
  // `gather` must outlive the locator. Lookups are read-only and thread-safe.
  explicit GatherColumns(const GatherSet& gather);
  ~GatherColumns();
  GatherColumns(const GatherColumns&) = delete;
  GatherColumns& operator=(const GatherColumns&) = delete;

  // The nearest of the kCandidates nearest gather samples whose normal has cosine ≥ kCompatibleCosine with
  // `normal`; without one, the nearest.
  std::uint32_t column(glm::vec3 y, glm::vec3 normal) const;

  static constexpr float kCompatibleCosine = 0.5f;
  // Neighbours searched for a compatible one: samples of other orientations nearer than the first compatible one
  // (a corner) are skipped over.
  static constexpr std::size_t kCandidates = 8;

 private:
  struct Tree;
  const GatherSet& gather_;
  std::unique_ptr<Tree> tree_;
};

}  // namespace icheat
