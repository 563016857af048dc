// A skill's primitive bound to the robot, in the compiled tick: its DMP, its space, its gains
// and channels, its force law, and the constraint rows it yields.
//
// Reference: runtime/control/binding.py (BoundPrimitive.advance, _channels, arrival) with
// JointAttractor (4.14-4.16) and FrameAttractor (4.22-4.27) of runtime/control/constraints,
// and runtime/control/force_binding.py (ForcePrimitive: hybrid 4.37-4.40, impedance
// 4.32-4.33, push) for a primitive with a force law.
//
// Every buffer is sized when the primitive is added (`size_buffers`): a tick does not allocate.
#pragma once

#include <Eigen/Dense>
#include <limits>
#include <string>
#include <vector>

#include "dmp_kernel.hpp"
#include "gains.hpp"
#include "model_core.hpp"

namespace motorik {

// A pressing primitive's law (force_binding.ForcePrimitive): the frame's position with the
// surface normal n (world axes, away from the surface), closed on the sensor wrench that is
// handed in before every tick.
struct ForceLaw {
  enum Kind { NONE = 0, HYBRID = 1, PUSH = 2, IMPEDANCE = 3 };
  Kind kind = NONE;
  Eigen::Vector3d n = Eigen::Vector3d::UnitZ();
  Eigen::Matrix<double, 2, 3> T = Eigen::Matrix<double, 2, 3>::Zero();  // tangent directions (rows)
  double target = 0.0;     // F_d [N]
  double gain = 0.0;       // k_i [1/s] of the force integral
  double contact_kp = 0.0, contact_kd = 0.0;   // HybridForce's drift attractor [1/s², 1/s]
  double Md = 1.0, Dd = 0.0, Pd = 0.0;         // impedance [kg, N s/m, N/m] (times I)
  double ori_kp = 0.0, ori_kd = 0.0;           // holding the start orientation [1/s², 1/s]
  // state (set at the primitive's start by the binding, then the tick's)
  Eigen::Vector3d x_s = Eigen::Vector3d::Zero();        // where the primitive started [m]
  Eigen::Matrix3d R_s = Eigen::Matrix3d::Identity();    // its orientation then
  double depth = 0.0;      // impedance: normal set-point into the surface [m]
  double integral = 0.0;   // ∫ k_i (F_d − F_meas) dt, clamped to ±F_d [N]
  double force_cmd = 0.0;  // F commanded along −n [N]
  double force_meas = 0.0; // n · F_sensor [N]
  Eigen::Matrix<double, 6, 1> wrench = Eigen::Matrix<double, 6, 1>::Zero();  // [F; τ] of the sensor [N, N m]
};

struct PrimitiveCore {
  enum Space { JOINT = 0, POSITION = 1, ORIENTATION = 2, POSE = 3 };
  using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  std::string name;
  Space space = JOINT;
  std::vector<int> joints;  // JOINT
  int slot = -1;            // frame slot in the ModelCore (other spaces)
  int k = 0;                // constraint rows: |joints|, 3 or 6 (6 with a force law)
  int priority = 0;
  double sqrt_w = 1.0;
  Gain kp, kd;
  DmpKernel dmp;
  std::vector<int> pos_idx, force_idx, stiff_idx, damp_idx;
  bool plain = true;
  ForceLaw force;
  double error = std::numeric_limits<double>::infinity();
  // when the limits bind (issue 23; active_skill.py): how it gives way (PrimitiveSpec.on_limits),
  // all its rows' tracking error (a pose: [m] and [rad]; its phase stopping), ρ of the last
  // solve [m/s² | rad/s²], the time its phase lost since its start [s], and where its rows sat
  // in the last stack (its kept rows, then the rows that yield at its level's end)
  enum OnLimits { STRETCH = 0, KEEP_ORIENTATION = 1, TRADE = 2 };
  OnLimits on_limits = STRETCH;
  double stop_error = std::numeric_limits<double>::infinity();
  // ‖ẍ_d + K_D ẋ_d‖ of its rows: the demand of the reference's own motion, the part of what
  // the limits deny that slowing the phase can give back (inf for a force law's rows)
  double motion = std::numeric_limits<double>::infinity();
  double residual = 0.0;
  double time_lost = 0.0;
  int row_a = 0, n_a = 0, row_b = 0, n_b = 0;
  // a pose whose position or orientation rows yield when the bounds bind (not a force law's rows)
  bool splits() const { return space == POSE && force.kind == ForceLaw::NONE && on_limits != TRADE; }
  // arrival (binding.BoundPrimitive.arrival) after each tick: the goal of the space (dims), the
  // distance to it [m | rad], the rotation angle to the goal orientation [rad] (inf without
  // one) and the speed of the space [m/s | rad/s]
  Eigen::VectorXd goal;
  double goal_dist = std::numeric_limits<double>::infinity();
  double goal_angle = std::numeric_limits<double>::infinity();
  double speed = std::numeric_limits<double>::infinity();

  // whether the rows need M⁻¹ (a force law or force channels): the tick factors M once for all
  bool needs_minv() const { return force.kind != ForceLaw::NONE || !force_idx.empty(); }

  // after the fields above are set: every buffer the tick uses, sized for nv joints
  void size_buffers(int nv);

  // the rows of this tick into A (k, nv) and b (k); the DMP has been stepped. `llt` is M's
  // Cholesky factor of this tick when needs_minv(), else unused.
  void rows(const ModelCore& model, const Eigen::VectorXd& q, const Eigen::VectorXd& qd, double dt,
            const Eigen::LLT<Eigen::MatrixXd>& llt, Eigen::Ref<RowMatrixXd> A, Eigen::Ref<Eigen::VectorXd> b);

  // goal, goal_dist, goal_angle, speed at this tick's state (after `rows`)
  void arrival(const ModelCore& model, const Eigen::VectorXd& q, const Eigen::VectorXd& qd);

 private:
  void force_rows(const ModelCore& model, const Eigen::VectorXd& qd, double dt, const Eigen::LLT<Eigen::MatrixXd>& llt,
                  Eigen::Ref<RowMatrixXd> A, Eigen::Ref<Eigen::VectorXd> b);
  void channels(const ModelCore& model, const Eigen::LLT<Eigen::MatrixXd>& llt);
  Eigen::VectorXd y_, yd_, ydd_, e_, vel_, off_, F_, nv_, mot_;  // (dims) and (nv) work buffers
  Eigen::MatrixXd lam_inv_, minv_jt_;                     // (dims, dims), (nv, 3)
};

}  // namespace motorik
