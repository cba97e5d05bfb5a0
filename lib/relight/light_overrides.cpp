// Parsing and applying --light overrides.
#include "relight/light_overrides.h"

#include <cmath>
#include <cstdlib>

#include "core/error.h"

namespace icheat {
namespace {

bool parse_floats(const std::string& text, std::size_t count, glm::vec3& out) {
  std::size_t start = 0;
  for (std::size_t k = 0; k < count; ++k) {
    std::size_t end = text.find(',', start);
    if ((end == std::string::npos) != (k + 1 == count)) return false;
    std::string item = text.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (item.empty()) return false;
    char* stop = nullptr;
    float v = std::strtof(item.c_str(), &stop);
    if (stop != item.c_str() + item.size() || !std::isfinite(v)) return false;
    out[int(k)] = v;
    start = end + 1;
  }
  return true;
}

}  // namespace

LightOverride parse_light_override(const std::string& text) {
  LightOverride o;
  o.text = text;
  auto bad = [&](const std::string& why) {
    return UsageError("--light '" + text + "' " + why +
                      " (expected NAME:intensity=X, NAME:color=R,G,B, NAME:position=X,Y,Z or NAME:direction=X,Y,Z)");
  };
  std::size_t eq = text.find('=');
  if (eq == std::string::npos) throw bad("has no '='");
  std::size_t colon = text.rfind(':', eq);
  if (colon == std::string::npos || colon == 0) throw bad("does not start with a light name and ':'");
  o.light = text.substr(0, colon);
  std::string field = text.substr(colon + 1, eq - colon - 1), value = text.substr(eq + 1);
  if (field == "intensity") {
    o.field = LightOverride::Field::Intensity;
    if (!parse_floats(value, 1, o.value) || o.value.x < 0) throw bad("needs one non-negative number");
  } else if (field == "color" || field == "colour") {
    o.field = LightOverride::Field::Color;
    if (!parse_floats(value, 3, o.value) || glm::any(glm::lessThan(o.value, glm::vec3(0.0f))))
      throw bad("needs three non-negative numbers R,G,B");
  } else if (field == "position") {
    o.field = LightOverride::Field::Position;
    if (!parse_floats(value, 3, o.value)) throw bad("needs three numbers X,Y,Z");
  } else if (field == "direction") {
    o.field = LightOverride::Field::Direction;
    if (!parse_floats(value, 3, o.value) || !(glm::length(o.value) > 0)) throw bad("needs a non-zero vector X,Y,Z");
    o.value = glm::normalize(o.value);
  } else {
    throw bad("names no known property '" + field + "'");
  }
  return o;
}

std::size_t find_light(const std::vector<PunctualLight>& lights, const std::string& name, const std::string& scene) {
  // An artist knows a light by its object (the node, what Blender's outliner shows) as often
  // as by its light data (the glTF light's name); Blender names them apart ("Light" on "Lamp").
  auto describe = [](const PunctualLight& l) {
    return l.node_name.empty() || l.node_name == l.name ? l.name : l.name + " (node '" + l.node_name + "')";
  };
  std::vector<std::size_t> matches;
  for (std::size_t k = 0; k < lights.size(); ++k)
    if (lights[k].name == name || lights[k].node_name == name) matches.push_back(k);
  if (matches.size() == 1) return matches[0];
  if (matches.size() > 1) {
    std::string which;
    for (std::size_t k : matches) which += (which.empty() ? "" : ", ") + describe(lights[k]);
    throw UsageError("light name '" + name + "' is ambiguous in " + scene + ": it names " +
                     std::to_string(matches.size()) + " punctual lights, " + which +
                     "; name one by a name only it has");
  }
  std::string known;
  for (const auto& l : lights) known += (known.empty() ? "" : ", ") + describe(l);
  throw InputError(scene, "has no punctual light '" + name + "' (" +
                              (known.empty() ? std::string("it has no punctual lights") : "its lights: " + known) + ")");
}

void apply_light_overrides(std::vector<PunctualLight>& lights, const std::vector<LightOverride>& overrides,
                           const std::string& scene) {
  for (const auto& o : overrides) {
    PunctualLight& l = lights[find_light(lights, o.light, scene)];
    switch (o.field) {
      case LightOverride::Field::Intensity: l.intensity = o.value.x; break;
      case LightOverride::Field::Color: l.color = o.value; break;
      case LightOverride::Field::Position:
        if (l.type == LightType::Directional)
          throw InputError(scene, "light '" + l.name + "' is directional: it has a direction, no position");
        l.position = o.value;
        break;
      case LightOverride::Field::Direction:
        if (l.type == LightType::Point)
          throw InputError(scene, "light '" + l.name + "' is a point light: it has a position, no direction");
        l.direction = o.value;
        break;
    }
  }
}

}  // namespace icheat
