#include "skill_core.hpp"

#include <algorithm>
#include <cmath>

namespace motorik {

SkillCore::SkillCore(std::shared_ptr<ModelCore> model, std::shared_ptr<GaussCore> solver, double dt,
                     double phase_stop_gain, const Eigen::VectorXd& q_rest, const Gain& posture_kp,
                     const Gain& posture_kd, bool limits_on, double time_scale_gain)
    : model_(std::move(model)), solver_(std::move(solver)), dt_(dt), stop_gain_(phase_stop_gain),
      time_gain_(time_scale_gain), q_rest_(q_rest),
      posture_kp_(posture_kp), posture_kd_(posture_kd), limits_on_(limits_on), llt_(model_->nv()) {
  const int nv = model_->nv();
  u.setZero(solver_->m());
  u1_.setZero(nv);
  F_.setZero(nv);
  q_.setZero(nv);
  qd_.setZero(nv);
  a0_.setZero(nv);
  va_.setZero(nv);
  bounds.qdd_lo.setZero(nv);
  bounds.qdd_hi.setZero(nv);
  bounds.u_lo.setZero(solver_->m());
  bounds.u_hi.setZero(solver_->m());
  A_.setZero(0, nv);
  b_.setZero(0);
  pose_A_.setZero(6, nv);
  pose_b_.setZero(6);
  result.active.reserve(2 * (solver_->m() + nv));  // every bound at once: a binding limit does not grow it
}

int SkillCore::add(PrimitiveCore p) {
  p.size_buffers(model_->nv());
  prims_.push_back(std::move(p));
  int rows = 0;
  for (const auto& q : prims_) rows += q.k;
  A_.setZero(rows, model_->nv());  // the stack can hold every primitive at once
  b_.setZero(rows);
  tail_A_.setZero(rows, model_->nv());
  tail_b_.setZero(rows);
  res_.setZero(rows);
  level_end_.reserve(prims_.size());
  yield_start_.reserve(prims_.size());
  const auto n = static_cast<Eigen::Index>(prims_.size());
  phase.setZero(n);
  error.setConstant(n, std::numeric_limits<double>::infinity());
  done.setConstant(n, false);
  const double inf = std::numeric_limits<double>::infinity();
  goal_dist.setConstant(n, inf);
  goal_angle.setConstant(n, inf);
  speed.setConstant(n, inf);
  force_meas.setZero(n);
  force_cmd.setZero(n);
  time_lost.setZero(n);
  for (Eigen::Index i = 0; i < n; ++i) force_cmd(i) = prims_[i].force.target;
  if (passive_) size_passive();
  return static_cast<int>(n - 1);
}

void SkillCore::set_passive(bool on, double rank_tol) {
  passive_ = on;
  rank_tol_ = rank_tol;
  if (on) size_passive();
}

void SkillCore::size_passive() {
  const int nv = model_->nv();
  const auto rows = A_.rows();
  svd_.clear();
  svd_in_.clear();
  svd_.reserve(rows + 1);
  svd_in_.reserve(rows + 1);
  for (Eigen::Index r = 0; r <= rows; ++r) {
    svd_in_.emplace_back(Eigen::MatrixXd::Zero(std::max<Eigen::Index>(r, 1), nv));
    svd_.emplace_back(std::max<Eigen::Index>(r, 1), nv, Eigen::ComputeFullV);
  }
}

void SkillCore::passive_pd(int rows) {
  // nullspace.PassivePostureLaw.projector: N_E = I − V_rᵀ V_r from the SVD of the rows A (k, nv)
  if (rows == 0) return;  // no task rows: N_E = I
  Eigen::MatrixXd& in = svd_in_[rows];
  in = A_.topRows(rows);
  auto& svd = svd_[rows];
  svd.compute(in, Eigen::ComputeFullV);
  const auto& s = svd.singularValues();
  int r = 0;
  if (s.size() && s(0) > 0.0)
    for (Eigen::Index i = 0; i < s.size(); ++i) r += s(i) > rank_tol_ * s(0) ? 1 : 0;
  if (r == 0) return;
  const auto V = svd.matrixV().leftCols(r);  // (nv, r): the rows' right singular vectors
  va_.head(r).noalias() = V.transpose() * a0_;
  a0_.noalias() -= V * va_.head(r);
}

int SkillCore::tick(const std::vector<int>& active, const Eigen::Ref<const Eigen::VectorXd>& q_in,
                    const Eigen::Ref<const Eigen::VectorXd>& qd_in) {
  const ModelCore& model = *model_;
  q_ = q_in;  // into the core's own buffers (sized at construction): the parts take VectorXd
  qd_ = qd_in;
  const Eigen::VectorXd& q = q_;
  const Eigen::VectorXd& qd = qd_;
  int row = 0, tail = 0;  // rows stacked, and rows of the current level that yield (in tail_A_)
  level_end_.clear();
  yield_start_.clear();
  int last_priority = 0;
  bool first = true;
  bool factored = false;
  size_t level_first = 0;  // index into `active` of the current level's first primitive
  // a level ends: its rows that yield go after its other rows (GaussCore::solve's yield_start)
  auto close_level = [&](size_t upto) {
    if (tail) {
      A_.middleRows(row, tail) = tail_A_.topRows(tail);
      b_.segment(row, tail) = tail_b_.head(tail);
      for (size_t j = level_first; j < upto; ++j) {
        PrimitiveCore& p = prims_[active[j]];
        if (p.n_b) p.row_b += row;  // its offset in the tail -> its row in the stack
      }
    }
    yield_start_.push_back(row);
    row += tail;
    tail = 0;
    level_end_.push_back(row);
  };
  for (size_t j = 0; j < active.size(); ++j) {
    const int i = active[j];
    PrimitiveCore& p = prims_[i];
    if (first || p.priority != last_priority) {
      if (!first) close_level(j);
      level_first = j;
      last_priority = p.priority;
      first = false;
    }
    // phase stopping (Ijspeert et al.; active_skill.py): c = gain · ê² + time_gain · min(ρ, μ), all of
    // the previous tick; the time the phase did not advance is counted for the time_scaled event
    double coupling = (stop_gain_ != 0.0 && std::isfinite(p.stop_error)) ? stop_gain_ * p.stop_error * p.stop_error : 0.0;
    if (p.on_limits != PrimitiveCore::TRADE && time_gain_ != 0.0) coupling += time_gain_ * std::min(p.residual, p.motion);
    if (coupling != 0.0) p.time_lost += dt_ * coupling / (1.0 + coupling);
    p.dmp.step(dt_, coupling);
    if (p.needs_minv() && !factored) {  // M⁻¹ for a force law or force channels: one factor for all
      llt_.compute(model.M);
      if (llt_.info() != Eigen::Success) {
        message_ = "primitive '" + p.name + "': M is not positive definite (its force law needs M⁻¹)";
        return SOLVE_NOT_SPD;
      }
      factored = true;
    }
    const bool split = p.splits();
    auto A_p = split ? pose_A_.topRows(6) : A_.middleRows(row, p.k);
    auto b_p = split ? pose_b_.head(6) : b_.segment(row, p.k);
    p.rows(model, q, qd, dt_, llt_, A_p, b_p);
    if (!(A_p.allFinite() && b_p.allFinite())) {
      message_ = "primitive '" + p.name + "': non-finite constraint row (a NaN target, state or sensor wrench)";
      return SOLVE_NONFINITE;
    }
    if (split) {  // the rows kept first at the primitive's place, the ones that yield to the level's end
      const int keep = p.on_limits == PrimitiveCore::KEEP_ORIENTATION ? 3 : 0, give = 3 - keep;
      A_.middleRows(row, 3) = pose_A_.middleRows(keep, 3);
      b_.segment(row, 3) = pose_b_.segment(keep, 3);
      tail_A_.middleRows(tail, 3) = pose_A_.middleRows(give, 3);
      tail_b_.segment(tail, 3) = pose_b_.segment(give, 3);
      p.row_a = row;
      p.n_a = 3;
      p.row_b = tail;
      p.n_b = 3;
      row += 3;
      tail += 3;
    } else {
      p.row_a = row;
      p.n_a = p.k;
      p.n_b = 0;
      row += p.k;
    }
    p.arrival(model, q, qd);
    goal_dist(i) = p.goal_dist;
    goal_angle(i) = p.goal_angle;
    speed(i) = p.speed;
    force_meas(i) = p.force.force_meas;
    force_cmd(i) = p.force.force_cmd;
    error(i) = p.error;
    phase(i) = p.dmp.phase();
    done(i) = p.dmp.done();
    time_lost(i) = p.time_lost;
  }
  if (!first) close_level(active.size());
  // (Thm 16) the joint-space law u1 = M a0 + C q̇ + G, a0 = K_P0 (q_rest − q) − K_D0 q̇; the
  // passive law projects a0 onto the null space of the task rows first (nullspace.py)
  va_ = q_rest_ - q;
  posture_kp_.apply_to(va_, a0_);
  posture_kd_.apply_to(qd, u1_);  // K_D0 q̇ (u1_ as scratch)
  a0_ -= u1_;
  if (passive_) passive_pd(row);
  u1_.noalias() = model.M * a0_;
  u1_ += model.h;
  F_ = -model.h;
  if (limits_on_) limits_.bounds(q, qd, dt_, bounds);
  const StridedVector u1(u1_);
  const int status = solver_->solve(model.M, F_, A_.topRows(row), b_.head(row), level_end_, &u1,
                                    limits_on_ ? &bounds : nullptr, result, &yield_start_);
  if (status != SOLVE_OK) {
    message_ = solver_->message();
    return status;
  }
  u = result.u;
  // ρ of every active primitive for its next phase step (ActiveSkill.limited_by): the residual
  // of its rows beyond what they had without the bounds, 0 when no bound binds
  const Eigen::VectorXd& free = solver_->free_residual();
  for (int i : active) {
    PrimitiveCore& p = prims_[i];
    if (!result.limited) {
      p.residual = 0.0;
      continue;
    }
    double r2 = 0.0, f2 = 0.0;
    for (int part = 0; part < 2; ++part) {
      const int lo = part ? p.row_b : p.row_a, n = part ? p.n_b : p.n_a;
      if (n == 0) continue;
      res_.head(n).noalias() = A_.middleRows(lo, n) * result.qdd;
      res_.head(n) -= b_.segment(lo, n);
      r2 += res_.head(n).squaredNorm();
      f2 += free.segment(lo, n).squaredNorm();
    }
    const double rho = std::sqrt(r2) - std::sqrt(f2);
    p.residual = rho > 0.0 ? rho : 0.0;
  }
  return SOLVE_OK;
}

}  // namespace motorik
