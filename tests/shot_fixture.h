// Test fixture: the small in-memory shots the pipeline tests build (a scene, its frame at t = 0, the shot camera, a
// gather set and the view samples, made the way precompute-transport makes them), and where the scenes are.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "sampling/gather.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"

namespace icheat::test {

// A bundled scene, scenes/NAME/NAME.gltf.
inline std::string scene_file(const std::string& name) {
  return std::string(ICHEAT_SOURCE_DIR) + "/scenes/" + name + "/" + name + ".gltf";
}
// An analytic test scene, tests/scenes/NAME/NAME.gltf.
inline std::string test_scene_file(const std::string& name) {
  return std::string(ICHEAT_SOURCE_DIR) + "/tests/scenes/" + name + "/" + name + ".gltf";
}

// The frame keeps a pointer to the asset: build a Shot where it stays (load_shot fills one in place).
struct Shot {
  SceneAsset asset;
  std::unique_ptr<SceneFrame> frame;
  Camera camera;
  GatherSet gather;
  ViewSet views;
};

// Loads `file`, lets `adjust` change the asset before the frame is built (e.g. scale the scene), and makes m gather
// samples (seed `gather_seed`) and the w×h view samples of the scene's default camera.
// make_shot does the same for an asset already loaded.
inline void make_shot(Shot& s, SceneAsset asset, std::size_t m, int w, int h, std::uint64_t gather_seed = 7) {
  s.asset = std::move(asset);
  s.frame = std::make_unique<SceneFrame>(s.asset, 0.0);
  s.camera = *s.asset.camera("", 0.0);
  s.gather = make_gather_set(*s.frame, m, gather_seed);
  s.views = trace_view_samples(*s.frame, s.camera, w, h);
}
inline void load_shot(Shot& s, const std::string& file, std::size_t m, int w, int h, std::uint64_t gather_seed = 7,
                      const std::function<void(SceneAsset&)>& adjust = {}) {
  SceneAsset asset = SceneAsset::load(file);
  if (adjust) adjust(asset);
  make_shot(s, std::move(asset), m, w, h, gather_seed);
}

}  // namespace icheat::test
