// SceneAsset queries (transforms, animation, cameras) and SceneFrame: the scene at one
// time, flattened into world-space triangles with an Embree 3 BVH.
#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <glm/gtc/matrix_transform.hpp>
#include <mutex>

#include "core/error.h"
#include "core/hash.h"
#include "core/math.h"
#include "scene/scene.h"

namespace icheat {

// ---------------------------------------------------------------- cameras

Ray Camera::generate_ray(float px, float py, int width, int height) const {
  // The image's own aspect ratio keeps pixels square; glTF's aspectRatio is advisory.
  float aspect = float(width) / float(height);
  float tan_half = std::tan(0.5f * yfov);
  float x = (2.0f * px / float(width) - 1.0f) * tan_half * aspect;
  float y = (1.0f - 2.0f * py / float(height)) * tan_half;
  glm::vec3 dir_camera = glm::normalize(glm::vec3(x, y, -1.0f));
  Ray r;
  r.origin = position();
  r.direction = glm::normalize(glm::mat3(camera_to_world) * dir_camera);
  return r;
}

const char* light_units_name(LightUnits units) {
  switch (units) {
    case LightUnits::Spec: return "spec";
    case LightUnits::Compat: return "compat";
    case LightUnits::Raw: return "raw";
  }
  return "spec";
}

double radiometric_intensity(double intensity, LightType type, LightUnits units) {
  // The inverse of what Blender's exporter writes for a light of W watts (point, spot) or
  // S W/m² (sun): Spec W/(4π)·683 and S·683, Compat W/(4π) and S, Raw W and S.
  switch (units) {
    case LightUnits::Spec: return intensity / kLumensPerWatt;
    case LightUnits::Compat: return intensity;
    case LightUnits::Raw: return type == LightType::Directional ? intensity : intensity / (4.0 * kPiD);
  }
  return intensity;
}

Camera look_at_camera(glm::vec3 eye, glm::vec3 target, glm::vec3 up, float yfov) {
  glm::vec3 back = eye - target;
  if (!(glm::length(back) > 0.0f)) throw UsageError("camera eye and target coincide");
  back = glm::normalize(back);
  glm::vec3 right = glm::cross(up, back);
  if (!(glm::length(right) > 1e-6f)) throw UsageError("camera up vector is parallel to the view direction");
  right = glm::normalize(right);
  glm::vec3 true_up = glm::cross(back, right);
  Camera c;
  c.name = "command-line";
  c.camera_to_world = glm::mat4(glm::vec4(right, 0), glm::vec4(true_up, 0), glm::vec4(back, 0), glm::vec4(eye, 1));
  c.yfov = yfov;
  return c;
}

// ---------------------------------------------------------------- animation

namespace {

glm::quat to_quat(glm::vec4 v) { return glm::quat(v.w, v.x, v.y, v.z); }

// The channel's value at `time` (glTF spec, Appendix C: interpolation).
glm::vec4 sample_channel(const AnimationChannel& ch, float time) {
  const auto& t = ch.times;
  bool cubic = ch.interpolation == Interpolation::CubicSpline;
  auto value = [&](std::size_t k) { return cubic ? ch.values[3 * k + 1] : ch.values[k]; };
  if (time <= t.front()) return value(0);
  if (time >= t.back()) return value(t.size() - 1);
  std::size_t k = std::size_t(std::upper_bound(t.begin(), t.end(), time) - t.begin()) - 1;
  float dt = t[k + 1] - t[k];
  float s = (time - t[k]) / dt;
  switch (ch.interpolation) {
    case Interpolation::Step: return value(k);
    case Interpolation::Linear:
      if (ch.path == AnimatedPath::Rotation) {
        glm::quat q = glm::slerp(to_quat(value(k)), to_quat(value(k + 1)), s);
        return {q.x, q.y, q.z, q.w};
      }
      return glm::mix(value(k), value(k + 1), s);
    case Interpolation::CubicSpline: {
      float s2 = s * s, s3 = s2 * s;
      glm::vec4 p0 = ch.values[3 * k + 1], m0 = ch.values[3 * k + 2] * dt;
      glm::vec4 p1 = ch.values[3 * (k + 1) + 1], m1 = ch.values[3 * (k + 1)] * dt;
      glm::vec4 p = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1;
      if (ch.path == AnimatedPath::Rotation) {
        float len = glm::length(p);
        return len > 0 ? p / len : value(k);
      }
      return p;
    }
  }
  return value(k);
}

}  // namespace

int SceneAsset::find_node(const std::string& name) const {
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].name == name) return int(i);
  return -1;
}

