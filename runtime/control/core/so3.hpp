// Rotation vectors: exp3 / log3 (reference: runtime/control/so3.py, same branches, same constants), and the
// goal chart of orientation primitives (reference: primitives/quaternion.py and primitives/rotations.py).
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

// -- the goal chart y = g + log(exp(g)ᵀ R) of orientation primitives ---------------------------
// primitives/rotations.py matrix_from_rotvec: the rotation matrix of exp(r) through its quaternion
inline Eigen::Matrix3d exp_quat_matrix(const Eigen::Vector3d& r) {
  const double theta = std::sqrt(r.dot(r));
  const double k = theta < 1e-2 ? 0.5 - theta * theta / 48.0 : std::sin(0.5 * theta) / theta;
  const double w = std::cos(0.5 * theta), x = k * r(0), y = k * r(1), z = k * r(2);
  Eigen::Matrix3d R;
  R << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
       2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
       2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return R;
}

// primitives/quaternion.py _body_motion: exp(ρ), ω_body = J_r(ρ) ρ̇, ω̇_body = J_r(ρ) ρ̈ + J̇_r(ρ) ρ̇
inline void body_motion(const Eigen::Vector3d& r, const Eigen::Vector3d& v, const Eigen::Vector3d& w,
                        Eigen::Matrix3d& E, Eigen::Vector3d& wb, Eigen::Vector3d& ab) {
  const double theta = std::sqrt(r(0) * r(0) + r(1) * r(1) + r(2) * r(2));
  const double t2 = theta * theta;
  double a, b, da, db;
  if (theta < 1e-2) {
    a = 0.5 - t2 / 24.0 + t2 * t2 / 720.0;
    b = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0;
    da = -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0;
    db = -1.0 / 60.0 + t2 / 1260.0 - t2 * t2 / 60480.0;
  } else {
    const double s = std::sin(theta), c = std::cos(theta), t4 = t2 * t2;
    a = (1.0 - c) / t2;
    b = (theta - s) / (t2 * theta);
    da = (theta * s - 2.0 * (1.0 - c)) / t4;
    db = ((1.0 - c) * theta - 3.0 * (theta - s)) / (t4 * theta);
  }
  auto cross = [](const Eigen::Vector3d& p, const Eigen::Vector3d& q) {
    return Eigen::Vector3d(p(1) * q(2) - p(2) * q(1), p(2) * q(0) - p(0) * q(2), p(0) * q(1) - p(1) * q(0));
  };
  const Eigen::Vector3d rv = cross(r, v), rrv = cross(r, rv), rw = cross(r, w), rrw = cross(r, rw), vrv = cross(v, rv);
  const double dot = r(0) * v(0) + r(1) * v(1) + r(2) * v(2);
  const double ka = da * dot, kb = db * dot;
  for (int i = 0; i < 3; ++i) {
    wb(i) = v(i) - a * rv(i) + b * rrv(i);
    ab(i) = w(i) - a * rw(i) + b * rrw(i) - ka * rv(i) + kb * rrv(i) + b * vrv(i);
  }
  const double sinc = 1.0 - theta * theta * b;
  const double x = r(0), y = r(1), z = r(2);
  E << 1.0 - a * (y * y + z * z), -sinc * z + a * x * y, sinc * y + a * x * z,
       sinc * z + a * x * y, 1.0 - a * (x * x + z * z), -sinc * x + a * y * z,
       -sinc * y + a * x * z, sinc * x + a * y * z, 1.0 - a * (x * x + y * y);
}

// primitives/quaternion.py goal_chart_orientation: R_d = exp(g) exp(y − g), ω and ω̇ in the world frame
inline Eigen::Matrix3d goal_chart_orientation(const Eigen::Vector3d& g, const Eigen::Vector3d& y,
                                              const Eigen::Vector3d& yd, const Eigen::Vector3d& ydd,
                                              Eigen::Vector3d& omega, Eigen::Vector3d& omega_dot) {
  Eigen::Matrix3d E;
  Eigen::Vector3d wb, ab;
  body_motion(y - g, yd, ydd, E, wb, ab);
  const Eigen::Matrix3d R = exp_quat_matrix(g) * E;
  omega = R * wb;
  omega_dot = R * ab;
  return R;
}

}  // namespace motorik
