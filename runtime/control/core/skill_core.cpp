#include "skill_core.hpp"

#include <cmath>

namespace motorik {

SkillCore::SkillCore(std::shared_ptr<ModelCore> model, std::shared_ptr<GaussCore> solver, double dt,
                     double phase_stop_gain, const Eigen::VectorXd& q_rest, const Gain& posture_kp,
                     const Gain& posture_kd, bool limits_on)
    : model_(std::move(model)), solver_(std::move(solver)), dt_(dt), stop_gain_(phase_stop_gain), q_rest_(q_rest),
      posture_kp_(posture_kp), posture_kd_(posture_kd), limits_on_(limits_on) {
  const int nv = model_->nv();
  u.setZero(solver_->m());
  u1_.setZero(nv);
  F_.setZero(nv);
  bounds.qdd_lo.setZero(nv);
  bounds.qdd_hi.setZero(nv);
  bounds.u_lo.setZero(solver_->m());
  bounds.u_hi.setZero(solver_->m());
  A_.setZero(0, nv);
  b_.setZero(0);
}

int SkillCore::add(PrimitiveCore p) {
  prims_.push_back(std::move(p));
  int rows = 0;
  for (const auto& q : prims_) rows += q.k;
  A_.setZero(rows, model_->nv());  // the stack can hold every primitive at once
  b_.setZero(rows);
  const auto n = static_cast<Eigen::Index>(prims_.size());
  phase.setZero(n);
  error.setConstant(n, std::numeric_limits<double>::infinity());
  done.setConstant(n, false);
  return static_cast<int>(n - 1);
}

int SkillCore::tick(const std::vector<int>& active, const Eigen::VectorXd& q, const Eigen::VectorXd& qd) {
  const ModelCore& model = *model_;
  int row = 0;
  level_end_.clear();
  int last_priority = 0;
  bool first = true;
  for (int i : active) {
    PrimitiveCore& p = prims_[i];
    // phase stopping (Ijspeert et al.): coupling = gain · error², the previous tick's error
    const double coupling = (stop_gain_ != 0.0 && std::isfinite(p.error)) ? stop_gain_ * p.error * p.error : 0.0;
    p.dmp.step(dt_, coupling);
    p.rows(model, q, qd, A_.middleRows(row, p.k), b_.segment(row, p.k));
    if (!(A_.middleRows(row, p.k).allFinite() && b_.segment(row, p.k).allFinite())) {
      message_ = "primitive '" + p.name + "': non-finite constraint row (a NaN target or state)";
      return SOLVE_NONFINITE;
    }
    error(i) = p.error;
    phase(i) = p.dmp.phase();
    done(i) = p.dmp.done();
    if (first || p.priority != last_priority) {
      if (!first) level_end_.push_back(row);
      last_priority = p.priority;
      first = false;
    }
    row += p.k;
  }
  if (!first) level_end_.push_back(row);
  // (Thm 16) the joint-space law u1 = M (K_P0 (q_rest − q) − K_D0 q̇) + C q̇ + G
  u1_.noalias() = model.M * (posture_kp_.apply(q_rest_ - q) - posture_kd_.apply(qd));
  u1_ += model.h;
  F_ = -model.h;
  if (limits_on_) limits_.bounds(q, qd, dt_, bounds);
  const int status = solver_->solve(model.M, F_, A_.topRows(row), b_.head(row), level_end_, &u1_,
                                    limits_on_ ? &bounds : nullptr, result);
  if (status != SOLVE_OK) {
    message_ = solver_->message();
    return status;
  }
  u = result.u;
  return SOLVE_OK;
}

}  // namespace motorik