std::vector<glm::mat4> SceneAsset::world_transforms(double time) const {
  std::vector<glm::vec3> translation(nodes.size()), scale(nodes.size());
  std::vector<glm::quat> rotation(nodes.size());
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    translation[i] = nodes[i].translation;
    rotation[i] = nodes[i].rotation;
    scale[i] = nodes[i].scale;
  }
  for (const auto& anim : animations)
    for (const auto& ch : anim.channels) {
      glm::vec4 v = sample_channel(ch, float(time));
      if (ch.path == AnimatedPath::Translation) translation[ch.node] = glm::vec3(v);
      else if (ch.path == AnimatedPath::Scale) scale[ch.node] = glm::vec3(v);
      else rotation[ch.node] = glm::normalize(to_quat(v));
    }
  std::vector<glm::mat4> world(nodes.size(), glm::mat4(1.0f));
  std::function<void(int, const glm::mat4&)> visit = [&](int n, const glm::mat4& parent) {
    glm::mat4 local;
    if (nodes[n].has_matrix) {
      local = nodes[n].matrix;
    } else {
      local = glm::translate(glm::mat4(1.0f), translation[n]) * glm::mat4_cast(rotation[n]) *
              glm::scale(glm::mat4(1.0f), scale[n]);
    }
    world[n] = parent * local;
    for (int c : nodes[n].children) visit(c, world[n]);
  };
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].parent < 0) visit(int(i), glm::mat4(1.0f));
  return world;
}

std::vector<int> SceneAsset::camera_nodes() const {
  std::vector<int> out;
  for (std::size_t i = 0; i < nodes.size(); ++i)
    if (nodes[i].camera >= 0 && nodes[i].in_scene) out.push_back(int(i));
  return out;
}

std::optional<Camera> SceneAsset::camera(const std::string& selector, double time) const {
  auto candidates = camera_nodes();
  int chosen = -1;
  if (selector.empty()) {
    if (candidates.empty()) return std::nullopt;
    chosen = candidates.front();
  } else {
    for (int n : candidates)
      if (nodes[n].name == selector || cameras[nodes[n].camera].name == selector) chosen = n;
    if (chosen < 0 && std::all_of(selector.begin(), selector.end(), ::isdigit)) {
      std::size_t index = std::stoul(selector);
      if (index < candidates.size()) chosen = candidates[index];
    }
    if (chosen < 0) {
      std::string names;
      for (int n : candidates) names += (names.empty() ? "" : ", ") + nodes[n].name;
      throw InputError(path, "no camera '" + selector + "' (cameras: " + (names.empty() ? "none" : names) + ")");
    }
  }
  const CameraDef& def = cameras[nodes[chosen].camera];
  if (def.yfov <= 0) throw InputError(path, "camera '" + nodes[chosen].name + "' is not perspective");
  glm::mat4 m = world_transforms(time)[chosen];
  Camera c;
  c.name = nodes[chosen].name;
  // Drop any scale of the camera node: only its position and orientation matter.
  glm::vec3 x = glm::normalize(glm::vec3(m[0])), y = glm::vec3(m[1]);
  y = glm::normalize(y - glm::dot(y, x) * x);
  glm::vec3 z = glm::cross(x, y);
  c.camera_to_world = glm::mat4(glm::vec4(x, 0), glm::vec4(y, 0), glm::vec4(z, 0), m[3]);
  c.yfov = def.yfov;
  return c;
}

std::uint64_t frame_state_key(const SceneAsset& asset, const Camera& camera, double time) {
  // Exact float bits: an animation held still evaluates to the same bits, and anything else
  // is a new state.
  std::vector<float> state;
  state.reserve(17 + 16 * asset.shapes.size());
  const float* c = &camera.camera_to_world[0][0];
  state.insert(state.end(), c, c + 16);
  state.push_back(camera.yfov);
  std::vector<glm::mat4> world = asset.world_transforms(time);
  for (const Shape& shape : asset.shapes) {
    const float* m = &world[std::size_t(shape.node)][0][0];
    state.insert(state.end(), m, m + 16);
  }
  return hash_bytes(state.data(), state.size() * sizeof(float));
}

