// Rotation vectors: exp3 / log3. Reference: runtime/control/so3.py (same branches, same constants).
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace motorik {

// Rotation vector ω θ (3) [rad] of a rotation matrix R, accurate near 0 and near π.
inline Eigen::Vector3d log3(const Eigen::Matrix3d& R) {
  double c = 0.5 * (R(0, 0) + R(1, 1) + R(2, 2) - 1.0);
  c = std::min(1.0, std::max(-1.0, c));
  const Eigen::Vector3d axis(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));  // 2 sin(θ) ω
  const double theta = std::acos(c);
  if (theta < 1e-6) return 0.5 * axis;
  if (M_PI - theta > 1e-4) return (theta / (2.0 * std::sin(theta))) * axis;
  // near π: the axis from the symmetric part (R + Rᵀ)/2 = cos θ I + (1 − cos θ) ω ωᵀ
  const Eigen::Matrix3d B = (0.5 * (R + R.transpose()) - c * Eigen::Matrix3d::Identity()) / (1.0 - c);
  int i = 0;
  B.diagonal().maxCoeff(&i);
  Eigen::Vector3d w = B.col(i) / std::sqrt(std::max(B(i, i), 1e-300));
  if (w.dot(axis) < 0) w = -w;
  return theta * w;
}

// Rotation matrix of the rotation vector r (Rodrigues).
inline Eigen::Matrix3d exp3(const Eigen::Vector3d& r) {
  const double theta = std::sqrt(r.dot(r));
  Eigen::Matrix3d K;
  K << 0.0, -r(2), r(1), r(2), 0.0, -r(0), -r(1), r(0), 0.0;
  if (theta < 1e-12) return Eigen::Matrix3d::Identity() + K;
  K /= theta;
  return Eigen::Matrix3d::Identity() + std::sin(theta) * K + (1.0 - std::cos(theta)) * (K * K);
}

}  // namespace motorik
