#include "model_core.hpp"

#include <pinocchio/algorithm/compute-all-terms.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/serialization.hpp>
#include <stdexcept>

#include <pinocchio/multibody.hpp>

namespace motorik {

struct ModelCore::Pin {
  pinocchio::Model model;
  pinocchio::Data data;
  explicit Pin(const std::string& serialized) : model(load(serialized)), data(model) {}
  static pinocchio::Model load(const std::string& serialized) {
    pinocchio::Model m;
    m.loadFromString(serialized);
    return m;
  }
};

ModelCore::ModelCore(const std::string& serialized, const std::vector<int>& frames)
    : pin_(std::make_shared<Pin>(serialized)), frames_(frames) {
  const int nv = nv_ = pin_->model.nv;
  for (int f : frames_)
    if (f < 0 || f >= static_cast<int>(pin_->model.nframes)) throw std::invalid_argument("ModelCore: frame id out of range");
  M.setZero(nv, nv);
  h.setZero(nv);
  g.setZero(nv);
  zero_.setZero(nv);
  J.assign(frames_.size(), Matrix6x::Zero(6, nv));
  jdot_qd.assign(frames_.size(), Eigen::Matrix<double, 6, 1>::Zero());
  position.assign(frames_.size(), Eigen::Vector3d::Zero());
  rotation.assign(frames_.size(), Eigen::Matrix3d::Identity());
}

int ModelCore::slot_of(int frame_id) const {
  for (size_t i = 0; i < frames_.size(); ++i)
    if (frames_[i] == frame_id) return static_cast<int>(i);
  return -1;
}

void ModelCore::compute(const Eigen::Ref<const Eigen::VectorXd>& q, const Eigen::Ref<const Eigen::VectorXd>& qd) {
  auto& model_ = pin_->model;
  auto& data_ = pin_->data;
  // the order of RobotModel.compute: the cached terms must be the same numbers
  pinocchio::computeAllTerms(model_, data_, q, qd);  // M (upper), nle, joint Jacobians, kinematics
  M = data_.M;
  M.triangularView<Eigen::StrictlyLower>() = M.transpose().triangularView<Eigen::StrictlyLower>();
  h = data_.nle;
  g = pinocchio::computeGeneralizedGravity(model_, data_, q);
  pinocchio::forwardKinematics(model_, data_, q, qd, zero_);  // q̈ = 0: the classical acceleration is J̇ q̇
  pinocchio::updateFramePlacements(model_, data_);
  const auto rf = pinocchio::LOCAL_WORLD_ALIGNED;
  for (size_t i = 0; i < frames_.size(); ++i) {
    const auto fid = static_cast<pinocchio::FrameIndex>(frames_[i]);
    J[i].setZero();
    pinocchio::getFrameJacobian(model_, data_, fid, rf, J[i]);
    jdot_qd[i] = pinocchio::getFrameClassicalAcceleration(model_, data_, fid, rf).toVector();
    position[i] = data_.oMf[fid].translation();
    rotation[i] = data_.oMf[fid].rotation();
  }
}

}  // namespace motorik
