// The edit as a function on surfaces: k-d trees over the keyframe view samples and the gather
// set, D rows decoded once to runs in the sample domain.
#include "render/edit_field.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "core/error.h"
#include "core/parallel.h"
#include "relight/haar_synthesis.h"
#include "sampling/point_tree.h"

namespace icheat {
namespace {

// Neighbours searched for a compatible one: surfaces of other objects or orientations nearer
// than the first compatible sample (a corner) are skipped over.
constexpr std::size_t kViewFirstCandidates = 8;
constexpr std::size_t kViewCandidates = 32;

}  // namespace

struct ViewSampleLocator::Tree {
  PointCloud points;
  PointKdTree tree;
  explicit Tree(const std::vector<glm::vec3>& p) : points{&p}, tree(3, points, {16}) {}
};

ViewSampleLocator::ViewSampleLocator(const SceneFrame& frame, const EditViewSamples& views, const std::string& file) {
  std::size_t n = views.size();
  position_.resize(n);
  normal_.resize(n);
  node_.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint32_t t = views.triangle[i];
    if (t >= frame.triangles.size())
      throw InputError(file, "view sample " + std::to_string(i) + " names triangle " + std::to_string(t) + ", the scene has " +
                                 std::to_string(frame.triangles.size()));
    SurfacePoint s = frame.surface(t, views.bary[i].x, views.bary[i].y);
    position_[i] = s.position;
    normal_[i] = s.shading_normal;
    node_[i] = s.node;
  }
  tree_ = std::make_unique<Tree>(position_);
}

ViewSampleLocator::~ViewSampleLocator() = default;

ViewNeighbours ViewSampleLocator::nearest(const SurfacePoint& x) const {
  ViewNeighbours out;
  std::size_t n = position_.size();
  if (n == 0) return out;
  std::array<std::uint32_t, kViewCandidates> index;
  std::array<float, kViewCandidates> dist2;
  float q[3] = {x.position.x, x.position.y, x.position.z};
  // A few candidates first (enough on open surfaces: one search per camera ray is most of
  // the edit's cost), all of kViewCandidates where fewer than 3 of them are compatible.
  std::size_t found = 0;
  for (std::size_t want : {kViewFirstCandidates, kViewCandidates}) {
    out = ViewNeighbours{};
    found = tree_->tree.knnSearch(q, std::min(want, n), index.data(), dist2.data());
    float total = 0.0f;
    for (std::size_t k = 0; k < found && out.count < 3; ++k) {
      std::uint32_t v = index[k];
      if (node_[v] != x.node) continue;
      if (glm::dot(normal_[v], x.shading_normal) < kCompatibleCosine) continue;
      if (out.count == 0) out.distance = std::sqrt(dist2[k]);
      // Inverse distance, bounded where x lies on a sample (a pixel centre seen again).
      float w = 1.0f / std::max(std::sqrt(dist2[k]), 1e-6f);
      out.view[std::size_t(out.count)] = v;
      out.weight[std::size_t(out.count)] = w;
      total += w;
      ++out.count;
    }
    for (int k = 0; k < out.count; ++k) out.weight[std::size_t(k)] /= total;
    if (out.count == 3 || found == n) break;
  }
  out.compatible = out.count > 0;
  if (out.count == 0) {
    // A surface of the object that no pixel centre saw at this orientation (a box side seen
    // edge-on at the keyframe): its nearest sample on the same object.
    for (std::size_t k = 0; k < found; ++k) {
      if (node_[index[k]] != x.node) continue;
      out.view[0] = index[k];
      out.weight[0] = 1.0f;
      out.distance = std::sqrt(dist2[k]);
      out.count = 1;
      break;
    }
  }
  return out;
}

float ViewSampleLocator::spacing(std::uint32_t i) const {
  std::array<std::uint32_t, kViewFirstCandidates> index;
  std::array<float, kViewFirstCandidates> dist2;
  const glm::vec3& p = position_[i];
  float q[3] = {p.x, p.y, p.z};
  std::size_t found = tree_->tree.knnSearch(q, std::min(kViewFirstCandidates, position_.size()), index.data(), dist2.data());
  for (std::size_t k = 0; k < found; ++k)
    if (index[k] != i && node_[index[k]] == node_[i]) return std::sqrt(dist2[k]);
  return std::numeric_limits<float>::infinity();
}

static_assert(GatherColumns::kCompatibleCosine == EditField::kCompatibleCosine);

glm::vec3 EditField::Runs::at(std::uint32_t j) const {
  auto it = std::upper_bound(start.begin(), start.end(), j);
  return it == start.begin() ? glm::vec3(0.0f) : value[std::size_t(it - start.begin()) - 1];
}

