#pragma once

#include <cmath>

namespace clearance::planning::internal {

// One multiply-add, fused where the machine has the instruction. Code that must give the same
// floats one state at a time and eight lanes at a time (Kinematics and KinematicsBatch,
// SelfCollision's two tests) spells out every product this way and in the same order: a
// compiler's own contraction choices could differ between a scalar and a vector loop.
inline double Fma(double a, double b, double c) {
#if defined(__FMA__)
  return std::fma(a, b, c);
#else
  return a * b + c;  // no fused instruction, so nothing contracts either
#endif
}
inline float Fma(float a, float b, float c) {
#if defined(__FMA__)
  return std::fma(a, b, c);
#else
  return a * b + c;
#endif
}

}  // namespace clearance::planning::internal
