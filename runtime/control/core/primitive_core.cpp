#include "primitive_core.hpp"

#include <algorithm>
#include <cmath>

#include "so3.hpp"

namespace motorik {

void PrimitiveCore::size_buffers(int nv) {
  const int dims = static_cast<int>(pos_idx.size());
  y_.setZero(dims);
  yd_.setZero(dims);
  ydd_.setZero(dims);
  e_.setZero(space == POSE ? 6 : dims);
  vel_.setZero(dims);
  off_.setZero(dims);
  mot_.setZero(dims);
  F_.setZero(static_cast<Eigen::Index>(force_idx.size()));
  nv_.setZero(nv);
  lam_inv_.setZero(dims, dims);
  minv_jt_.setZero(nv, 3);
  goal.setZero(dims);
  if (!stiff_idx.empty()) {  // the channels drive diagonal gains: their storage now, not in the tick
    kp.d.resize(dims);
    kd.d.resize(dims);
  }
}

void PrimitiveCore::channels(const ModelCore& model, const Eigen::LLT<Eigen::MatrixXd>& llt) {
  // binding._channels: gains from stiffness/damping, set-point offset from force
  const auto yr = dmp.R.row(0);
  if (!stiff_idx.empty()) {
    const int n = static_cast<int>(stiff_idx.size());
    kp.kind = kd.kind = Gain::DIAGONAL;  // the attractor keeps the channel's gains, as BoundPrimitive sets c.kp / c.kd
    for (int i = 0; i < n; ++i) kp.d(i) = std::max(yr(stiff_idx[i]), 1e-6);  // [1/s²]: never negative
    if (damp_idx.empty())
      kd.d = 2.0 * kp.d.cwiseSqrt();
    else
      for (int i = 0; i < n; ++i) kd.d(i) = std::max(yr(damp_idx[i]), 0.0);
  }
  if (force_idx.empty()) return;
  const int n = static_cast<int>(force_idx.size());
  for (int i = 0; i < n; ++i) F_(i) = yr(force_idx[i]);
  if (space == JOINT) {  // joint-space "operational" inertia⁻¹: the (joints, joints) block of M⁻¹
    for (int c = 0; c < n; ++c) {
      nv_.setZero();
      nv_(joints[c]) = 1.0;
      llt.solveInPlace(nv_);
      for (int r = 0; r < n; ++r) lam_inv_(r, c) = nv_(joints[r]);
    }
  } else {
    minv_jt_ = model.J[slot].topRows<3>().transpose();
    llt.solveInPlace(minv_jt_);
    lam_inv_.noalias() = model.J[slot].topRows<3>() * minv_jt_;  // Λ⁻¹ = J M⁻¹ Jᵀ [1/kg]
  }
  off_.noalias() = lam_inv_ * F_;
  if (kp.kind == Gain::SCALAR)
    off_ /= kp.s;
  else
    off_.array() /= kp.d.array();
  y_ += off_;  // Λ⁻¹ F / K_P
}

void PrimitiveCore::rows(const ModelCore& model, const Eigen::VectorXd& q, const Eigen::VectorXd& qd, double dt,
                         const Eigen::LLT<Eigen::MatrixXd>& llt, Eigen::Ref<RowMatrixXd> A,
                         Eigen::Ref<Eigen::VectorXd> b) {
  if (force.kind != ForceLaw::NONE) {
    force_rows(model, qd, dt, llt, A, b);
  } else {
    const auto yr = dmp.R.row(0), ydr = dmp.R.row(1), yddr = dmp.R.row(3);
    if (plain) {
      y_ = yr.transpose();
      yd_ = ydr.transpose();
      ydd_ = yddr.transpose();
    } else {
      const int dims = static_cast<int>(pos_idx.size());
      for (int i = 0; i < dims; ++i) {
        y_(i) = yr(pos_idx[i]);
        yd_(i) = ydr(pos_idx[i]);
        ydd_(i) = yddr(pos_idx[i]);
      }
      channels(model, llt);
    }
    if (space == JOINT) {
      const int nj = static_cast<int>(joints.size());
      A.setZero();
      for (int i = 0; i < nj; ++i) {
        A(i, joints[i]) = 1.0;  // (4.15)
        e_(i) = y_(i) - q(joints[i]);
        vel_(i) = yd_(i) - qd(joints[i]);
      }
      b = ydd_;  // (4.16)
      kd.add_to(vel_, b);
      kp.add_to(e_, b);
      error = std::sqrt(e_.dot(e_));
    } else {
      const auto& J = model.J[slot];
      const auto& jd = model.jdot_qd[slot];
      if (space == POSITION) {
        A = J.topRows<3>();
        e_ = y_ - model.position[slot];
        vel_.noalias() = J.topRows<3>() * qd;
        vel_ = yd_ - vel_;
        b = ydd_;  // (4.27)
        kd.add_to(vel_, b);
        kp.add_to(e_, b);
        b -= jd.head<3>();
        error = std::sqrt(e_.dot(e_));
      } else {
        // the orientation dimensions are the goal chart y = g + log(exp(g)ᵀ R) (binding.py): the
        // desired orientation, angular velocity and acceleration come back from it exactly
        const int o = space == POSE ? 3 : 0;
        const Eigen::Vector3d g(dmp.X(3, pos_idx[o]), dmp.X(3, pos_idx[o + 1]), dmp.X(3, pos_idx[o + 2]));
        Eigen::Vector3d w_d, wd_d;
        const Eigen::Matrix3d R_d = goal_chart_orientation(g, Eigen::Vector3d(y_.segment<3>(o)),
                                                           Eigen::Vector3d(yd_.segment<3>(o)),
                                                           Eigen::Vector3d(ydd_.segment<3>(o)), w_d, wd_d);
        yd_.segment<3>(o) = w_d;
        ydd_.segment<3>(o) = wd_d;
        if (space == ORIENTATION) {
          A = J.bottomRows<3>();
          e_ = log3(R_d * model.rotation[slot].transpose());
          vel_.noalias() = J.bottomRows<3>() * qd;
          vel_ = yd_ - vel_;
          b = ydd_;
          kd.add_to(vel_, b);
          kp.add_to(e_, b);
          b -= jd.tail<3>();
          error = std::sqrt(e_.dot(e_));
        } else {  // POSE: linear rows first
          A = J;
          e_.head<3>() = y_.head<3>() - model.position[slot];
          e_.tail<3>() = log3(R_d * model.rotation[slot].transpose());
          vel_.noalias() = J * qd;
          vel_ = yd_ - vel_;
          b = ydd_;
          kd.add_to(vel_, b);
          kp.add_to(e_, b);
          b -= jd;
          error = std::sqrt(e_.head<3>().dot(e_.head<3>()));  // [m] for a pose: its position part
        }
      }
    }
  }
  stop_error = (space == POSE && force.kind == ForceLaw::NONE) ? std::sqrt(e_.dot(e_)) : error;
  if (force.kind == ForceLaw::NONE) {  // ẍ_d + K_D ẋ_d (yd_, ydd_ hold the angular ones of an orientation)
    mot_ = ydd_;
    kd.add_to(yd_, mot_);
    motion = std::sqrt(mot_.dot(mot_)) * sqrt_w;
  }
  if (sqrt_w != 1.0) {
    A *= sqrt_w;
    b *= sqrt_w;
  }
}

void PrimitiveCore::force_rows(const ModelCore& model, const Eigen::VectorXd& qd, double dt,
                               const Eigen::LLT<Eigen::MatrixXd>& llt, Eigen::Ref<RowMatrixXd> A,
                               Eigen::Ref<Eigen::VectorXd> b) {
  // force_binding.ForcePrimitive.advance: three rows of the law, three holding the orientation
  ForceLaw& f = force;
  const auto& J = model.J[slot];
  const auto J3 = J.topRows<3>();
  const auto& jd = model.jdot_qd[slot];
  const Eigen::Vector3d x = model.position[slot];
  const Eigen::Vector3d y = dmp.R.row(0).transpose(), yd = dmp.R.row(1).transpose(), ydd = dmp.R.row(3).transpose();
  const Eigen::Vector3d& n = f.n;
  Eigen::Vector3d xd;
  xd.noalias() = J3 * qd;
  f.force_meas = n.dot(f.wrench.head<3>());  // the surface pushes the hand along +n
  const double F_d = f.target;
  if (f.kind == ForceLaw::HYBRID || f.kind == ForceLaw::PUSH) {
    // the position attractor (4.26)-(4.27) to the DMP's motion
    const Eigen::Vector3d e = y - x;
    Eigen::Vector3d b_att = ydd, v = yd - xd;
    kd.add_to(v, b_att);
    kp.add_to(e, b_att);
    b_att -= jd.head<3>();
    nv_.noalias() = J3.transpose() * n;
    llt.solveInPlace(nv_);  // w = M⁻¹ Jᵀ n
    Eigen::Vector3d Jw;
    Jw.noalias() = J3 * nv_;
    if (f.kind == ForceLaw::HYBRID) {
      f.integral = std::min(std::max(f.integral + f.gain * (F_d - f.force_meas) * dt, -F_d), F_d);
      const double F = f.force_cmd = F_d + f.integral;
      const Eigen::Vector2d et = f.T * e;
      error = std::sqrt(et.dot(et));  // [m] in the plane
      A.topRows<2>().noalias() = f.T * J3;  // motion in the plane (4.22)-(4.27)
      b.head<2>().noalias() = f.T * b_att;
      A.row(2).noalias() = n.transpose() * J3;  // the contact row (4.37), drift attractor on Φ = nᵀ (x − x_s)
      double b_phi = -n.dot(jd.head<3>());
      if (f.contact_kd != 0.0) b_phi -= f.contact_kd * A.row(2).dot(qd);
      if (f.contact_kp != 0.0) b_phi -= f.contact_kp * n.dot(x - f.x_s);
      b(2) = b_phi - n.dot(Jw) * F;  // the force as free-space acceleration: −(nᵀ Λ⁻¹ n) F
    } else {
      if (f.force_meas > 0.1 * F_d)  // in contact: correct the force on what is measured
        f.integral = std::min(std::max(f.integral + f.gain * (F_d - f.force_meas) * dt, -F_d), F_d);
      const double F = f.force_cmd = F_d + f.integral;
      error = std::sqrt(e.dot(e));
      A.topRows<3>() = J3;
      b.head<3>() = b_att - Jw * F;  // pressing with F along −n, superimposed on the stroke
    }
  } else {  // IMPEDANCE (4.32)-(4.33): M_d (ẍ_d − ẍ) + D_d (ẋ_d − ẋ) + P_d (x_d − x) = F_C, F_C = −F_sensor
    const Eigen::Vector3d x_d = y - n * n.dot(y - f.x_s) - n * f.depth;
    const Eigen::Matrix3d P = f.T.transpose() * f.T;  // onto the plane
    const Eigen::Vector3d xd_d = P * yd, xdd_d = P * ydd;
    const Eigen::Vector3d e = x_d - x;
    const Eigen::Vector3d F_C = -f.wrench.head<3>();
    A.topRows<3>() = f.Md * J3;
    b.head<3>() = f.Md * (xdd_d - jd.head<3>()) + f.Dd * (xd_d - xd) + f.Pd * e - F_C;
    const Eigen::Vector2d et = f.T * e;
    error = std::sqrt(et.dot(et));
  }
  // the start orientation held (FrameAttractor, orientation mode, zero desired motion)
  A.bottomRows<3>() = J.bottomRows<3>();
  Eigen::Vector3d w;
  w.noalias() = J.bottomRows<3>() * qd;
  const Eigen::Vector3d e_o = log3(f.R_s * model.rotation[slot].transpose());
  b.tail<3>() = f.ori_kd * (Eigen::Vector3d::Zero() - w) + f.ori_kp * e_o - jd.tail<3>();
  if (f.kind == ForceLaw::HYBRID) {
    // friction and moments (the wrench less its normal force): the external force of (4.31)
    // the model lacks, its acceleration taken off every row: b ← b − A M⁻¹ J₆ᵀ W
    Eigen::Matrix<double, 6, 1> W = f.wrench;
    W.head<3>() -= n * f.force_meas;
    if ((W.array() != 0.0).any()) {
      nv_.noalias() = J.transpose() * W;
      llt.solveInPlace(nv_);
      b.noalias() -= A * nv_;
    }
  }
}

void PrimitiveCore::arrival(const ModelCore& model, const Eigen::VectorXd& q, const Eigen::VectorXd& qd) {
  const int dims = static_cast<int>(pos_idx.size());
  for (int i = 0; i < dims; ++i) goal(i) = dmp.X(3, pos_idx[i]);  // the DMP's current goal (its anchor)
  const double inf = std::numeric_limits<double>::infinity();
  if (space == JOINT) {
    double d2 = 0.0, v2 = 0.0;
    for (int i = 0; i < dims; ++i) {
      const double d = goal(i) - q(joints[i]);
      d2 += d * d;
      v2 += qd(joints[i]) * qd(joints[i]);
    }
    goal_dist = std::sqrt(d2);  // [rad]
    speed = std::sqrt(v2);      // [rad/s]
    goal_angle = inf;
    return;
  }
  Eigen::Matrix<double, 6, 1> v;
  v.noalias() = model.J[slot] * qd;  // [linear; angular], world-aligned
  if (space == POSITION || space == POSE) {
    goal_dist = (goal.head<3>() - model.position[slot]).norm();  // [m]
    speed = v.head<3>().norm();                                  // [m/s]
  }
  if (space == ORIENTATION || space == POSE) {
    const Eigen::Matrix3d R_g = exp_quat_matrix(goal.segment<3>(space == POSE ? 3 : 0));
    // rotation angle of R_g Rᵀ from its trace: cos θ = (tr − 1) / 2
    const double c = ((R_g.array() * model.rotation[slot].array()).sum() - 1.0) * 0.5;
    goal_angle = std::acos(c > 1.0 ? 1.0 : (c < -1.0 ? -1.0 : c));  // [rad]
    if (space == ORIENTATION) {
      goal_dist = goal_angle;
      speed = v.tail<3>().norm();  // [rad/s]
    }
  } else {
    goal_angle = inf;
  }
}

}  // namespace motorik
