// The dual active-set QP: a port of runtime/control/active_set.py (solve_qp, _onto_active).
#include "active_set.hpp"

#include <cmath>
#include <limits>

namespace motorik {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::Ref;
using Eigen::VectorXd;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}

ActiveSetQP::ActiveSetQP(int max_vars, int max_rows)
    : max_vars_(max_vars),
      max_rows_(max_rows),
      norms_(max_rows),
      viol_(max_rows),
      z_(max_vars),
      lam_(max_vars + 1),
      r_(max_vars + 1),
      qn_(max_vars + 1),
      nk_(max_vars),
      v_(max_vars),
      Q_(max_vars, max_vars + 1),
      R_(max_vars + 1, max_vars + 1) {
  active_.reserve(max_vars + 1);
  met_.reserve(max_rows);
}

void ActiveSetQP::qr_active(const Ref<const MatrixXd>& C, int p) {
  // modified Gram-Schmidt, each column orthogonalised twice ("twice is enough")
  const Index a = static_cast<Index>(active_.size());
  auto v = v_.head(p);
  for (Index j = 0; j < a; ++j) {
    v = C.row(active_[j]).transpose();
    for (Index i = 0; i < j; ++i) R_(i, j) = 0.0;
    for (int pass = 0; pass < 2; ++pass)
      for (Index i = 0; i < j; ++i) {
        const double c = Q_.col(i).head(p).dot(v);
        R_(i, j) += c;
        v -= c * Q_.col(i).head(p);
      }
    const double nrm = std::sqrt(v.squaredNorm());
    R_(j, j) = nrm;
    Q_.col(j).head(p) = v / nrm;
  }
}

void ActiveSetQP::onto_active(const Ref<const MatrixXd>& C, const Ref<const VectorXd>& d, Ref<VectorXd> w, int p) {
  // w − Q R⁻ᵀ (Cₐ w − dₐ): the least-distance move that makes the active rows hold exactly
  const Index a = static_cast<Index>(active_.size());
  qr_active(C, p);
  auto x = qn_.head(a);
  for (Index j = 0; j < a; ++j) x[j] = C.row(active_[j]).dot(w) - d[active_[j]];
  R_.topLeftCorner(a, a).triangularView<Eigen::Upper>().transpose().solveInPlace(x);
  w.noalias() -= Q_.topLeftCorner(p, a) * x;
}

int ActiveSetQP::solve(const Ref<const MatrixXd>& C, const Ref<const VectorXd>& w0, const Ref<const VectorXd>& d,
                       Ref<VectorXd> w, int max_iter) {
  const Index n = C.rows();
  const int p = static_cast<int>(C.cols());
  w = w0;
  active_.clear();
  met_.clear();
  if (n == 0) return QP_OPTIMAL;
  for (Index i = 0; i < n; ++i) {
    const double s = std::sqrt(C.row(i).squaredNorm());
    norms_[i] = s == 0.0 ? 1.0 : s;
  }
  Index n_lam = 0;
  if (max_iter < 0) max_iter = 3 * static_cast<int>(n + p) + 10;
  auto viol = viol_.head(n);
  auto z = z_.head(p);
  auto nk = nk_.head(p);
  for (int it = 0; it < max_iter; ++it) {
    viol.noalias() = C * w;
    viol -= d;
    viol.array() /= norms_.head(n).array();
    for (int j : active_) viol[j] = -kInf;
    for (int j : met_) viol[j] = -kInf;
    // numpy.argmax: the first largest (the first NaN if any)
    Index k = 0;
    double best = viol[0];
    if (!std::isnan(best)) {
      for (Index i = 1; i < n; ++i) {
        const double v = viol[i];
        if (std::isnan(v)) {
          k = i;
          best = v;
          break;
        }
        if (v > best) {
          best = v;
          k = i;
        }
      }
    }
    const double scale = 1.0 + (p > 0 ? w.cwiseAbs().maxCoeff() : 0.0);
    if (!(best > QP_VIOLATION_TOL * scale)) return QP_OPTIMAL;
    double lam_k = 0.0;
    nk = C.row(k).transpose();
    while (true) {
      const Index a = static_cast<Index>(active_.size());
      auto r = r_.head(a);
      if (a > 0) {
        qr_active(C, p);
        auto qn = qn_.head(a);
        qn.noalias() = Q_.topLeftCorner(p, a).transpose() * nk;
        r = qn;
        R_.topLeftCorner(a, a).triangularView<Eigen::Upper>().solveInPlace(r);  // dual direction
        z.noalias() = Q_.topLeftCorner(p, a) * qn;
        z -= nk;  // primal direction −(I − Q Qᵀ) n
      } else {
        z = -nk;
      }
      const double zz = z.squaredNorm();
      const bool independent = a < p && zz > (QP_DEPENDENT_TOL * QP_DEPENDENT_TOL) * nk.squaredNorm();
      const double t_full = independent ? (nk.dot(w) - d[k]) / zz : kInf;
      double t_part = kInf;
      Index drop = -1;
      for (Index j = 0; j < a; ++j) {
        if (r[j] > QP_TINY && lam_[j] / r[j] < t_part) {
          t_part = lam_[j] / r[j];
          drop = j;
        }
      }
      if (t_full == kInf && drop < 0) {
        if ((nk.dot(w) - d[k]) / norms_[k] <= QP_DEGENERATE_TOL * scale) {
          met_.push_back(static_cast<int>(k));  // a degenerate vertex: violated by rounding only
          break;
        }
        return QP_INFEASIBLE;
      }
      if (t_part < t_full) {
        // a multiplier reaches zero first: drop that constraint, keep working on row k
        if (independent) w += t_part * z;
        lam_.head(n_lam) -= t_part * r;
        lam_k += t_part;
        active_.erase(active_.begin() + drop);
        for (Index j = drop; j + 1 < n_lam; ++j) lam_[j] = lam_[j + 1];
        --n_lam;
        continue;
      }
      w += t_full * z;
      lam_.head(n_lam) -= t_full * r;
      lam_[n_lam++] = lam_k + t_full;
      active_.push_back(static_cast<int>(k));
      onto_active(C, d, w, p);
      break;
    }
  }
  return QP_MAX_ITER;
}

}  // namespace motorik
