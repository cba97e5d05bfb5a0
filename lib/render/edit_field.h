// An edit as a function on surfaces, for a final renderer (DESIGN §4, "Estimators that must
// agree"): the receiver's rows S(v,·) = 1 + D, O(v,·) interpolated between the keyframe view
// samples nearest a surface point, the gather column g(y) of any other surface point, and the
// gather and view vectors. Built once per frame; every lookup after that is read-only and
// thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <glm/glm.hpp>
#include <vector>

#include "edit/edit_file.h"
#include "sampling/gather.h"
#include "sampling/gather_columns.h"
#include "scene/scene.h"

namespace icheat {

// The keyframe view samples a receiver interpolates, with normalised inverse-distance weights.
// `row` is the edited row of each (−1: unedited, D = O = 0). count 0: no compatible sample, no edit.
struct EditReceiver {
  int count = 0;
  std::array<std::uint32_t, 3> view{};
  std::array<std::int32_t, 3> row{};
  std::array<float, 3> weight{};
};

// The view samples nearest a surface point among an edit's view samples (its keyframe's),
// each re-evaluated on a frame from its parametric location (triangle and barycentrics), so
// distances are measured on the frame's surfaces: for rigidly moving objects, in the
// object's own frame. Built once per frame; lookups are read-only and thread-safe.
struct ViewNeighbours {
  int count = 0;  // 0..3
  std::array<std::uint32_t, 3> view{};
  std::array<float, 3> weight{};  // normalised inverse distance
  float distance = 0.0f;          // to the nearest of them
  bool compatible = false;        // false: the fallback, the nearest same-object sample whatever its normal
};

class ViewSampleLocator {
 public:
  ViewSampleLocator(const SceneFrame& frame, const EditViewSamples& views, const std::string& file);
  ~ViewSampleLocator();
  ViewSampleLocator(const ViewSampleLocator&) = delete;
  ViewSampleLocator& operator=(const ViewSampleLocator&) = delete;

  // The up to 3 nearest samples on x's object whose normals are compatible with x's
  // (cosine ≥ kCompatibleCosine); without any, the nearest on x's object among the candidates
  // searched; count 0 if there is none.
  ViewNeighbours nearest(const SurfacePoint& x) const;
  // The distance from sample i to the nearest other sample on its object: the keyframe's
  // sampling spacing there (+inf when no other sample of the object is near).
  float spacing(std::uint32_t i) const;
  std::size_t size() const { return position_.size(); }
  std::int32_t node(std::size_t i) const { return node_[i]; }

  static constexpr float kCompatibleCosine = 0.5f;

 private:
  struct Tree;
  std::vector<glm::vec3> position_, normal_;  // on the frame
  std::vector<std::int32_t> node_;
  std::unique_ptr<Tree> tree_;
};

class EditField {
 public:
  // `edit` must carry its view samples (container 1.2); `gather` evaluated at `frame`. The view
  // samples are re-evaluated on `frame` from their parametric location (the edit follows the
  // surfaces); InputError naming `file` if a triangle does not exist in the scene.
  EditField(const SceneFrame& frame, const GatherSet& gather, const EditData& edit, const std::string& file);
  ~EditField();
  EditField(const EditField&) = delete;
  EditField& operator=(const EditField&) = delete;

  // The up to 3 nearest keyframe view samples on the same object whose normals are compatible.
  EditReceiver receiver(const SurfacePoint& x) const;
  // Whether the light leaving the next vertex may change for this receiver (an edited
  // neighbour or gather vectors); if not, transfer_scale is 1 and gather_offset 0.
  bool transfers(const EditReceiver& r) const;
  // g(y): the nearest gather sample whose normal is compatible with `normal` (else the nearest).
  std::uint32_t gather_column(glm::vec3 y, glm::vec3 normal) const;
  // The factor on the light leaving gather column j as the receiver sees it: S(v, j) ∘ s^g_j.
  glm::vec3 transfer_scale(const EditReceiver& r, std::uint32_t j) const;
  // o^g_j, zero without a gather offset.
  glm::vec3 gather_offset(std::uint32_t j) const;
  // The receiver's view vectors s^v, o^v (1 and 0 without).
  glm::vec3 view_scale(const EditReceiver& r) const;
  glm::vec3 view_offset(const EditReceiver& r) const;

  // 1 + Σ_k w_k · m_k, m_k = Σ_j D(v_k, j)·|D(v_k, j)| / Σ_j |D(v_k, j)|: the receiver's scale
  // where its rows' edit is (weighted by |D|, so the gather samples an edit leaves alone do not
  // dilute it), without the gather vectors (the same for every receiver). Final gathering's
  // records compare it.
  glm::vec3 mean_scale(const EditReceiver& r) const;

  // Whether any O row is nonzero: then the offset term needs B(g_j) (set_gather_radiance).
  bool has_offset_rows() const { return has_offset_rows_; }
  // B(g_j) of every gather sample (the renderer's own estimate, own emission excluded): forms
  // Σ_j O(v,g_j) ∘ B'(g_j) once per edited row, B' = s^g ∘ B + o^g.
  void set_gather_radiance(const std::vector<glm::vec3>& b);
  // The receiver's offset term Σ_j O(v,g_j) ∘ B'(g_j) (0 before set_gather_radiance).
  glm::vec3 offset_term(const EditReceiver& r) const;

  // How far apart normals may be and still count as the same surface (cosine).
  static constexpr float kCompatibleCosine = ViewSampleLocator::kCompatibleCosine;

 private:
  // D of one edited row in the sample domain as runs of equal values: run k covers columns
  // [start[k], start[k + 1]) (the last to m).
  struct Runs {
    std::vector<std::uint32_t> start;
    std::vector<glm::vec3> value;
    glm::vec3 at(std::uint32_t j) const;
  };
  const EditData& edit_;
  const GatherSet& gather_;
  ViewSampleLocator views_;  // on the rendered frame
  std::vector<std::uint8_t> node_edited_;  // per node: some sample has an edited row or view vector
  std::unique_ptr<GatherColumns> columns_;
  std::vector<std::int32_t> row_of_view_;  // edited row per view sample, −1 if unedited
  std::vector<Runs> d_;                    // per edited row
  std::vector<glm::vec3> mean_d_;          // per edited row: Σ_j D·|D| / Σ_j |D|
  std::vector<glm::vec3> offset_;          // per edited row: Σ_j O ∘ B'
  bool has_offset_rows_ = false;
};

}  // namespace icheat
