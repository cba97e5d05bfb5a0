// The bounding spheres of the gather cluster tree (transport/cluster_visibility.h).
#include "transport/cluster_visibility.h"

#include <algorithm>
#include <bit>

#include "wavelet/haar.h"

namespace icheat {

GatherClusters::GatherClusters(const GatherSet& g)
    : gather_count(g.size()), haar_size(icheat::haar_size(g.size())), center(2 * haar_size), radius(2 * haar_size, -1.0f) {
  // Leaves are the samples (radius −1 marks the padding's empty nodes); a parent's sphere is centred on the box of its
  // children's spheres and encloses both.
  for (std::size_t j = 0; j < gather_count; ++j) center[haar_size + j] = g.position[j], radius[haar_size + j] = 0.0f;
  for (std::size_t k = haar_size - 1; k >= 1; --k) {
    std::size_t a = 2 * k, b = 2 * k + 1;
    if (radius[a] < 0.0f) continue;
    if (radius[b] < 0.0f) {
      center[k] = center[a], radius[k] = radius[a];
      continue;
    }
    glm::vec3 lo = glm::min(center[a] - radius[a], center[b] - radius[b]);
    glm::vec3 hi = glm::max(center[a] + radius[a], center[b] + radius[b]);
    center[k] = 0.5f * (lo + hi);
    radius[k] = std::max(glm::length(center[a] - center[k]) + radius[a], glm::length(center[b] - center[k]) + radius[b]);
  }
}

void GatherClusters::range(std::size_t node, std::size_t& first, std::size_t& last) const {
  int depth = std::bit_width(node) - 1;
  std::size_t size = haar_size >> depth;
  first = (node - (std::size_t(1) << depth)) * size;
  last = std::min(first + size, gather_count);
  first = std::min(first, gather_count);
}

}  // namespace icheat
