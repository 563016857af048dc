// The generalized Gauss solver with strict priorities and joint limits, compiled.
//
// A C++ port of runtime/control/gauss.py (GaussSolver.solve and _solve_bounded) and
// runtime/control/active_set.py (solve_qp), computing the same numbers (to rounding, the
// tests hold them equal to 1e-10): the Python code is the reference implementation and its
// docstrings are the documentation of the method.
//
// Allocation: every buffer is sized at construction for at most `max_rows` task rows;
// Eigen decompositions are kept as members and reuse their storage while the shapes of
// consecutive calls repeat (the same skill tick after tick), so a steady-state solve does
// not allocate.
#pragma once

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

namespace motorik {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

enum class Metric { Minv2, Minv1, Identity, Constant };  // "M^-2", "M^-1", "I", "torque"/array (constant W)

// Per-tick inequalities above every level (JointLimits.bounds): q̈ in [qdd_lo, qdd_hi]
// (nv) and u in [u_lo, u_hi] (m); ±inf = unbounded.
struct Bounds {
  VectorXd qdd_lo, qdd_hi, u_lo, u_hi;
};

// A bound that holds with equality at the solution: kind 0 = torque, 1 = acceleration;
// joint index; side +1 upper, -1 lower.
struct ActiveBound {
  int kind, joint, side;
};

struct SolveResult {
  VectorXd u;                    // (m) motor command [N m]
  VectorXd qdd;                  // (nv) predicted accelerations
  std::vector<double> damping;   // per level
  std::vector<int> rank;         // per level
  bool limited = false;          // the bounds changed the command
  bool relaxed = false;          // acceleration bounds relaxed (torques cannot brake in time)
  std::vector<ActiveBound> active;
};

// Status codes of solve(): 0 ok; otherwise a ControlError the tick turns into a safe hold.
enum SolveStatus { SOLVE_OK = 0, SOLVE_NOT_SPD = 1, SOLVE_NONFINITE = 2, SOLVE_SVD_FAILED = 3,
                   SOLVE_QP_FAILED = 4, SOLVE_INFEASIBLE = 5 };

class GaussCore {
 public:
  // nv joints; metric kind; for Metric::Constant the factor W (m, m) with W Wᵀ = N⁻¹
  // (GaussSolver._W, computed in Python at bind time); actuation D (nv, m) or empty;
  // rank_tol, damping_eps as GaussSolver; fast: the QR path for leading levels.
  GaussCore(int nv, Metric metric, const MatrixXd& W, const MatrixXd& actuation, double rank_tol,
            double damping_eps, bool fast, int max_rows);

  // One solve. A (rows, nv) and b (rows) stack every level's constraints; level k's rows
  // are [level_end[k-1], level_end[k]) (level_end has one entry per level). u1 may be
  // null (zero), bounds may be null (no inequalities). Returns a SolveStatus; on error,
  // `message()` names what was wrong ("levels[1]: SVD did not converge", "M is not
  // positive definite (leading minor 3 of 7)", ...).
  int solve(const MatrixXd& M, const VectorXd& F, const Eigen::Ref<const RowMatrixXd>& A,
            const Eigen::Ref<const VectorXd>& b, const std::vector<int>& level_end, const VectorXd* u1,
            const Bounds* bounds, SolveResult& out);

  const std::string& message() const { return message_; }
  int nv() const { return nv_; }
  int m() const { return m_; }

 private:
  struct Impl;
  int nv_, m_;
  std::string message_;
  std::shared_ptr<Impl> impl_;
};

}  // namespace motorik