EditField::EditField(const SceneFrame& frame, const GatherSet& gather, const EditData& edit, const std::string& file)
    : edit_(edit), gather_(gather), views_(frame, edit.views, file) {
  if (edit.views.size() != edit.view_count) throw std::logic_error("EditField needs the edit's view samples");
  if (gather.size() != edit.gather_count) throw std::logic_error("EditField: gather set and edit differ");
  std::size_t n = edit.views.size();
  columns_ = std::make_unique<GatherColumns>(gather);
  for (std::size_t i = 0; i < n; ++i) {
    bool edited = (!edit.view_scale.empty() && edit.view_scale[i] != glm::vec3(1.0f)) ||
                  (!edit.view_offset.empty() && edit.view_offset[i] != glm::vec3(0.0f));
    if (!edited) continue;
    std::int32_t node = views_.node(i);
    if (node < 0) continue;
    if (node_edited_.size() <= std::size_t(node)) node_edited_.resize(std::size_t(node) + 1, 0);
    node_edited_[std::size_t(node)] = 1;
  }
  row_of_view_.assign(edit.view_count, -1);
  for (std::size_t r = 0; r < edit.rows.size(); ++r) {
    row_of_view_[edit.rows[r]] = std::int32_t(r);
    std::int32_t node = views_.node(edit.rows[r]);
    if (node < 0) continue;
    if (node_edited_.size() <= std::size_t(node)) node_edited_.resize(std::size_t(node) + 1, 0);
    node_edited_[std::size_t(node)] = 1;
  }
  for (std::size_t r = 0; r < edit.rows.size(); ++r)
    if (edit.o.offset[r + 1] > edit.o.offset[r]) has_offset_rows_ = true;
  // D of every edited row to runs of equal sample-domain values, once.
  std::size_t m = edit.gather_count, rows = edit.rows.size();
  d_.resize(rows);
  parallel_chunks(rows, 16, [&](std::size_t r0, std::size_t r1) {
    std::unique_ptr<SparseHaarSynthesizer> synth;
    std::vector<double> dense;
    for (std::size_t r = r0; r < r1; ++r) {
      Runs& runs = d_[r];
      auto push = [&](std::uint32_t j, glm::vec3 v) {
        if (!runs.value.empty() && runs.value.back() == v) return;
        runs.start.push_back(j);
        runs.value.push_back(v);
      };
      std::uint64_t b = edit.d.offset[r], e = edit.d.offset[r + 1];
      if (edit.wavelet) {
        if (!synth) synth = std::make_unique<SparseHaarSynthesizer>(m);
        dense.resize(3 * m);
        synth->synthesize(edit.d.index.data() + b, edit.d.value.data() + 3 * b, e - b, dense.data());
        for (std::size_t j = 0; j < m; ++j)
          push(std::uint32_t(j), glm::vec3(float(dense[j]), float(dense[m + j]), float(dense[2 * m + j])));
      } else {
        std::uint32_t next = 0;
        for (std::uint64_t k = b; k < e; ++k) {
          std::uint32_t j = edit.d.index[k];
          if (j > next) push(next, glm::vec3(0.0f));
          const float* v = edit.d.value.data() + 3 * k;
          push(j, glm::vec3(v[0], v[1], v[2]));
          next = j + 1;
        }
        if (next < m) push(next, glm::vec3(0.0f));
      }
    }
  });
  offset_.assign(rows, glm::vec3(0.0f));
  mean_d_.assign(rows, glm::vec3(0.0f));
  for (std::size_t r = 0; r < rows; ++r) {
    // Weighted by |D|: the scale where the row's edit is. A plain mean over all m columns is
    // diluted by the columns the edit leaves alone, so a strong edit of a small gather selection
    // (a falloff of one object's light) barely moved it while its effect changed severalfold.
    const Runs& runs = d_[r];
    glm::dvec3 num(0.0), den(0.0);
    for (std::size_t k = 0; k < runs.start.size(); ++k) {
      std::uint32_t end = k + 1 < runs.start.size() ? runs.start[k + 1] : std::uint32_t(m);
      glm::dvec3 v(runs.value[k]);
      num += v * glm::abs(v) * double(end - runs.start[k]);
      den += glm::abs(v) * double(end - runs.start[k]);
    }
    for (int c = 0; c < 3; ++c) mean_d_[r][c] = den[c] > 0 ? float(num[c] / den[c]) : 0.0f;
  }
}

EditField::~EditField() = default;

