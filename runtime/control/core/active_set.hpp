// A small strictly convex QP with inequalities, by the dual active-set method (Goldfarb &
// Idnani 1983) in unit-metric coordinates, compiled: a port of runtime/control/active_set.py
// (solve_qp), the reference whose docstring documents the method. Same iteration, same
// tolerances; the directions come from a QR of the active rows (modified Gram-Schmidt, twice:
// the same Q R as the reference's Householder QR up to column signs, which the steps do not
// depend on). The buffers are sized at construction, so a solve does not allocate.
//
//     minimise ½ ‖w − w0‖²   subject to   C w ≤ d.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace motorik {

enum QPStatus { QP_OPTIMAL = 0, QP_INFEASIBLE = 1, QP_MAX_ITER = 2 };

constexpr double QP_VIOLATION_TOL = 1e-12;  // active_set.VIOLATION_TOL
constexpr double QP_TINY = 1e-14;           // active_set._TINY
constexpr double QP_DEPENDENT_TOL = 1e-13;  // active_set.DEPENDENT_TOL
constexpr double QP_DEGENERATE_TOL = 1e-9;  // active_set.DEGENERATE_TOL

class ActiveSetQP {
 public:
  // At most max_vars variables (p) and max_rows constraints (n).
  ActiveSetQP(int max_vars, int max_rows);

  // w (p) receives the solution (or the last iterate if INFEASIBLE / MAX_ITER); returns a
  // QPStatus. Rows with d = +inf are never active. max_iter < 0: 3 (n + p) + 10.
  int solve(const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::VectorXd>& w0,
            const Eigen::Ref<const Eigen::VectorXd>& d, Eigen::Ref<Eigen::VectorXd> w, int max_iter = -1);

  // The rows active at the solution, in the order they were added (as the reference's list).
  const std::vector<int>& active() const { return active_; }
  int max_vars() const { return max_vars_; }
  int max_rows() const { return max_rows_; }

 private:
  // Q (p, a), R (a, a) of the active rows' transpose into Q_, R_
  void qr_active(const Eigen::Ref<const Eigen::MatrixXd>& C, int p);
  void onto_active(const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::VectorXd>& d,
                   Eigen::Ref<Eigen::VectorXd> w, int p);

  int max_vars_, max_rows_;
  std::vector<int> active_, met_;
  Eigen::VectorXd norms_, viol_, z_, lam_, r_, qn_, nk_, v_;
  Eigen::MatrixXd Q_, R_;  // (p_max, p_max)
};

}  // namespace motorik
