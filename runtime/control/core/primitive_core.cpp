#include "primitive_core.hpp"

#include <cmath>

#include "so3.hpp"

namespace motorik {

namespace {
Eigen::VectorXd take(const Eigen::RowVectorXd& row, const std::vector<int>& idx) {
  Eigen::VectorXd out(idx.size());
  for (size_t i = 0; i < idx.size(); ++i) out(i) = row(idx[i]);
  return out;
}
}  // namespace

void PrimitiveCore::rows(const ModelCore& model, const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
                         Eigen::Ref<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> A,
                         Eigen::Ref<Eigen::VectorXd> b) {
  const Eigen::RowVectorXd yr = dmp.R.row(0), ydr = dmp.R.row(1), yddr = dmp.R.row(3);
  Gain kp_t = kp, kd_t = kd;
  if (plain) {
    y_ = yr.transpose();
    yd_ = ydr.transpose();
    ydd_ = yddr.transpose();
  } else {
    // channels (binding._channels): gains from stiffness/damping, set-point offset from force
    if (!stiff_idx.empty()) {
      Eigen::VectorXd s = take(yr, stiff_idx).cwiseMax(1e-6);  // [1/s²]
      kp_t = Gain::diagonal(s);
      kd_t = damp_idx.empty() ? Gain::diagonal(2.0 * s.cwiseSqrt()) : Gain::diagonal(take(yr, damp_idx).cwiseMax(0.0));
      kp = kp_t;  // the attractor keeps the channel's gains, as BoundPrimitive sets c.kp / c.kd
      kd = kd_t;
    }
    y_ = take(yr, pos_idx);
    yd_ = take(ydr, pos_idx);
    ydd_ = take(yddr, pos_idx);
    if (!force_idx.empty()) {
      const Eigen::VectorXd F = take(yr, force_idx);
      Eigen::MatrixXd lam_inv;
      if (space == JOINT) {
        const Eigen::MatrixXd Minv = model.M.inverse();
        lam_inv.resize(joints.size(), joints.size());
        for (size_t i = 0; i < joints.size(); ++i)
          for (size_t j = 0; j < joints.size(); ++j) lam_inv(i, j) = Minv(joints[i], joints[j]);
      } else {
        const Eigen::MatrixXd J3 = model.J[slot].topRows(3);
        lam_inv = J3 * model.M.llt().solve(J3.transpose());  // Λ⁻¹ = J M⁻¹ Jᵀ [1/kg]
      }
      Eigen::VectorXd off = lam_inv * F;
      if (kp_t.kind == Gain::SCALAR) off /= kp_t.s;
      else off = off.cwiseQuotient(kp_t.d);
      y_ += off;  // Λ⁻¹ F / K_P
    }
  }
  if (space == JOINT) {
    const int nj = static_cast<int>(joints.size());
    A.setZero();
    e_.resize(nj);
    Eigen::VectorXd vel(nj);
    for (int i = 0; i < nj; ++i) {
      A(i, joints[i]) = 1.0;  // (4.15)
      e_(i) = y_(i) - q(joints[i]);
      vel(i) = yd_(i) - qd(joints[i]);
    }
    b = ydd_ + kd_t.apply(vel) + kp_t.apply(e_);  // (4.16)
    error = std::sqrt(e_.dot(e_));
  } else {
    const auto& J = model.J[slot];
    const auto& jd = model.jdot_qd[slot];
    if (space == POSITION) {
      A = J.topRows(3);
      e_ = y_ - model.position[slot];
      b = ydd_ + kd_t.apply(yd_ - J.topRows(3) * qd) + kp_t.apply(e_) - jd.head(3);  // (4.27)
      error = std::sqrt(e_.dot(e_));
    } else {
      // the orientation dimensions are the goal chart y = g + log(exp(g)ᵀ R) (binding.py): the
      // desired orientation, angular velocity and acceleration come back from it exactly
      const int o = space == POSE ? 3 : 0;
      const Eigen::Vector3d g(dmp.X(3, pos_idx[o]), dmp.X(3, pos_idx[o + 1]), dmp.X(3, pos_idx[o + 2]));
      Eigen::Vector3d w_d, wd_d;
      const Eigen::Matrix3d R_d = goal_chart_orientation(g, Eigen::Vector3d(y_.segment(o, 3)),
                                                         Eigen::Vector3d(yd_.segment(o, 3)),
                                                         Eigen::Vector3d(ydd_.segment(o, 3)), w_d, wd_d);
      yd_.segment(o, 3) = w_d;
      ydd_.segment(o, 3) = wd_d;
      if (space == ORIENTATION) {
        A = J.bottomRows(3);
        e_ = log3(R_d * model.rotation[slot].transpose());
        b = ydd_ + kd_t.apply(yd_ - J.bottomRows(3) * qd) + kp_t.apply(e_) - jd.tail(3);
        error = std::sqrt(e_.dot(e_));
      } else {  // POSE: linear rows first
        A = J;
        e_.resize(6);
        e_.head(3) = y_.head(3) - model.position[slot];
        e_.tail(3) = log3(R_d * model.rotation[slot].transpose());
        b = ydd_ + kd_t.apply(yd_ - J * qd) + kp_t.apply(e_) - jd;
        error = std::sqrt(e_.head(3).dot(e_.head(3)));  // [m] for a pose: its position part
      }
    }
  }
  if (sqrt_w != 1.0) {
    A *= sqrt_w;
    b *= sqrt_w;
  }
}

}  // namespace motorik