EditReceiver EditField::receiver(const SurfacePoint& x) const {
  EditReceiver out;
  // An object none of whose samples is edited gets nothing from its (same-object) neighbours.
  if (views_.size() == 0 || x.node < 0 || std::size_t(x.node) >= node_edited_.size() || !node_edited_[std::size_t(x.node)])
    return out;
  ViewNeighbours near = views_.nearest(x);
  out.count = near.count;
  for (int k = 0; k < near.count; ++k) {
    out.view[std::size_t(k)] = near.view[std::size_t(k)];
    out.row[std::size_t(k)] = row_of_view_[near.view[std::size_t(k)]];
    out.weight[std::size_t(k)] = near.weight[std::size_t(k)];
  }
  return out;
}

bool EditField::transfers(const EditReceiver& r) const {
  if (!edit_.gather_scale.empty() || !edit_.gather_offset.empty()) return true;
  for (int k = 0; k < r.count; ++k)
    if (r.row[std::size_t(k)] >= 0) return true;
  return false;
}

std::uint32_t EditField::gather_column(glm::vec3 y, glm::vec3 normal) const { return columns_->column(y, normal); }

glm::vec3 EditField::transfer_scale(const EditReceiver& r, std::uint32_t j) const {
  glm::vec3 s(1.0f);
  for (int k = 0; k < r.count; ++k)
    if (r.row[std::size_t(k)] >= 0) s += r.weight[std::size_t(k)] * d_[std::size_t(r.row[std::size_t(k)])].at(j);
  if (!edit_.gather_scale.empty()) s *= edit_.gather_scale[j];
  return s;
}

glm::vec3 EditField::mean_scale(const EditReceiver& r) const {
  glm::vec3 s(1.0f);
  for (int k = 0; k < r.count; ++k)
    if (r.row[std::size_t(k)] >= 0) s += r.weight[std::size_t(k)] * mean_d_[std::size_t(r.row[std::size_t(k)])];
  return s;
}

glm::vec3 EditField::gather_offset(std::uint32_t j) const {
  return edit_.gather_offset.empty() ? glm::vec3(0.0f) : edit_.gather_offset[j];
}

glm::vec3 EditField::view_scale(const EditReceiver& r) const {
  if (r.count == 0 || edit_.view_scale.empty()) return glm::vec3(1.0f);
  glm::vec3 s(0.0f);
  for (int k = 0; k < r.count; ++k) s += r.weight[std::size_t(k)] * edit_.view_scale[r.view[std::size_t(k)]];
  return s;
}

glm::vec3 EditField::view_offset(const EditReceiver& r) const {
  glm::vec3 o(0.0f);
  if (edit_.view_offset.empty()) return o;
  for (int k = 0; k < r.count; ++k) o += r.weight[std::size_t(k)] * edit_.view_offset[r.view[std::size_t(k)]];
  return o;
}

void EditField::set_gather_radiance(const std::vector<glm::vec3>& b) {
  std::size_t m = edit_.gather_count;
  if (b.size() != m) throw std::logic_error("set_gather_radiance: one B per gather sample");
  std::vector<glm::vec3> bp(b);
  for (std::size_t j = 0; j < m; ++j) {
    if (!edit_.gather_scale.empty()) bp[j] *= edit_.gather_scale[j];
    if (!edit_.gather_offset.empty()) bp[j] += edit_.gather_offset[j];
  }
  parallel_chunks(edit_.rows.size(), 16, [&](std::size_t r0, std::size_t r1) {
    std::unique_ptr<SparseHaarSynthesizer> synth;
    std::vector<double> dense;
    for (std::size_t r = r0; r < r1; ++r) {
      std::uint64_t b0 = edit_.o.offset[r], e0 = edit_.o.offset[r + 1];
      glm::dvec3 sum(0.0);
      if (edit_.wavelet) {
        if (!synth) synth = std::make_unique<SparseHaarSynthesizer>(m);
        dense.resize(3 * m);
        synth->synthesize(edit_.o.index.data() + b0, edit_.o.value.data() + 3 * b0, e0 - b0, dense.data());
        for (std::size_t j = 0; j < m; ++j)
          sum += glm::dvec3(dense[j] * bp[j].x, dense[m + j] * bp[j].y, dense[2 * m + j] * bp[j].z);
      } else {
        for (std::uint64_t k = b0; k < e0; ++k) {
          const float* v = edit_.o.value.data() + 3 * k;
          glm::vec3 g = bp[edit_.o.index[k]];
          sum += glm::dvec3(double(v[0]) * g.x, double(v[1]) * g.y, double(v[2]) * g.z);
        }
      }
      offset_[r] = glm::vec3(sum);
    }
  });
}

glm::vec3 EditField::offset_term(const EditReceiver& r) const {
  glm::vec3 o(0.0f);
  for (int k = 0; k < r.count; ++k)
    if (r.row[std::size_t(k)] >= 0) o += r.weight[std::size_t(k)] * offset_[std::size_t(r.row[std::size_t(k)])];
  return o;
}

}  // namespace icheat