Camera camera_at(const SceneAsset& asset, const Camera& recorded, double time) {
  for (int n : asset.camera_nodes())
    if (asset.nodes[std::size_t(n)].name == recorded.name) {
      std::optional<Camera> camera = asset.camera(recorded.name, time);
      if (camera && camera->name == recorded.name) return *camera;
    }
  return recorded;
}

std::size_t SceneAsset::triangle_count() const {
  std::size_t n = 0;
  for (const auto& s : shapes) n += s.triangle_count;
  return n;
}

// ---------------------------------------------------------------- frame

namespace {

RTCDevice shared_device() {
  static std::once_flag once;
  static RTCDevice device = nullptr;
  std::call_once(once, [] {
    device = rtcNewDevice("verbose=0");
    if (!device) throw RuntimeError("", "cannot create the Embree device");
  });
  return device;
}

}  // namespace

struct SceneFrame::EmbreeState {
  RTCScene scene = nullptr;
  ~EmbreeState() {
    if (scene) rtcReleaseScene(scene);
  }
};

namespace {
// An emissive texture's mean: the weight of its triangles' pick by power.
glm::vec3 mean_texel(const Texture& t) {
  glm::dvec3 sum(0.0);
  for (const auto& v : t.texels) sum += glm::dvec3(v);
  return t.texels.empty() ? glm::vec3(1.0f) : glm::vec3(sum / double(t.texels.size()));
}
}  // namespace

SceneFrame::SceneFrame(const SceneAsset& asset, double time)
    : asset_(&asset), time_(time), embree_(std::make_unique<EmbreeState>()) {
  auto world = asset.world_transforms(time);
  for (std::size_t si = 0; si < asset.shapes.size(); ++si) {
    const Shape& shape = asset.shapes[si];
    const MeshPrimitive& prim = asset.meshes[shape.mesh].primitives[shape.primitive];
    glm::mat4 m = world[shape.node];
    glm::mat3 normal_matrix = glm::transpose(glm::inverse(glm::mat3(m)));
    // A mirroring transform flips the winding; keep front faces front.
    bool mirrored = glm::determinant(glm::mat3(m)) < 0;
    auto base = std::uint32_t(positions.size());
    for (std::size_t v = 0; v < prim.positions.size(); ++v) {
      positions.push_back(glm::vec3(m * glm::vec4(prim.positions[v], 1.0f)));
      glm::vec3 n = normal_matrix * prim.normals[v];
      float len = glm::length(n);
      normals.push_back(len > 0 && std::isfinite(len) ? n / len : glm::vec3(0.0f));
      texcoords0.push_back(prim.texcoords0.empty() ? glm::vec2(0.0f) : prim.texcoords0[v]);
      texcoords1.push_back(prim.texcoords1.empty() ? glm::vec2(0.0f) : prim.texcoords1[v]);
      glm::vec4 t(0.0f);
      if (!prim.tangents.empty()) {
        // Tangents follow the surface (not the normal matrix); a mirror flips the handedness.
        glm::vec3 tw = glm::mat3(m) * glm::vec3(prim.tangents[v]);
        float tl = glm::length(tw);
        if (tl > 0 && std::isfinite(tl)) t = glm::vec4(tw / tl, (prim.tangents[v].w < 0) != mirrored ? -1.0f : 1.0f);
      }
      tangents.push_back(t);
    }
    for (std::size_t k = 0; k < prim.indices.size(); k += 3) {
      glm::uvec3 tri(base + prim.indices[k], base + prim.indices[k + 1], base + prim.indices[k + 2]);
      if (mirrored) std::swap(tri.y, tri.z);
      triangles.push_back(tri);
      triangle_shape.push_back(std::uint32_t(si));
    }
  }
  // Lights at this frame: node position and -z direction.
  for (std::size_t n = 0; n < asset.nodes.size(); ++n) {
    const Node& node = asset.nodes[n];
    if (node.light < 0 || !node.in_scene) continue;
    PunctualLight l = asset.lights[node.light];
    if (l.name.empty()) l.name = node.name;
    l.node_name = node.name;
    l.position = glm::vec3(world[n][3]);
    glm::vec3 d = -glm::vec3(world[n][2]);
    l.direction = glm::length(d) > 0 ? glm::normalize(d) : glm::vec3(0, 0, -1);
    lights.push_back(l);
  }
  // Bounds and scale (for relative epsilons).
  if (!positions.empty()) {
    bounds_min = bounds_max = positions[0];
    for (auto& p : positions) {
      bounds_min = glm::min(bounds_min, p);
      bounds_max = glm::max(bounds_max, p);
    }
    scene_scale = std::max(glm::length(bounds_max - bounds_min), 1e-30f);
  }
  // Emissive triangles, picked by emitted power.
  double total = 0;
  for (std::uint32_t t = 0; t < triangles.size(); ++t) {
    const Material& mat = asset.material(asset.shapes[triangle_shape[t]].material);
    if (!mat.emissive()) continue;
    glm::vec3 a = positions[triangles[t].x], b = positions[triangles[t].y], c = positions[triangles[t].z];
    float area = 0.5f * glm::length(glm::cross(b - a, c - a));
    if (!(area > 0)) continue;
    glm::vec3 radiance = mat.emission;
    bool textured = mat.emissive_texture.present();
    if (textured) radiance *= mean_texel(asset.textures[std::size_t(mat.emissive_texture.texture)]);
    emitters.push_back({t, radiance, area, mat.double_sided, textured});
    total += double(luminance(radiance)) * area * (mat.double_sided ? 2 : 1);
    emitter_cdf.push_back(float(total));
  }
  // An emissive texture black everywhere emits nothing: no power, no pick.
  if (!(total > 0)) {
    emitters.clear();
    emitter_cdf.clear();
  }
  for (auto& c : emitter_cdf) c = float(c / total);
  if (!emitter_cdf.empty()) emitter_cdf.back() = 1.0f;

  RTCDevice device = shared_device();
  embree_->scene = rtcNewScene(device);
  rtcSetSceneFlags(embree_->scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(embree_->scene, RTC_BUILD_QUALITY_HIGH);
  if (!triangles.empty()) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                           3 * sizeof(float), positions.size()));
    for (std::size_t v = 0; v < positions.size(); ++v) {
      vb[3 * v] = positions[v].x;
      vb[3 * v + 1] = positions[v].y;
      vb[3 * v + 2] = positions[v].z;
    }
    auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                              3 * sizeof(unsigned), triangles.size()));
    for (std::size_t t = 0; t < triangles.size(); ++t) {
      ib[3 * t] = triangles[t].x;
      ib[3 * t + 1] = triangles[t].y;
      ib[3 * t + 2] = triangles[t].z;
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometry(embree_->scene, geom);
    rtcReleaseGeometry(geom);
  }
  rtcCommitScene(embree_->scene);
}

