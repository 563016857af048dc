// A small strictly convex QP with inequalities, by the dual active-set method (Goldfarb &
// Idnani 1983), compiled: a port of runtime/control/active_set.py (solve_qp), the reference
// whose docstring documents the method. Same iteration, same tolerances; the buffers are
// sized at construction, so a solve does not allocate.
//
//     minimise ½ (y − y0)ᵀ H (y − y0)   subject to   C y ≤ d,   given H⁻¹ (p, p) and y0 (p).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace motorik {

enum QPStatus { QP_OPTIMAL = 0, QP_INFEASIBLE = 1, QP_MAX_ITER = 2 };

constexpr double QP_VIOLATION_TOL = 1e-12;  // active_set.VIOLATION_TOL
constexpr double QP_TINY = 1e-14;           // active_set._TINY
constexpr double QP_DEPENDENT_TOL = 1e-10;  // active_set.DEPENDENT_TOL

class ActiveSetQP {
 public:
  // At most max_vars variables (p) and max_rows constraints (n).
  ActiveSetQP(int max_vars, int max_rows);

  // y (p) receives the solution (or the last iterate if INFEASIBLE / MAX_ITER); returns a
  // QPStatus. Rows with d = +inf are never active. max_iter < 0: 3 (n + p) + 10.
  int solve(const Eigen::Ref<const Eigen::MatrixXd>& Hinv, const Eigen::Ref<const Eigen::VectorXd>& y0,
            const Eigen::Ref<const Eigen::MatrixXd>& C, const Eigen::Ref<const Eigen::VectorXd>& d,
            Eigen::Ref<Eigen::VectorXd> y, int max_iter = -1);

  // The rows active at the solution, in the order they were added (as the reference's list).
  const std::vector<int>& active() const { return active_; }
  int max_vars() const { return max_vars_; }
  int max_rows() const { return max_rows_; }

 private:
  void gather_active(const Eigen::Ref<const Eigen::MatrixXd>& C, int p);
  void onto_active(const Eigen::Ref<const Eigen::MatrixXd>& Hinv, const Eigen::Ref<const Eigen::MatrixXd>& C,
                   const Eigen::Ref<const Eigen::VectorXd>& d, Eigen::Ref<Eigen::VectorXd> y, int p);

  int max_vars_, max_rows_;
  std::vector<int> active_;
  Eigen::VectorXd norms_, viol_, Hn_, z_, lam_, r_, rhs_, nk_;
  Eigen::MatrixXd CA_, T_, S_;  // active rows (a, p), CA H⁻¹ (a, p) or H⁻¹ CAᵀ (p, a), the normal matrix (a, a)
  std::vector<int> piv_;
};

// x = S⁻¹ rhs in place (rhs becomes x) by LU with partial pivoting (as numpy.linalg.solve);
// S (a, a) is overwritten. piv needs a entries.
void lu_solve_in_place(Eigen::Ref<Eigen::MatrixXd> S, Eigen::Ref<Eigen::VectorXd> rhs, std::vector<int>& piv);

}  // namespace motorik
