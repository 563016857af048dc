// The numeric work of one tick after the graph step, compiled: the active primitives' DMP
// steps, their constraint rows into a preallocated stack, the joint-limit bounds, the
// null-space law, the strict-priority Gauss solve under the metric inside the limits.
//
// Reference: the pure-Python path of runtime/loop/active_skill.py (ActiveSkill.control) and
// runtime/loop/tick.py (Runtime._control): the tests hold the two equal.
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

  SkillCore(std::shared_ptr<ModelCore> model, std::shared_ptr<GaussCore> solver, double dt, double phase_stop_gain,
            const Eigen::VectorXd& q_rest, const Gain& posture_kp, const Gain& posture_kd, bool limits_on);

  void set_limits(const Eigen::VectorXd& q_lower, const Eigen::VectorXd& q_upper, const Eigen::VectorXd& qd_max,
                  const Eigen::VectorXd& tau_max, const Eigen::VectorXd& braking) {
    limits_.set(q_lower, q_upper, qd_max, tau_max, braking);
  }
  int add(PrimitiveCore p);  // returns its index; sizes the stack
  PrimitiveCore& primitive(int i) { return prims_.at(i); }
  int size() const { return static_cast<int>(prims_.size()); }

  // One tick for the active primitives (indices, highest priority first) at (q, qd); the
  // model has computed this state. Returns 0 or a status (message() says what failed).
  int tick(const std::vector<int>& active, const Eigen::VectorXd& q, const Eigen::VectorXd& qd);

  // outputs of the last tick
  Eigen::VectorXd u;                 // (m) [N m]
  Eigen::VectorXd phase, error;      // per primitive (every primitive of the skill)
  Eigen::Matrix<bool, Eigen::Dynamic, 1> done;
  SolveResult result;
  Bounds bounds;
  const LimitsCore& limits() const { return limits_; }
  const std::string& message() const { return message_; }

 private:
  std::shared_ptr<ModelCore> model_;
  std::shared_ptr<GaussCore> solver_;
  double dt_, stop_gain_;
  Eigen::VectorXd q_rest_;
  Gain posture_kp_, posture_kd_;
  bool limits_on_;
  LimitsCore limits_;
  std::vector<PrimitiveCore> prims_;
  RowMatrixXd A_;
  Eigen::VectorXd b_, u1_, F_;
  std::vector<int> level_end_;
  std::string message_;
};

}  // namespace motorik
