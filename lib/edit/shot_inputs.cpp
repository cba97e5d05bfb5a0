// Keyframe input loading with the belongs-together checks.
#include "edit/shot_inputs.h"

#include "core/error.h"
#include "core/hash.h"

namespace icheat {

ShotInputs load_shot_inputs(const std::string& scene, const std::string& gather, const std::string& transport) {
  ShotInputs s;
  s.asset = SceneAsset::load(scene);
  // Kinds first, so a wrong file gets "expected kind", not a hash mismatch.
  Container g = Container::open(gather, "gather");
  Container t = Container::open(transport, "transport");
  if (g.header_field("scene_hash").get<std::string>() != hex64(s.asset.content_hash))
    throw InputError(gather, "was made from another scene than " + scene + " (scene hash " +
                                 g.header_field("scene_hash").get<std::string>() + ", the scene has " +
                                 hex64(s.asset.content_hash) + ")");
  s.gather_hash = content_hash_hex(g);
  s.transport_hash = content_hash_hex(t);
  check_made_from(t, "gather", g, "was computed from another gather set", true);
  auto rows = t.header_field("rows").get<std::vector<std::size_t>>();
  if (rows.size() != 2 || rows[0] != 0 || rows[1] != t.header_field("view_count").get<std::size_t>())
    throw InputError(transport, "is a shard (rows " + t.header_field("rows").dump() + "); merge the shards first");
  s.gather = read_gather_set(g);
  s.transport = read_transport_file(t);
  double fps = t.header_field("fps").get<double>();
  int frame = t.header_field("frame").get<int>();
  s.frame = std::make_unique<SceneFrame>(s.asset, double(frame) / fps);
  evaluate_gather_set(s.gather, *s.frame);
  restore_view_surfaces(s.transport.views, *s.frame, transport);
  auto m = t.header_field("camera_to_world").get<std::vector<float>>();
  if (m.size() != 16) throw InputError(transport, "header camera_to_world needs 16 numbers");
  for (int k = 0; k < 16; ++k) s.camera.camera_to_world[k / 4][k % 4] = m[std::size_t(k)];
  s.camera.yfov = t.header_field("yfov").get<float>();
  s.camera.name = t.header_field("camera").get<std::string>();
  return s;
}

}  // namespace icheat
