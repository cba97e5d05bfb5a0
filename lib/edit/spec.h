// Edit specifications (JSON, documented in README "Edit specifications"): an ordered
// list of edits, each a view selection × a gather selection × an operation (DESIGN §4).
#pragma once

#include <glm/glm.hpp>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace icheat {

struct Selection {
  enum class Kind { All, Objects, Materials, Mask, Sphere, Box, Not, AllOf, AnyOf };
  Kind kind = Kind::All;
  std::vector<std::string> names;  // objects / materials
  std::string mask_path;           // grey-level image (resolved relative to the spec file)
  std::string camera;              // mask camera for gather selections ("" = the shot camera)
  glm::vec3 center{0.0f}, box_min{0.0f}, box_max{0.0f};
  float radius = 0.0f, falloff = 0.0f;
  std::vector<Selection> children;  // Not (one), AllOf / AnyOf
  std::string where;                // JSON pointer, for messages
  std::string location;             // "spec.json:LINE" of its names, for messages
};

struct Operation {
  enum class Kind { Scale, AddUnoccluded, Hsv, Gamma, Falloff, RemoveShadows, Directional, GatherVector, ViewVector };
  Kind kind = Kind::Scale;
  glm::vec3 rgb{1.0f};             // scale / fraction / directional scale / albedo_scale / view scale
  glm::vec3 offset{0.0f};          // emission_offset / view offset
  float hue_degrees = 0.0f, saturation = 1.0f, value = 1.0f;
  float gamma = 1.0f;
  float exponent = 2.0f, reference_distance = 1.0f;  // falloff; directional lobe exponent
  glm::vec3 direction{0.0f, 1.0f, 0.0f};
  Selection occluders;  // remove_shadows
  // Lighting-dependent operations act on transported light T∘B (DESIGN §4) and must be
  // recomputed when lights change; the others act on transport alone.
  bool lighting_dependent() const { return kind == Kind::Hsv || kind == Kind::Gamma; }
  bool is_matrix() const { return kind != Kind::GatherVector && kind != Kind::ViewVector; }
  bool is_identity() const;
  bool needs_unoccluded() const { return kind == Kind::AddUnoccluded || kind == Kind::RemoveShadows; }
};

struct EditStep {
  std::string name;
  Selection view, gather;
  Operation op;
};

struct EditSpec {
  std::string path;
  std::vector<EditStep> edits;
  // Whether any edit's operation reads the light B (so apply-edit needs the B relight shades with).
  bool lighting_dependent() const {
    for (const auto& e : edits)
      if (e.op.lighting_dependent()) return true;
    return false;
  }
};

// Parses and validates; InputError "path:line:column: fact" for syntax errors and
// "path:line: <pointer>: fact" for bad values.
EditSpec parse_edit_spec(const std::string& path);
EditSpec parse_edit_spec_text(const std::string& text, const std::string& path);

}  // namespace icheat
