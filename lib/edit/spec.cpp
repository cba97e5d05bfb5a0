// Edit specification parsing with file:line locations.
#include "edit/spec.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace icheat {
namespace {

using json = nlohmann::json;

struct Parser {
  std::string path, text;

  // The line of the first occurrence of "key" (or of a string value) in the file: the
  // parser keeps no positions, so point at the most likely place.
  std::string line_of(const std::string& needle) const {
    auto at = text.find("\"" + needle + "\"");
    if (at == std::string::npos) return path;
    return path + ":" + std::to_string(1 + std::count(text.begin(), text.begin() + std::ptrdiff_t(at), '\n'));
  }
  [[noreturn]] void fail(const std::string& where, const std::string& near, const std::string& fact) const {
    throw InputError(line_of(near), where + ": " + fact);
  }

  float number(const json& j, const std::string& key, const std::string& where, float fallback, float lo, float hi) const {
    if (!j.contains(key)) return fallback;
    const json& v = j[key];
    if (!v.is_number()) fail(where + "/" + key, key, "must be a number");
    double x = v.get<double>();
    if (!std::isfinite(x) || x < lo || x > hi)
      fail(where + "/" + key, key, "value " + v.dump() + " is out of range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return float(x);
  }

  glm::vec3 vec3(const json& j, const std::string& key, const std::string& where, glm::vec3 fallback, float lo, float hi) const {
    if (!j.contains(key)) return fallback;
    const json& v = j[key];
    if (v.is_number()) {
      float x = number(j, key, where, 0, lo, hi);
      return glm::vec3(x);
    }
    if (!v.is_array() || v.size() != 3) fail(where + "/" + key, key, "must be a number or 3 numbers");
    glm::vec3 out;
    for (int c = 0; c < 3; ++c) {
      if (!v[c].is_number()) fail(where + "/" + key, key, "must hold numbers");
      double x = v[c].get<double>();
      if (!std::isfinite(x) || x < lo || x > hi)
        fail(where + "/" + key, key, "component " + std::to_string(c) + " = " + v[c].dump() + " is out of range");
      out[c] = float(x);
    }
    return out;
  }

  std::vector<std::string> names(const json& v, const std::string& where, const std::string& key) const {
    if (v.is_string()) return {v.get<std::string>()};
    if (!v.is_array() || v.empty()) fail(where, key, "must be a name or a non-empty list of names");
    std::vector<std::string> out;
    for (auto& x : v) {
      if (!x.is_string()) fail(where, key, "must hold names (strings)");
      out.push_back(x.get<std::string>());
    }
    return out;
  }

  Selection selection(const json& j, const std::string& where) const {
    Selection s;
    s.where = where;
    if (j.is_string() && j.get<std::string>() == "all") return s;
    if (!j.is_object() || j.size() != 1)
      fail(where, where.substr(where.rfind('/') + 1), "a selection is \"all\" or an object with one key (objects, materials, mask, sphere, box, not, all_of, any_of)");
    // The object's own key and value (items()' proxy is a temporary: binding into it dangles).
    const std::string& key = j.begin().key();
    const json& v = j.begin().value();
    std::string at = where + "/" + key;
    if (key == "all") {
      s.kind = Selection::Kind::All;
    } else if (key == "objects" || key == "materials") {
      s.kind = key == "objects" ? Selection::Kind::Objects : Selection::Kind::Materials;
      s.names = names(v, at, key);
      s.location = line_of(s.names.front());
    } else if (key == "mask") {
      s.kind = Selection::Kind::Mask;
      std::string file = v.is_string() ? v.get<std::string>() : (v.is_object() && v.contains("image") && v["image"].is_string() ? v["image"].get<std::string>() : "");
      if (file.empty()) fail(at, key, "needs an image: \"mask\": \"file.png\" or {\"image\": ..., \"camera\": ...}");
      std::filesystem::path p(file);
      s.mask_path = p.is_absolute() ? file : (std::filesystem::path(path).parent_path() / p).string();
      if (v.is_object() && v.contains("camera")) {
        if (!v["camera"].is_string()) fail(at + "/camera", "camera", "must be a camera name");
        s.camera = v["camera"].get<std::string>();
      }
    } else if (key == "sphere" || key == "box") {
      if (!v.is_object()) fail(at, key, "must be an object");
      s.falloff = number(v, "falloff", at, 0.0f, 0.0f, 1e30f);
      if (key == "sphere") {
        s.kind = Selection::Kind::Sphere;
        if (!v.contains("center") || !v.contains("radius")) fail(at, key, "needs center and radius");
        s.center = vec3(v, "center", at, {}, -1e30f, 1e30f);
        s.radius = number(v, "radius", at, 0.0f, 0.0f, 1e30f);
      } else {
        s.kind = Selection::Kind::Box;
        if (!v.contains("min") || !v.contains("max")) fail(at, key, "needs min and max");
        s.box_min = vec3(v, "min", at, {}, -1e30f, 1e30f);
        s.box_max = vec3(v, "max", at, {}, -1e30f, 1e30f);
        if (glm::any(glm::greaterThan(s.box_min, s.box_max))) fail(at, key, "min exceeds max");
      }
    } else if (key == "not") {
      s.kind = Selection::Kind::Not;
      s.children.push_back(selection(v, at));
    } else if (key == "all_of" || key == "any_of") {
      s.kind = key == "all_of" ? Selection::Kind::AllOf : Selection::Kind::AnyOf;
      if (!v.is_array() || v.empty()) fail(at, key, "must be a non-empty list of selections");
      for (std::size_t k = 0; k < v.size(); ++k) s.children.push_back(selection(v[k], at + "/" + std::to_string(k)));
    } else {
      fail(at, key, "unknown selection '" + key + "'");
    }
    return s;
  }

  Operation operation(const json& j, const std::string& where) const {
    Operation o;
    if (!j.is_object() || !j.contains("type") || !j["type"].is_string()) fail(where, "op", "needs a \"type\"");
    std::string type = j["type"];
    auto allowed = [&](std::initializer_list<const char*> keys) {
      for (const auto& [k, v] : j.items()) {
        bool ok = k == "type";
        for (auto* a : keys) ok = ok || k == a;
        if (!ok) fail(where + "/" + k, k, "unknown parameter '" + k + "' for " + type);
      }
    };
    constexpr float big = 1e6f;
    if (type == "scale") {
      allowed({"rgb"});
      o.kind = Operation::Kind::Scale;
      o.rgb = vec3(j, "rgb", where, glm::vec3(1.0f), 0.0f, big);
    } else if (type == "add_unoccluded") {
      allowed({"fraction"});
      o.kind = Operation::Kind::AddUnoccluded;
      o.rgb = vec3(j, "fraction", where, glm::vec3(0.0f), -1.0f, big);
    } else if (type == "hsv") {
      allowed({"hue", "saturation", "value"});
      o.kind = Operation::Kind::Hsv;
      o.hue_degrees = number(j, "hue", where, 0.0f, -360.0f, 360.0f);
      o.saturation = number(j, "saturation", where, 1.0f, 0.0f, 100.0f);
      o.value = number(j, "value", where, 1.0f, 0.0f, big);
    } else if (type == "gamma") {
      allowed({"gamma"});
      o.kind = Operation::Kind::Gamma;
      o.gamma = number(j, "gamma", where, 1.0f, 0.01f, 100.0f);
    } else if (type == "falloff") {
      allowed({"exponent", "reference_distance"});
      o.kind = Operation::Kind::Falloff;
      o.exponent = number(j, "exponent", where, 2.0f, -8.0f, 8.0f);
      o.reference_distance = number(j, "reference_distance", where, 1.0f, 1e-30f, 1e30f);
    } else if (type == "remove_shadows") {
      allowed({"occluders"});
      o.kind = Operation::Kind::RemoveShadows;
      o.occluders = j.contains("occluders") ? selection(j["occluders"], where + "/occluders") : Selection{};
    } else if (type == "directional") {
      allowed({"direction", "exponent", "scale"});
      o.kind = Operation::Kind::Directional;
      o.direction = vec3(j, "direction", where, glm::vec3(0, 1, 0), -1e30f, 1e30f);
      if (!(glm::length(o.direction) > 0)) fail(where + "/direction", "direction", "must not be zero");
      o.direction = glm::normalize(o.direction);
      o.exponent = number(j, "exponent", where, 1.0f, 0.0f, 1000.0f);
      o.rgb = vec3(j, "scale", where, glm::vec3(1.0f), 0.0f, big);
    } else if (type == "gather_vector") {
      allowed({"albedo_scale", "emission_offset"});
      o.kind = Operation::Kind::GatherVector;
      o.rgb = vec3(j, "albedo_scale", where, glm::vec3(1.0f), 0.0f, big);
      o.offset = vec3(j, "emission_offset", where, glm::vec3(0.0f), -big, big);
    } else if (type == "view_vector") {
      allowed({"scale", "offset"});
      o.kind = Operation::Kind::ViewVector;
      o.rgb = vec3(j, "scale", where, glm::vec3(1.0f), 0.0f, big);
      o.offset = vec3(j, "offset", where, glm::vec3(0.0f), -big, big);
    } else {
      fail(where + "/type", type,
           "unknown operation '" + type + "' (scale, add_unoccluded, hsv, gamma, falloff, remove_shadows, directional, gather_vector, view_vector)");
    }
    return o;
  }
};

}  // namespace

bool Operation::is_identity() const {
  switch (kind) {
    case Kind::Scale: return rgb == glm::vec3(1.0f);
    case Kind::AddUnoccluded: return rgb == glm::vec3(0.0f);
    case Kind::Hsv: return std::fmod(hue_degrees, 360.0f) == 0.0f && saturation == 1.0f && value == 1.0f;
    case Kind::Gamma: return gamma == 1.0f;
    case Kind::Falloff: return exponent == 2.0f;
    case Kind::RemoveShadows: return false;
    case Kind::Directional: return rgb == glm::vec3(1.0f);
    case Kind::GatherVector:
    case Kind::ViewVector: return rgb == glm::vec3(1.0f) && offset == glm::vec3(0.0f);
  }
  return false;
}

EditSpec parse_edit_spec_text(const std::string& text, const std::string& path) {
  Parser p{path, text};
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::parse_error& e) {
    // nlohmann reports a byte offset: turn it into line:column.
    std::size_t byte = std::min<std::size_t>(e.byte ? e.byte - 1 : 0, text.size());
    std::size_t line = 1 + std::size_t(std::count(text.begin(), text.begin() + std::ptrdiff_t(byte), '\n'));
    std::size_t column = byte - (text.rfind('\n', byte ? byte - 1 : 0) == std::string::npos ? 0 : text.rfind('\n', byte ? byte - 1 : 0) + 1) + 1;
    std::string what = e.what();
    auto cut = what.find("syntax error");
    throw InputError(path + ":" + std::to_string(line) + ":" + std::to_string(column),
                     "invalid JSON: " + (cut == std::string::npos ? what : what.substr(cut)));
  }
  if (!doc.is_object() || !doc.contains("edits") || !doc["edits"].is_array())
    throw InputError(path, "an edit specification is an object with an \"edits\" list");
  for (const auto& [k, v] : doc.items())
    if (k != "edits" && k != "version" && k != "comment") p.fail("/" + k, k, "unknown top-level key '" + k + "'");
  if (doc.contains("version") && doc["version"] != 1) p.fail("/version", "version", "unsupported version " + doc["version"].dump() + ", expected 1");
  EditSpec spec;
  spec.path = path;
  for (std::size_t i = 0; i < doc["edits"].size(); ++i) {
    const json& e = doc["edits"][i];
    std::string where = "/edits/" + std::to_string(i);
    if (!e.is_object() || !e.contains("op")) p.fail(where, "edits", "each edit needs an \"op\"");
    for (const auto& [k, v] : e.items())
      if (k != "name" && k != "view" && k != "gather" && k != "op") p.fail(where + "/" + k, k, "unknown key '" + k + "' in an edit");
    EditStep step;
    step.name = e.contains("name") && e["name"].is_string() ? e["name"].get<std::string>() : "edit " + std::to_string(i);
    step.view = e.contains("view") ? p.selection(e["view"], where + "/view") : Selection{};
    step.gather = e.contains("gather") ? p.selection(e["gather"], where + "/gather") : Selection{};
    step.op = p.operation(e["op"], where + "/op");
    spec.edits.push_back(std::move(step));
  }
  return spec;
}

EditSpec parse_edit_spec(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot be opened for reading");
  std::stringstream text;
  text << in.rdbuf();
  return parse_edit_spec_text(text.str(), path);
}

}  // namespace icheat
