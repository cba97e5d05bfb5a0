// Selection weights.
#include "edit/selection.h"


#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>

#include "core/error.h"
#include "core/math.h"

namespace icheat {
namespace {

// What a selection looks at, per point.
struct Points {
  std::vector<int> node, material;
  std::vector<glm::vec3> position;
  std::vector<int> pixel;  // view samples: pixel index; gather: -1 (masks project them)
  int width = 0, height = 0;
  bool is_gather = false;
};

struct Mask {
  int width = 0, height = 0;
  std::vector<float> value;
};

Mask load_mask(const std::string& path, const SelectionContext& c) {
  if (!c.read_image) throw std::logic_error("a painted-mask selection needs SelectionContext::read_image");
  FloatImage img = c.read_image(path, c.spec_path);
  Mask m;
  m.width = img.width;
  m.height = img.height;
  m.value.resize(std::size_t(img.width) * img.height);
  std::size_t k = std::size_t(img.channels);
  for (std::size_t p = 0; p < m.value.size(); ++p) {
    // Grey level: the first channel, or Rec.709 luminance of RGB (painted masks).
    const float* px = &img.pixels[p * k];
    float v = k >= 3 ? luminance(glm::vec3(px[0], px[1], px[2])) : px[0];
    if (!std::isfinite(v)) throw InputError(path, "mask holds a non-finite value at pixel " + std::to_string(p));
    m.value[p] = std::clamp(v, 0.0f, 1.0f);
  }
  return m;
}

float soft(float outside, float falloff) {
  if (outside <= 0) return 1.0f;
  if (falloff <= 0) return 0.0f;
  float t = std::clamp(1.0f - outside / falloff, 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);  // smoothstep: weights stay smooth, not binary
}

std::vector<bool> subtree_nodes(const SceneAsset& a, const std::vector<std::string>& names, const SelectionContext& c,
                                const std::string& where, const std::string& location) {
  std::vector<bool> chosen(a.nodes.size(), false);
  std::function<void(int)> mark = [&](int n) {
    chosen[std::size_t(n)] = true;
    for (int child : a.nodes[std::size_t(n)].children) mark(child);
  };
  for (const auto& name : names) {
    int n = a.find_node(name);
    if (n < 0) {
      std::string known;
      for (auto& node : a.nodes)
        if (node.mesh >= 0 || !node.children.empty()) known += (known.empty() ? "" : ", ") + node.name;
      throw InputError(location.empty() ? c.spec_path : location, where + ": unknown object '" + name + "' (objects: " + known + ")");
    }
    mark(n);
  }
  return chosen;
}

std::vector<float> evaluate(const Selection& s, const SelectionContext& c, const Points& pts) {
  std::size_t n = pts.position.size();
  std::vector<float> w(n, 0.0f);
  switch (s.kind) {
    case Selection::Kind::All: std::fill(w.begin(), w.end(), 1.0f); break;
    case Selection::Kind::Objects: {
      auto chosen = subtree_nodes(c.asset, s.names, c, s.where, s.location);
      for (std::size_t i = 0; i < n; ++i) w[i] = pts.node[i] >= 0 && chosen[std::size_t(pts.node[i])] ? 1.0f : 0.0f;
    } break;
    case Selection::Kind::Materials: {
      std::vector<bool> chosen(c.asset.materials.size(), false);
      for (const auto& name : s.names) {
        bool found = false;
        for (std::size_t k = 0; k < c.asset.materials.size(); ++k)
          if (c.asset.materials[k].name == name) chosen[k] = found = true;
        if (!found) {
          std::string known;
          for (auto& m : c.asset.materials) known += (known.empty() ? "" : ", ") + m.name;
          throw InputError(s.location.empty() ? c.spec_path : s.location, s.where + ": unknown material '" + name + "' (materials: " + known + ")");
        }
      }
      for (std::size_t i = 0; i < n; ++i) w[i] = pts.material[i] >= 0 && chosen[std::size_t(pts.material[i])] ? 1.0f : 0.0f;
    } break;
    case Selection::Kind::Mask: {
      Mask mask = load_mask(s.mask_path, c);
      if (!pts.is_gather) {
        // A mask is an image over the frame, not over pixels: painted at one size, it is resampled (box filter
        // down, bilinear up) to the shot's, so one spec serves every --res of the same framing.
        FloatImage grey{mask.width, mask.height, 1, {"Y"}, mask.value};
        if (!same_aspect(grey, pts.width, pts.height))
          throw InputError(s.mask_path, "mask is " + std::to_string(mask.width) + "x" + std::to_string(mask.height) +
                                            ", the shot's view samples are " + std::to_string(pts.width) + "x" +
                                            std::to_string(pts.height) + ": another aspect ratio, so it cannot be "
                                            "resampled to the shot (" + c.spec_path + " " + s.where + ")");
        if (mask.width != pts.width || mask.height != pts.height) {
          mask.value = resample(grey, pts.width, pts.height).pixels;
          mask.width = pts.width;
          mask.height = pts.height;
        }
        for (std::size_t i = 0; i < n; ++i) w[i] = mask.value[std::size_t(pts.pixel[i])];
        break;
      }
      // Gather samples take the mask value where the mask's camera sees them, so surfaces
      // the shot camera does not see can be painted from another camera.
      Camera cam = c.shot_camera;
      if (!s.camera.empty()) {
        auto named = c.asset.camera(s.camera, c.time);
        if (!named) throw InputError(c.spec_path, s.where + ": no camera '" + s.camera + "'");
        cam = *named;
      }
      glm::mat4 world_to_camera = glm::inverse(cam.camera_to_world);
      float tan_half = std::tan(0.5f * cam.yfov), aspect = float(mask.width) / float(mask.height);
      for (std::size_t i = 0; i < n; ++i) {
        glm::vec3 q = glm::vec3(world_to_camera * glm::vec4(pts.position[i], 1.0f));
        if (q.z >= 0) continue;  // behind the camera
        float x = (q.x / -q.z) / (tan_half * aspect), y = (q.y / -q.z) / tan_half;
        if (std::abs(x) > 1 || std::abs(y) > 1) continue;
        int px = std::min(mask.width - 1, int((x + 1) * 0.5f * float(mask.width)));
        int py = std::min(mask.height - 1, int((1 - y) * 0.5f * float(mask.height)));
        glm::vec3 eye = cam.position(), d = pts.position[i] - eye;
        float len = glm::length(d);
        if (!(len > 0)) continue;
        if (c.frame.occluded(eye, d / len, 0.0f, len * (1.0f - 1e-4f))) continue;  // hidden from that camera
        w[i] = mask.value[std::size_t(py) * std::size_t(mask.width) + std::size_t(px)];
      }
    } break;
    case Selection::Kind::Sphere:
      for (std::size_t i = 0; i < n; ++i) w[i] = soft(glm::length(pts.position[i] - s.center) - s.radius, s.falloff);
      break;
    case Selection::Kind::Box:
      for (std::size_t i = 0; i < n; ++i) {
        glm::vec3 outside = glm::max(glm::max(s.box_min - pts.position[i], pts.position[i] - s.box_max), glm::vec3(0.0f));
        w[i] = soft(glm::length(outside), s.falloff);
      }
      break;
    case Selection::Kind::Not: {
      auto inner = evaluate(s.children[0], c, pts);
      for (std::size_t i = 0; i < n; ++i) w[i] = 1.0f - inner[i];
    } break;
    case Selection::Kind::AllOf:
    case Selection::Kind::AnyOf: {
      std::fill(w.begin(), w.end(), s.kind == Selection::Kind::AllOf ? 1.0f : 0.0f);
      for (const auto& child : s.children) {
        auto cw = evaluate(child, c, pts);
        for (std::size_t i = 0; i < n; ++i) w[i] = s.kind == Selection::Kind::AllOf ? w[i] * cw[i] : std::max(w[i], cw[i]);
      }
    } break;
  }
  return w;
}

}  // namespace

std::vector<float> view_weights(const Selection& s, const SelectionContext& c, const ViewSet& views) {
  Points p;
  p.width = views.width;
  p.height = views.height;
  for (const auto& v : views.samples) {
    p.node.push_back(v.surface.node);
    p.material.push_back(v.surface.material);
    p.position.push_back(v.surface.position);
    p.pixel.push_back(int(v.pixel));
  }
  return evaluate(s, c, p);
}

std::vector<float> gather_weights(const Selection& s, const SelectionContext& c, const GatherSet& g) {
  Points p;
  p.is_gather = true;
  p.node.assign(g.node.begin(), g.node.end());
  p.material.assign(g.material.begin(), g.material.end());
  p.position = g.position;
  p.pixel.assign(g.size(), -1);
  return evaluate(s, c, p);
}

std::vector<float> node_weights(const Selection& s, const SelectionContext& c) {
  Points p;
  p.is_gather = true;
  for (std::size_t k = 0; k < c.asset.nodes.size(); ++k) {
    p.node.push_back(int(k));
    p.material.push_back(-1);
    p.position.push_back(glm::vec3(0.0f));
    p.pixel.push_back(-1);
  }
  if (s.kind != Selection::Kind::All && s.kind != Selection::Kind::Objects && s.kind != Selection::Kind::Not &&
      s.kind != Selection::Kind::AllOf && s.kind != Selection::Kind::AnyOf)
    throw InputError(c.spec_path, s.where + ": occluders are selected by objects (or all / not / all_of / any_of)");
  return evaluate(s, c, p);
}

}  // namespace icheat
