// A nanoflann k-d tree over 3-D points held in a vector: the one adaptor the edit field's
// view-sample and gather-sample searches and the photon map share.
#pragma once

#include <nanoflann.hpp>

#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

namespace icheat {

struct PointCloud {
  const std::vector<glm::vec3>* p;
  std::size_t kdtree_get_point_count() const { return p->size(); }
  float kdtree_get_pt(std::size_t i, std::size_t d) const { return (*p)[i][int(d)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const { return false; }
};
using PointKdTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, PointCloud>, PointCloud, 3, std::uint32_t>;

}  // namespace icheat
