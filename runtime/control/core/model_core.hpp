// The robot model of the compiled tick: Pinocchio's M, h, g and the kinematics of the frames a
// skill uses, computed once per tick.
//
// Reference implementation: motorik.robots.RobotModel.compute (and its cached readers
// jacobian / jdot_qd / position / rotation): the same Pinocchio algorithms in the same
// order on a copy of the same pinocchio::Model (handed over serialized), so the numbers are
// the same.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

namespace motorik {

class ModelCore {
 public:
  using Matrix6x = Eigen::Matrix<double, 6, Eigen::Dynamic>;

  // `serialized`: pinocchio.Model.saveToString(); `frames`: the frame ids whose kinematics
  // the tick needs (slots 0..n-1 in this order).
  ModelCore(const std::string& serialized, const std::vector<int>& frames);

  // M (symmetric), h = C q̇ + G, g = G, and for every frame slot: J (6, nv) world-aligned at
  // the frame origin, J̇ q̇ (6), position (3), rotation (3, 3).
  void compute(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd);

  int nv() const { return nv_; }
  int n_frames() const { return static_cast<int>(frames_.size()); }
  int slot_of(int frame_id) const;  // -1 when the frame is not one of the slots

  Eigen::MatrixXd M;
  Eigen::VectorXd h, g;
  std::vector<Matrix6x> J;
  std::vector<Eigen::Matrix<double, 6, 1>> jdot_qd;
  std::vector<Eigen::Vector3d> position;
  std::vector<Eigen::Matrix3d> rotation;

 private:
  struct Pin;  // pinocchio's Model and Data: only model_core.cpp includes Pinocchio (compile time)
  std::shared_ptr<Pin> pin_;
  int nv_ = 0;
  std::vector<int> frames_;
  Eigen::VectorXd zero_;
};

}  // namespace motorik
