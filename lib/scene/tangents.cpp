// Tangent generation (see tangents.h).
#include "scene/tangents.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace icheat {

namespace {

// Any unit vector perpendicular to n: the fallback where the coordinates give no direction.
glm::vec3 perpendicular(glm::vec3 n) {
  glm::vec3 a = std::abs(n.x) < 0.9f ? glm::vec3(1, 0, 0) : glm::vec3(0, 1, 0);
  return glm::normalize(glm::cross(a, n) == glm::vec3(0.0f) ? glm::vec3(0, 0, 1) : glm::cross(glm::cross(n, a), n));
}

}  // namespace

bool generate_tangents(MeshPrimitive& prim, int texcoord) {
  const auto& uv = texcoord == 1 ? prim.texcoords1 : prim.texcoords0;
  if (uv.size() != prim.positions.size() || prim.normals.size() != prim.positions.size()) return false;
  std::size_t corners = prim.indices.size();
  // Per corner: the face's tangent and handedness in the vertex normal's plane, weighted by
  // the corner's angle (MikkTSpace's weighting, so a vertex's frame does not depend on how
  // the faces around it are triangulated).
  std::vector<glm::vec3> corner_tangent(corners, glm::vec3(0.0f));
  std::vector<float> corner_sign(corners, 1.0f);
  for (std::size_t k = 0; k < corners; k += 3) {
    std::uint32_t i[3] = {prim.indices[k], prim.indices[k + 1], prim.indices[k + 2]};
    glm::vec3 p[3] = {prim.positions[i[0]], prim.positions[i[1]], prim.positions[i[2]]};
    glm::vec2 t[3] = {uv[i[0]], uv[i[1]], uv[i[2]]};
    glm::vec3 e1 = p[1] - p[0], e2 = p[2] - p[0];
    glm::vec2 d1 = t[1] - t[0], d2 = t[2] - t[0];
    float det = d1.x * d2.y - d2.x * d1.y;
    // ∂p/∂u and ∂p/∂v of the face (the direction of growing u and of growing glTF v).
    glm::vec3 dpdu(0.0f), dpdv(0.0f);
    if (std::abs(det) > 0.0f && std::isfinite(1.0f / det)) {
      dpdu = (e1 * d2.y - e2 * d1.y) / det;
      dpdv = (e2 * d1.x - e1 * d2.x) / det;
    }
    for (int c = 0; c < 3; ++c) {
      glm::vec3 n = prim.normals[i[c]];
      glm::vec3 a = p[(c + 1) % 3] - p[c], b = p[(c + 2) % 3] - p[c];
      float la = glm::length(a), lb = glm::length(b);
      float angle = (la > 0 && lb > 0) ? std::acos(std::clamp(glm::dot(a, b) / (la * lb), -1.0f, 1.0f)) : 0.0f;
      glm::vec3 tp = dpdu - n * glm::dot(n, dpdu);
      float len = glm::length(tp);
      if (len > 0 && std::isfinite(len)) corner_tangent[k + c] = tp / len * angle;
      // glTF's bitangent points along −v (the image's top): w = −1 where cross(n, t) runs along +v.
      corner_sign[k + c] = glm::dot(glm::cross(n, dpdu), dpdv) > 0 ? -1.0f : 1.0f;
    }
  }
  // One output vertex per (vertex, handedness); the first keeps the vertex's own index.
  std::map<std::pair<std::uint32_t, bool>, std::uint32_t> split;
  std::vector<glm::vec3> sum(prim.positions.size(), glm::vec3(0.0f));
  std::vector<float> sign(prim.positions.size(), 0.0f);
  std::vector<std::uint32_t> source(prim.positions.size());
  for (std::size_t v = 0; v < source.size(); ++v) source[v] = std::uint32_t(v);
  for (std::size_t k = 0; k < corners; ++k) {
    std::uint32_t v = prim.indices[k];
    bool positive = corner_sign[k] > 0;
    auto key = std::make_pair(v, positive);
    auto it = split.find(key);
    if (it == split.end()) {
      std::uint32_t target = v;
      if (sign[v] != 0.0f) {  // taken by the other handedness: a copy of the vertex
        target = std::uint32_t(sum.size());
        sum.push_back(glm::vec3(0.0f));
        sign.push_back(0.0f);
        source.push_back(v);
      }
      sign[target] = corner_sign[k];
      it = split.emplace(key, target).first;
    }
    sum[it->second] += corner_tangent[k];
    prim.indices[k] = it->second;
  }
  for (std::size_t v = prim.positions.size(); v < source.size(); ++v) {
    std::uint32_t s = source[v];
    prim.positions.push_back(prim.positions[s]);
    prim.normals.push_back(prim.normals[s]);
    if (!prim.texcoords0.empty()) prim.texcoords0.push_back(prim.texcoords0[s]);
    if (!prim.texcoords1.empty()) prim.texcoords1.push_back(prim.texcoords1[s]);
  }
  prim.tangents.resize(prim.positions.size());
  for (std::size_t v = 0; v < prim.positions.size(); ++v) {
    glm::vec3 n = prim.normals[v];
    float len = glm::length(sum[v]);
    glm::vec3 t = (len > 0 && std::isfinite(len)) ? sum[v] / len
                  : glm::length(n) > 0                ? perpendicular(n)
                                                      : glm::vec3(1, 0, 0);
    prim.tangents[v] = glm::vec4(t, sign[v] != 0.0f ? sign[v] : 1.0f);
  }
  return true;
}

}  // namespace icheat