SceneFrame::~SceneFrame() = default;

std::optional<Hit> SceneFrame::intersect(const Ray& ray, float tmin, float tmax) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh{};
  rh.ray.org_x = ray.origin.x;
  rh.ray.org_y = ray.origin.y;
  rh.ray.org_z = ray.origin.z;
  rh.ray.dir_x = ray.direction.x;
  rh.ray.dir_y = ray.direction.y;
  rh.ray.dir_z = ray.direction.z;
  rh.ray.tnear = tmin;
  rh.ray.tfar = tmax;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(embree_->scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  return Hit{rh.ray.tfar, rh.hit.primID, rh.hit.u, rh.hit.v};
}

bool SceneFrame::occluded(glm::vec3 origin, glm::vec3 direction, float tmin, float tmax) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay r{};
  r.org_x = origin.x;
  r.org_y = origin.y;
  r.org_z = origin.z;
  r.dir_x = direction.x;
  r.dir_y = direction.y;
  r.dir_z = direction.z;
  r.tnear = tmin;
  r.tfar = tmax;
  r.mask = 0xFFFFFFFFu;
  rtcOccluded1(embree_->scene, &context, &r);
  return r.tfar < 0.0f;  // Embree sets tfar = -inf on a hit
}

bool SceneFrame::visibility_segment(glm::vec3 a, glm::vec3 na, glm::vec3 b, glm::vec3 nb, glm::vec3& origin,
                                    glm::vec3& direction, float& length) const {
  glm::vec3 d = b - a;
  float eps = 1e-5f * scene_scale;
  // Offset each end to the side of its surface the segment leaves from.
  glm::vec3 oa = a + (glm::dot(na, d) >= 0 ? na : -na) * eps;
  glm::vec3 ob = b + (glm::dot(nb, -d) >= 0 ? nb : -nb) * eps;
  glm::vec3 seg = ob - oa;
  float len = glm::length(seg);
  if (!(len > 2 * eps)) return false;  // touching points: nothing fits between them
  origin = oa;
  direction = seg / len;
  length = len - eps;
  return true;
}

