// The constants and colour weights every stage shares: one definition of π and of
// luminance, so that no two files round them differently.
#pragma once

#include <glm/glm.hpp>
#include <numbers>

namespace icheat {

inline constexpr float kPi = std::numbers::pi_v<float>;
inline constexpr double kPiD = std::numbers::pi;

// Rec. 709 luminance of linear RGB.
inline float luminance(glm::vec3 c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

}  // namespace icheat
