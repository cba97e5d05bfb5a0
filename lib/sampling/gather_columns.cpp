// The gather-column locator: a nanoflann k-d tree over the gather positions.
#include "sampling/gather_columns.h"

#include <algorithm>
#include <array>

#include "sampling/point_tree.h"

namespace icheat {

struct GatherColumns::Tree {
  PointCloud points;
  PointKdTree tree;
  explicit Tree(const std::vector<glm::vec3>& p) : points{&p}, tree(3, points, {16}) {}
};

GatherColumns::GatherColumns(const GatherSet& gather) : gather_(gather), tree_(std::make_unique<Tree>(gather.position)) {}

GatherColumns::~GatherColumns() = default;

std::uint32_t GatherColumns::column(glm::vec3 y, glm::vec3 normal) const {
  std::array<std::uint32_t, kCandidates> index{};
  std::array<float, kCandidates> dist2{};
  float q[3] = {y.x, y.y, y.z};
  std::size_t found = tree_->tree.knnSearch(q, std::min(kCandidates, gather_.size()), index.data(), dist2.data());
  for (std::size_t k = 0; k < found; ++k)
    if (glm::dot(gather_.normal[index[k]], normal) >= kCompatibleCosine) return index[k];
  return index[0];
}

}  // namespace icheat