bool SceneFrame::visible(glm::vec3 a, glm::vec3 na, glm::vec3 b, glm::vec3 nb) const {
  glm::vec3 origin, direction;
  float length;
  if (!visibility_segment(a, na, b, nb, origin, direction, length)) return true;
  return !occluded(origin, direction, 0.0f, length);
}

void SceneFrame::occluded16(ShadowPacket16& p) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRay16 rays;
  for (int k = 0; k < 16; ++k) {
    rays.org_x[k] = p.ox[k];
    rays.org_y[k] = p.oy[k];
    rays.org_z[k] = p.oz[k];
    rays.dir_x[k] = p.dx[k];
    rays.dir_y[k] = p.dy[k];
    rays.dir_z[k] = p.dz[k];
    rays.tnear[k] = 0.0f;
    rays.tfar[k] = p.tmax[k];
    rays.time[k] = 0.0f;
    rays.mask[k] = 0xFFFFFFFFu;
    rays.id[k] = unsigned(k);
    rays.flags[k] = 0;
  }
  alignas(64) int valid[16];
  for (int k = 0; k < 16; ++k) valid[k] = p.valid[k];
  rtcOccluded16(valid, embree_->scene, &context, &rays);
  for (int k = 0; k < 16; ++k) p.occluded[k] = p.valid[k] && rays.tfar[k] < 0.0f;
}

TexCoords SceneFrame::texcoords_at(std::uint32_t triangle, float b1, float b2) const {
  const glm::uvec3& tri = triangles[triangle];
  float b0 = 1.0f - b1 - b2;
  return {b0 * texcoords0[tri.x] + b1 * texcoords0[tri.y] + b2 * texcoords0[tri.z],
          b0 * texcoords1[tri.x] + b1 * texcoords1[tri.y] + b2 * texcoords1[tri.z]};
}

SurfacePoint SceneFrame::surface(std::uint32_t triangle, float b1, float b2) const {
  SurfacePoint sp;
  const glm::uvec3& tri = triangles[triangle];
  float b0 = 1.0f - b1 - b2;
  glm::vec3 a = positions[tri.x], b = positions[tri.y], c = positions[tri.z];
  sp.position = b0 * a + b1 * b + b2 * c;
  sp.geometric_normal = glm::normalize(glm::cross(b - a, c - a));
  sp.uv = texcoords_at(triangle, b1, b2);
  sp.triangle = triangle;
  sp.shape = int(triangle_shape[triangle]);
  const Shape& shape = asset_->shapes[sp.shape];
  sp.material = shape.material;
  sp.node = shape.node;
  glm::vec3 ns = b0 * normals[tri.x] + b1 * normals[tri.y] + b2 * normals[tri.z];
  float len = glm::length(ns);
  ns = len > 1e-6f ? ns / len : sp.geometric_normal;
  float flip = glm::dot(ns, sp.geometric_normal) < 0 ? -1.0f : 1.0f;
  const Material& mat = asset_->material(sp.material);
  if (mat.normal_texture.present()) {
    // glTF's tangent frame: T the interpolated tangent made perpendicular to the
    // interpolated normal N, B = cross(N, T)·w; the texel's normal is T x + B y + N z.
    glm::vec3 t = b0 * glm::vec3(tangents[tri.x]) + b1 * glm::vec3(tangents[tri.y]) + b2 * glm::vec3(tangents[tri.z]);
    t -= ns * glm::dot(ns, t);
    float tl = glm::length(t);
    if (tl > 1e-6f) {
      t /= tl;
      float w = tangents[tri.x].w + tangents[tri.y].w + tangents[tri.z].w < 0 ? -1.0f : 1.0f;
      glm::vec3 m = tangent_space_normal(mat, asset_->textures, sp.uv);
      glm::vec3 mapped = t * m.x + glm::cross(ns, t) * (w * m.y) + ns * m.z;
      float ml = glm::length(mapped);
      if (ml > 1e-6f && std::isfinite(ml)) ns = mapped / ml;
    }
  }
  sp.shading_normal = ns * flip;
  return sp;
}

std::pair<std::size_t, float> SceneFrame::pick_emitter(float u) const {
  std::size_t i = std::size_t(std::upper_bound(emitter_cdf.begin(), emitter_cdf.end(), u) - emitter_cdf.begin());
  i = std::min(i, emitter_cdf.size() - 1);
  float prev = i ? emitter_cdf[i - 1] : 0.0f;
  return {i, emitter_cdf[i] - prev};
}

}  // namespace icheat
