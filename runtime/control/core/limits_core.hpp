// Per-tick joint-limit bounds. Reference: runtime/control/limits.py (JointLimits.bounds, _side).
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <limits>

#include "gauss.hpp"

namespace motorik {

struct LimitsCore {
  static constexpr double POSITION_MARGIN = 1e-6;  // as limits.POSITION_MARGIN
  enum Origin { FREE = 0, POSITION = 1, VELOCITY = 2, RECOVERY = 3 };
  Eigen::VectorXd lo_in, hi_in, qd_max, tau_max, braking;
  Eigen::VectorXi origin_lo, origin_hi;
  Eigen::Array<bool, Eigen::Dynamic, 1> outside;

  void set(const Eigen::VectorXd& q_lower, const Eigen::VectorXd& q_upper, const Eigen::VectorXd& vmax,
           const Eigen::VectorXd& tmax, const Eigen::VectorXd& brk) {
    lo_in = q_lower.array() + POSITION_MARGIN;
    hi_in = q_upper.array() - POSITION_MARGIN;
    qd_max = vmax;
    tau_max = tmax;
    braking = brk;
    const auto n = q_lower.size();
    origin_lo.setZero(n);
    origin_hi.setZero(n);
    outside.setConstant(n, false);
  }

  // upper acceleration bound toward a limit at distance d (> 0 inside) for velocity v toward it
  void side(double d, double v, double dt, double b, double vmax, double& a, int& origin, bool& inside) const {
    inside = d >= 0.0;
    const double v_viab = b * (std::sqrt(dt * dt + 2.0 * std::max(d, 0.0) / b) - dt);
    if (inside) {
      a = (std::min(vmax, v_viab) - v) / dt;
    } else {
      const double v_back = -std::min(vmax, std::sqrt(2.0 * b * std::max(-d, 0.0)));
      a = std::max(-b, (v_back - v) / dt);
    }
    if (std::isnan(a)) a = std::numeric_limits<double>::infinity();
    origin = !inside ? RECOVERY : (vmax <= v_viab ? VELOCITY : POSITION);
  }

  void bounds(const Eigen::VectorXd& q, const Eigen::VectorXd& qd, double dt, Bounds& B) {
    const auto n = q.size();
    for (Eigen::Index i = 0; i < n; ++i) {
      double a_hi, a_lo;
      int o_hi, o_lo;
      bool in_hi, in_lo;
      side(hi_in(i) - q(i), qd(i), dt, braking(i), qd_max(i), a_hi, o_hi, in_hi);
      side(q(i) - lo_in(i), -qd(i), dt, braking(i), qd_max(i), a_lo, o_lo, in_lo);
      B.qdd_hi(i) = a_hi;
      B.qdd_lo(i) = -a_lo;
      origin_hi(i) = o_hi;
      origin_lo(i) = o_lo;
      outside(i) = !(in_hi && in_lo);
    }
    B.u_lo = -tau_max;
    B.u_hi = tau_max;
  }
};

}  // namespace motorik
