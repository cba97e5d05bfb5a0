// relight's --light overrides: NAME:field=value parsed and applied to the scene's punctual lights.
#pragma once

#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "scene/scene.h"

namespace icheat {

// --light NAME:intensity=X | NAME:color=R,G,B | NAME:position=X,Y,Z | NAME:direction=X,Y,Z
struct LightOverride {
  enum class Field { Intensity, Color, Position, Direction };
  std::string light;
  Field field = Field::Intensity;
  glm::vec3 value{0.0f};
  std::string text;  // as given, for messages
};

// UsageError (exit 2) for malformed syntax or values.
LightOverride parse_light_override(const std::string& text);
// The index of the light named `name` in `lights`, by its own name or its node's name;
// UsageError (exit 2) listing them when it names several, InputError naming `scene` and
// listing the known lights when it names none.
std::size_t find_light(const std::vector<PunctualLight>& lights, const std::string& name, const std::string& scene);
// Applies the overrides in order (a later one wins); unknown lights as find_light.
void apply_light_overrides(std::vector<PunctualLight>& lights, const std::vector<LightOverride>& overrides,
                           const std::string& scene);

}  // namespace icheat
