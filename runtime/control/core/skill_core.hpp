// The numeric work of one tick after the graph step, compiled: the active primitives' DMP
// steps, their constraint rows into a preallocated stack (joint and frame attractors, force
// laws closed on the sensor wrench handed in), their arrival values, the joint-limit bounds,
// the null-space law (the proposal's, or the passive one), the strict-priority Gauss solve
// under the metric inside the limits. A steady-state tick does not allocate.
//
// Reference: the pure-Python path of runtime/loop/active_skill.py (ActiveSkill.control),
// runtime/loop/tick.py (Runtime._control) and runtime/control/nullspace.py: the tests hold
// the two equal.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "gauss.hpp"
#include "limits_core.hpp"
#include "model_core.hpp"
#include "primitive_core.hpp"

namespace motorik {

class SkillCore {
 public:
  using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

  // phase_stop_gain [1/m² | 1/rad²] and time_scale_gain [s²/m | s²/rad]: the phase stopping
  // c = phase_stop_gain ê² + time_scale_gain ρ of runtime/loop/active_skill.py
  SkillCore(std::shared_ptr<ModelCore> model, std::shared_ptr<GaussCore> solver, double dt, double phase_stop_gain,
            const Eigen::VectorXd& q_rest, const Gain& posture_kp, const Gain& posture_kd, bool limits_on,
            double time_scale_gain = 0.0);

  void set_limits(const Eigen::VectorXd& q_lower, const Eigen::VectorXd& q_upper, const Eigen::VectorXd& qd_max,
                  const Eigen::VectorXd& tau_max, const Eigen::VectorXd& braking) {
    limits_.set(q_lower, q_upper, qd_max, tau_max, braking);
  }
  int add(PrimitiveCore p);  // returns its index; sizes the stack and the primitive's buffers
  // the passive null-space law (nullspace.PassivePostureLaw): the PD projected onto the null
  // space of the stacked task rows, N_E = I − A⁺ A, before the solver; singular values of A
  // below rank_tol σ_max count as zero
  void set_passive(bool on, double rank_tol);
  PrimitiveCore& primitive(int i) { return prims_.at(i); }
  int size() const { return static_cast<int>(prims_.size()); }

  // One tick for the active primitives (indices, highest priority first) at (q, qd); the
  // model has computed this state. Returns 0 or a status (message() says what failed).
  int tick(const std::vector<int>& active, const Eigen::Ref<const Eigen::VectorXd>& q,
           const Eigen::Ref<const Eigen::VectorXd>& qd);

  // outputs of the last tick
  Eigen::VectorXd u;                 // (m) [N m]
  Eigen::VectorXd phase, error;      // per primitive (every primitive of the skill)
  Eigen::Matrix<bool, Eigen::Dynamic, 1> done;
  Eigen::VectorXd goal_dist, goal_angle, speed;  // arrival, per primitive (PrimitiveCore::arrival)
  Eigen::VectorXd force_meas, force_cmd;         // per primitive with a force law [N] (0 for others)
  Eigen::VectorXd time_lost;                     // per primitive: the time its phase lost to the limits since its start [s]
  SolveResult result;
  Bounds bounds;
  const LimitsCore& limits() const { return limits_; }
  bool limits_on() const { return limits_on_; }
  const std::string& message() const { return message_; }

 private:
  std::shared_ptr<ModelCore> model_;
  std::shared_ptr<GaussCore> solver_;
  double dt_, stop_gain_, time_gain_;
  Eigen::VectorXd q_rest_;
  Gain posture_kp_, posture_kd_;
  bool limits_on_;
  LimitsCore limits_;
  std::vector<PrimitiveCore> prims_;
  RowMatrixXd A_;
  Eigen::VectorXd b_, u1_, F_, q_, qd_;
  std::vector<int> level_end_, yield_start_;
  RowMatrixXd tail_A_, pose_A_;  // a level's rows that yield (appended at its end), a pose's six rows
  Eigen::VectorXd tail_b_, pose_b_, res_;
  std::string message_;
  Eigen::LLT<Eigen::MatrixXd> llt_;  // M's factor, when an active primitive needs M⁻¹
  bool passive_ = false;
  double rank_tol_ = 1e-10;
  // the passive law's SVD of the stacked rows: one per row count, so that none reallocates
  std::vector<Eigen::JacobiSVD<Eigen::MatrixXd>> svd_;
  std::vector<Eigen::MatrixXd> svd_in_;
  Eigen::VectorXd a0_, va_;
  void size_passive();
  void passive_pd(int rows);  // a0_ ← N_E a0_ for the first `rows` rows of A_
};

}  // namespace motorik
