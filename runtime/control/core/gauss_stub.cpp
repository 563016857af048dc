// TEMPORARY: an equality-only GaussCore (SVD recursion, no QR fast path, no bounds) so that the
// rest of the core builds and can be tested while the full port (gauss.cpp) is written.
// Deleted when gauss.cpp lands.
#include <Eigen/Cholesky>
#include <Eigen/SVD>

#include "gauss.hpp"

namespace motorik {

struct GaussCore::Impl {
  Metric metric;
  MatrixXd W, D;
  double rank_tol, damping_eps;
};

GaussCore::GaussCore(int nv, Metric metric, const MatrixXd& W, const MatrixXd& actuation, double rank_tol,
                     double damping_eps, bool, int)
    : nv_(nv), m_(actuation.size() ? static_cast<int>(actuation.cols()) : nv), impl_(std::make_shared<Impl>()) {
  impl_->metric = metric;
  impl_->W = W;
  impl_->D = actuation;
  impl_->rank_tol = rank_tol;
  impl_->damping_eps = damping_eps;
}

int GaussCore::solve(const MatrixXd& M, const VectorXd& F, const Eigen::Ref<const RowMatrixXd>& A,
                     const Eigen::Ref<const VectorXd>& b, const std::vector<int>& level_end, const VectorXd* u1,
                     const Bounds*, SolveResult& out) {
  Eigen::LLT<MatrixXd> llt(M);
  if (llt.info() != Eigen::Success) {
    message_ = "M is not positive definite";
    return SOLVE_NOT_SPD;
  }
  const MatrixXd L = llt.matrixL();
  const MatrixXd Linv = L.triangularView<Eigen::Lower>().solve(MatrixXd::Identity(nv_, nv_));
  const MatrixXd Minv = Linv.transpose() * Linv;
  const VectorXd rhs = u1 ? VectorXd(F + *u1) : F;
  const VectorXd qdd0 = Minv * rhs;
  MatrixXd W, P;
  switch (impl_->metric) {
    case Metric::Minv2: W = M; P = MatrixXd::Identity(nv_, nv_); break;
    case Metric::Minv1: W = L; P = Linv.transpose(); break;
    case Metric::Identity: W = MatrixXd::Identity(nv_, nv_); P = Minv; break;
    default: W = impl_->W; P = Minv * W; break;
  }
  const MatrixXd D_all = A * P;
  const VectorXd r_all = b - A * qdd0;
  VectorXd delta = VectorXd::Zero(m_);
  MatrixXd Z = MatrixXd::Identity(m_, m_);
  const int n_levels = static_cast<int>(level_end.size());
  out.damping.assign(n_levels, 0.0);
  out.rank.assign(n_levels, 0);
  int lo = 0;
  for (int k = 0; k < n_levels; ++k) {
    const int hi = level_end[k];
    if (hi == lo || Z.cols() == 0) { lo = hi; continue; }
    const MatrixXd Dk = D_all.middleRows(lo, hi - lo);
    const VectorXd r = r_all.segment(lo, hi - lo) - Dk * delta;
    const MatrixXd Dp = Dk * Z;
    Eigen::JacobiSVD<MatrixXd> svd(Dp, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const VectorXd s = svd.singularValues();
    const double scale = Dk.norm();
    int rank = 0;
    for (int i = 0; i < s.size(); ++i) rank += s(i) > impl_->rank_tol * scale;
    out.rank[k] = rank;
    if (rank > 0) {
      const double eps = impl_->damping_eps * scale, smin = s(rank - 1);
      VectorXd sinv(rank);
      double lam2 = 0.0;
      if (smin < eps) { lam2 = eps * eps * (1.0 - (smin / eps) * (smin / eps)); out.damping[k] = std::sqrt(lam2); }
      for (int i = 0; i < rank; ++i) sinv(i) = s(i) / (s(i) * s(i) + lam2);
      const MatrixXd& U = svd.matrixU();
      const MatrixXd& V = svd.matrixV();
      delta += Z * (V.leftCols(rank) * sinv.asDiagonal() * (U.leftCols(rank).transpose() * r));
      Z = (Z * V.rightCols(V.cols() - rank)).eval();
    }
    lo = hi;
  }
  out.u = (u1 ? *u1 : VectorXd::Zero(m_)) + W * delta;
  out.qdd = qdd0 + P * delta;
  out.limited = false;
  out.relaxed = false;
  out.active.clear();
  return SOLVE_OK;
}

}  // namespace motorik
