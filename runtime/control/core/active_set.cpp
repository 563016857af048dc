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

void lu_solve_in_place(Ref<MatrixXd> S, Ref<VectorXd> rhs, std::vector<int>& piv) {
  // dgetf2 (partial pivoting, pivot = first largest |S_ik|) then the two triangular solves
  const Index a = S.rows();
  for (Index k = 0; k < a; ++k) {
    Index p = k;
    double best = std::abs(S(k, k));
    for (Index i = k + 1; i < a; ++i) {
      const double v = std::abs(S(i, k));
      if (v > best) {
        best = v;
        p = i;
      }
    }
    piv[k] = static_cast<int>(p);
    if (p != k) S.row(k).swap(S.row(p));
    const Index rest = a - k - 1;
    if (rest > 0) {
      S.col(k).tail(rest) /= S(k, k);
      S.bottomRightCorner(rest, rest).noalias() -= S.col(k).tail(rest) * S.row(k).tail(rest);
    }
  }
  for (Index k = 0; k < a; ++k)
    if (piv[k] != k) std::swap(rhs[k], rhs[piv[k]]);
  S.triangularView<Eigen::UnitLower>().solveInPlace(rhs);
  S.triangularView<Eigen::Upper>().solveInPlace(rhs);
}

ActiveSetQP::ActiveSetQP(int max_vars, int max_rows)
    : max_vars_(max_vars),
      max_rows_(max_rows),
      norms_(max_rows),
      viol_(max_rows),
      Hn_(max_vars),
      z_(max_vars),
      lam_(max_vars + 1),
      r_(max_vars + 1),
      rhs_(max_vars + 1),
      nk_(max_vars),
      CA_(max_vars + 1, max_vars),
      T_(max_vars + 1, max_vars + 1),
      S_(max_vars + 1, max_vars + 1),
      piv_(max_vars + 1) {
  active_.reserve(max_vars + 1);
}

void ActiveSetQP::gather_active(const Ref<const MatrixXd>& C, int p) {
  const Index a = static_cast<Index>(active_.size());
  for (Index j = 0; j < a; ++j) CA_.row(j).head(p) = C.row(active_[j]);
}

void ActiveSetQP::onto_active(const Ref<const MatrixXd>& Hinv, const Ref<const MatrixXd>& C,
                              const Ref<const VectorXd>& d, Ref<VectorXd> y, int p) {
  // y moved (in the H metric) so that the active rows hold exactly again:
  // y − H⁻¹Cₐᵀ (Cₐ H⁻¹ Cₐᵀ)⁻¹ (Cₐ y − dₐ)
  const Index a = static_cast<Index>(active_.size());
  gather_active(C, p);
  auto CA = CA_.topLeftCorner(a, p);
  auto res = rhs_.head(a);
  res.noalias() = CA * y;
  for (Index j = 0; j < a; ++j) res[j] -= d[active_[j]];
  auto HC = T_.topLeftCorner(p, a);
  HC.noalias() = Hinv * CA.transpose();
  auto S = S_.topLeftCorner(a, a);
  S.noalias() = CA * HC;
  lu_solve_in_place(S, res, piv_);
  y.noalias() -= HC * res;
}

int ActiveSetQP::solve(const Ref<const MatrixXd>& Hinv, const Ref<const VectorXd>& y0, const Ref<const MatrixXd>& C,
                       const Ref<const VectorXd>& d, Ref<VectorXd> y, int max_iter) {
  const Index n = C.rows();
  const int p = static_cast<int>(C.cols());
  y = y0;
  active_.clear();
  if (n == 0) return QP_OPTIMAL;
  for (Index i = 0; i < n; ++i) {
    const double s = std::sqrt(C.row(i).squaredNorm());
    norms_[i] = s == 0.0 ? 1.0 : s;
  }
  Index n_lam = 0;
  if (max_iter < 0) max_iter = 3 * static_cast<int>(n + p) + 10;
  auto viol = viol_.head(n);
  auto Hn = Hn_.head(p);
  auto z = z_.head(p);
  auto nk = nk_.head(p);
  for (int it = 0; it < max_iter; ++it) {
    viol.noalias() = C * y;
    viol -= d;
    viol.array() /= norms_.head(n).array();
    for (int j : active_) viol[j] = -kInf;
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
    const double ymax = p > 0 ? y.cwiseAbs().maxCoeff() : 0.0;
    if (!(best > QP_VIOLATION_TOL * (1.0 + ymax))) return QP_OPTIMAL;
    double lam_k = 0.0;
    nk = C.row(k).transpose();
    while (true) {
      Hn.noalias() = Hinv * nk;
      const Index a = static_cast<Index>(active_.size());
      auto r = r_.head(a);
      if (a > 0) {
        gather_active(C, p);
        auto CA = CA_.topLeftCorner(a, p);
        auto T = T_.topLeftCorner(a, p);
        T.noalias() = CA * Hinv;  // (Cₐ H⁻¹) Cₐᵀ, in the reference's order
        auto S = S_.topLeftCorner(a, a);
        S.noalias() = T * CA.transpose();
        r.noalias() = CA * Hn;
        lu_solve_in_place(S, r, piv_);  // dual direction: λ_A decreases by t r
        auto w = rhs_.head(p);
        w.noalias() = CA.transpose() * r;
        w -= nk;
        z.noalias() = Hinv * w;  // primal direction −H⁻¹(n − Cₐᵀ r)
      } else {
        z = -Hn;
      }
      const double nz = nk.dot(z);
      const bool independent = a < p && -nz > QP_DEPENDENT_TOL * nk.dot(Hn);
      const double t_full = independent ? (nk.dot(y) - d[k]) / -nz : kInf;
      double t_part = kInf;
      Index drop = -1;
      for (Index j = 0; j < a; ++j) {
        if (r[j] > QP_TINY && lam_[j] / r[j] < t_part) {
          t_part = lam_[j] / r[j];
          drop = j;
        }
      }
      if (t_full == kInf && drop < 0) return QP_INFEASIBLE;
      if (t_part < t_full) {
        // a multiplier reaches zero first: drop that constraint, keep working on row k
        if (independent) y += t_part * z;
        lam_.head(n_lam) -= t_part * r;
        lam_k += t_part;
        active_.erase(active_.begin() + drop);
        for (Index j = drop; j + 1 < n_lam; ++j) lam_[j] = lam_[j + 1];
        --n_lam;
        continue;
      }
      y += t_full * z;
      lam_.head(n_lam) -= t_full * r;
      lam_[n_lam++] = lam_k + t_full;
      active_.push_back(static_cast<int>(k));
      onto_active(Hinv, C, d, y, p);
      break;
    }
  }
  return QP_MAX_ITER;
}

}  // namespace motorik
