// Visibility decided per gather cluster (DESIGN §3, "Cluster visibility"): for a receiver and a node of the gather
// set's cluster tree that is far away relative to its size, a few probe rays to samples spread over the cluster
// decide whether it is wholly visible or wholly hidden from the receiver; a cluster whose probes disagree is split
// into its two children, and one too small to split is traced per sample.
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

#include "sampling/gather.h"

namespace icheat {

// Bounding spheres of the cluster tree's nodes, in heap order: node 1 is the root over the padded index range
// [0, M), node k at depth d covers [(k − 2^d)·M/2^d, (k − 2^d + 1)·M/2^d) cut at m, its children are 2k and 2k + 1
// (the Haar supports, gather.h's order_by_cluster_tree). A sphere bounds the positions of the node's samples.
struct GatherClusters {
  std::size_t gather_count = 0;  // m
  std::size_t haar_size = 0;     // M
  std::vector<glm::vec3> center;  // 2M entries; entry 0 unused
  std::vector<float> radius;
  explicit GatherClusters(const GatherSet& g);
  // The samples [first, last) of node k.
  void range(std::size_t node, std::size_t& first, std::size_t& last) const;
};

struct ClusterVisibility {
  const GatherClusters* clusters = nullptr;
  // A cluster is far from a receiver when its bounding radius is at most size_ratio × the distance to its centre.
  double size_ratio = 0.0;
  // Probe rays per receiver and cluster, to samples spread evenly over the cluster's index range (so over its
  // subclusters); the cluster is decided when at least two probes' pairs contribute and all of those agree.
  int probes = 4;
  // Clusters of fewer samples are traced per sample (a decision would save too few rays).
  std::size_t min_samples = 64;
};

// What cluster visibility decided, counted per row.
struct ClusterCounts {
  std::uint64_t visible = 0;        // (receiver, cluster) decisions: wholly visible
  std::uint64_t occluded = 0;       // wholly hidden
  std::uint64_t probe_rays = 0;     // rays traced to decide (included in the row's rays)
  std::uint64_t pairs_decided = 0;  // contributing pairs whose visibility a decision gave instead of a ray
  ClusterCounts& operator+=(const ClusterCounts& o) {
    visible += o.visible, occluded += o.occluded, probe_rays += o.probe_rays, pairs_decided += o.pairs_decided;
    return *this;
  }
};

}  // namespace icheat
