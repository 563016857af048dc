// A skill's primitive bound to the robot, in the compiled tick: its DMP, its space, its gains
// and channels, and the constraint rows it yields.
//
// Reference: runtime/control/binding.py (BoundPrimitive.advance and _channels) with
// JointAttractor (4.14-4.16) and FrameAttractor (4.22-4.27) of runtime/control/constraints.
#pragma once

#include <Eigen/Dense>
#include <string>
#include <vector>

#include "dmp_kernel.hpp"
#include "gains.hpp"
#include "model_core.hpp"

namespace motorik {

struct PrimitiveCore {
  enum Space { JOINT = 0, POSITION = 1, ORIENTATION = 2, POSE = 3 };
  std::string name;
  Space space = JOINT;
  std::vector<int> joints;  // JOINT
  int slot = -1;            // frame slot in the ModelCore (other spaces)
  int k = 0;                // constraint rows: |joints|, 3 or 6
  int priority = 0;
  double sqrt_w = 1.0;
  Gain kp, kd;
  DmpKernel dmp;
  std::vector<int> pos_idx, force_idx, stiff_idx, damp_idx;
  bool plain = true;
  double error = std::numeric_limits<double>::infinity();
  bool active_before = false;

  // the rows of this tick into A (k, nv) and b (k); the DMP has been stepped
  void rows(const ModelCore& model, const Eigen::VectorXd& q, const Eigen::VectorXd& qd,
            Eigen::Ref<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> A,
            Eigen::Ref<Eigen::VectorXd> b);

 private:
  Eigen::VectorXd y_, yd_, ydd_, e_;
};

}  // namespace motorik
