// The generalized Gauss solver with strict priorities and joint limits, compiled.
//
// A C++ port of runtime/control/gauss.py (GaussSolver.solve and _solve_bounded) and
// runtime/control/active_set.py (solve_qp), computing the same numbers (to rounding, the
// tests hold them equal to 1e-10): the Python code is the reference implementation and its
// docstrings are the documentation of the method. The steps, their order and every
// tolerance (rank_tol, damping_eps, NULL_WEIGHT, RELAX_WEIGHT, the QP's) are the same; the
// factorizations are Eigen's (LLT, HouseholderQR, JacobiSVD) instead of LAPACK's, which
// changes the result only by rounding: the null-space bases may differ by a rotation, which
// the solution does not depend on.
//
// Allocation: every buffer is sized at construction for at most `max_rows` task rows (a
// call with more grows them once); Eigen decompositions are kept as members, one per level,
// and reuse their storage while the shapes of consecutive calls repeat (the same skill tick
// after tick), so a steady-state solve does not allocate.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

namespace motorik {

using Eigen::MatrixXd;
using Eigen::VectorXd;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
// Inputs taken without a copy whatever their layout: a NumPy (row-major) array or an Eigen
// (column-major) matrix such as Pinocchio's data.M.
using StridedMatrix = Eigen::Ref<const MatrixXd, 0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>>;
using StridedVector = Eigen::Ref<const VectorXd, 0, Eigen::InnerStride<>>;

// "M^-2", "M^-1", "I", and a constant factor W ("torque", an SPD array, or "I" with an
// actuation map: GaussSolver._W)
enum class Metric { Minv2, Minv1, Identity, Constant };

// Per-tick inequalities above every level (JointLimits.bounds): q̈ in [qdd_lo, qdd_hi]
// (nv) and u in [u_lo, u_hi] (m); ±inf (or NaN, as in the reference) = unbounded.
struct Bounds {
  VectorXd qdd_lo, qdd_hi, u_lo, u_hi;
};

// A bound that holds with equality at the solution: kind 0 = torque, 1 = acceleration;
// joint (or actuator) index; side +1 upper, -1 lower.
struct ActiveBound {
  int kind, joint, side;
};

struct SolveResult {
  VectorXd u;                    // (m) motor command [N m]
  VectorXd qdd;                  // (nv) predicted accelerations [rad/s²]
  std::vector<double> damping;   // per level: λ of the damped pseudo-inverse (0 = exact)
  std::vector<int> rank;         // per level: directions controlled in the null space above
  std::vector<double> residual;  // per level: ‖A_k q̈ − b_k‖₂
  bool limited = false;          // the bounds changed the command
  bool relaxed = false;          // acceleration bounds relaxed (torques cannot brake in time)
  std::vector<ActiveBound> active;
};

// Status codes of solve(): 0 ok; otherwise message() says what (the binding raises it as a
// ControlError, the tick turns it into a safe hold).
enum SolveStatus {
  SOLVE_OK = 0,
  SOLVE_NOT_SPD = 1,      // "M is not positive definite (leading minor i of nv)", or singular
  SOLVE_NONFINITE = 2,    // a non-finite command from finite inputs
  SOLVE_SVD_FAILED = 3,   // "levels[k]: SVD did not converge (info i)"
  SOLVE_QP_FAILED = 4,    // an active-set QP did not converge, or the torque bounds are infeasible
  SOLVE_INFEASIBLE = 5,   // "bounded solve: the relaxed bounds are still infeasible"
  SOLVE_BAD_INPUT = 6,    // a non-finite input (named: M, F, u1, levels[k].A/.b) or a wrong shape
};

class GaussCore {
 public:
  // nv joints; metric kind; for Metric::Constant the factor W (m, m) with W Wᵀ = N⁻¹
  // (GaussSolver._W); actuation D (nv, m) or empty (0x0); rank_tol, damping_eps, fast as
  // GaussSolver; max_rows: the task rows the buffers are sized for. Throws
  // std::invalid_argument on inconsistent shapes (the binding validates first, with the
  // reference's messages).
  GaussCore(int nv, Metric metric, const MatrixXd& W, const MatrixXd& actuation, double rank_tol,
            double damping_eps, bool fast, int max_rows);

  // One solve. A (rows, nv) and b (rows) stack every level's constraints; level k's rows
  // are [level_end[k-1], level_end[k]) (level_end has one entry per level). u1 may be
  // null (zero), bounds may be null (no inequalities). Returns a SolveStatus; on error,
  // `message()` names what was wrong. On SOLVE_BAD_INPUT for a non-finite level the message
  // names the level ("levels[1].b contains NaN or inf ..."): the core does not know how a
  // level was assembled; the Python binding names the constraint (levels[1][0].b).
  //
  // yield_start (optional, one entry per level): the bounded path solves level k's rows
  // [yield_start[k], level_end[k]) as a level of their own right after the level's other
  // rows (GaussSolver.solve's `yields`: a pose keeps its position and lets its orientation
  // lag when the bounds bind); an entry at the level's start or end splits nothing. The
  // equality path does not read it.
  int solve(const StridedMatrix& M, const StridedVector& F, const Eigen::Ref<const RowMatrixXd>& A,
            const Eigen::Ref<const VectorXd>& b, const std::vector<int>& level_end, const StridedVector* u1,
            const Bounds* bounds, SolveResult& out, const std::vector<int>* yield_start = nullptr);

  const std::string& message() const { return message_; }
  // after a solve that the bounds limited: A q̈_free − b per row (max_rows; its first rows are
  // the last solve's) of the solution without the bounds (GaussSolution.free_residual)
  const VectorXd& free_residual() const;
  int nv() const { return nv_; }
  int m() const { return m_; }
  int max_rows() const;

 private:
  struct Impl;
  int nv_, m_;
  std::string message_;
  std::shared_ptr<Impl> impl_;
};

}  // namespace motorik
