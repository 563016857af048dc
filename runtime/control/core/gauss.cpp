// The generalized Gauss solver, compiled: a port of runtime/control/gauss.py (GaussSolver.solve,
// _leading_block, _solve_bounded, _maps, _bound_rows, _relax). The comments name the
// reference's step each block mirrors; the reasons are in the reference's docstrings.
#include "gauss.hpp"

#include <Eigen/Cholesky>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "active_set.hpp"

namespace motorik {

using Eigen::Index;
using Eigen::Ref;

namespace {

constexpr double NULL_WEIGHT = 1e-9;   // gauss.NULL_WEIGHT: a level's free directions in its QP, relative to ‖D_k‖_F²
constexpr double RELAX_WEIGHT = 1e-8;  // gauss.RELAX_WEIGHT: ‖δ‖² in the relaxation
constexpr double ZERO_ROW = 1e-12;     // gauss.ZERO_ROW: a bound row this small in a level's free space is left out
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string shape(Index r, Index c) { return "(" + std::to_string(r) + ", " + std::to_string(c) + ")"; }
std::string shape(Index n) { return "(" + std::to_string(n) + ",)"; }

// numpy.maximum / numpy.minimum: NaN if either is NaN
inline double np_max(double a, double b) { return (std::isnan(a) || std::isnan(b)) ? kNaN : (a > b ? a : b); }
inline double np_min(double a, double b) { return (std::isnan(a) || std::isnan(b)) ? kNaN : (a < b ? a : b); }

struct LevelSVD {
  MatrixXd Dp;                    // the level seen inside the null space above (rows_k, free)
  Eigen::JacobiSVD<MatrixXd> svd;  // keeps its storage while Dp's shape repeats
};

LevelSVD& level_svd(std::vector<LevelSVD>& levels, int k) {
  if (static_cast<int>(levels.size()) <= k) levels.resize(k + 1);
  return levels[k];
}

}  // namespace

struct GaussCore::Impl {
  int nv, m, max_rows;
  Metric metric;
  bool actuated;
  MatrixXd W, D, DW;  // constant factor (Metric::Constant), actuation map, D W (or W)
  double rank_tol, damping_eps;
  bool fast;

  // the equality path
  MatrixXd L, Linv, Minv;  // (nv, nv); L's strict upper triangle stays zero
  VectorXd rhs, qdd0, Du;  // (nv)
  MatrixXd Dall, AMinv;    // (max_rows, m), (max_rows, nv)
  VectorXd rall, rk, res, res_free, trow;  // (max_rows)
  VectorXd delta, step, stepz, coef, Wd, tm;  // (m); tm, tnv, trow: a product before it is added, as numpy orders it
  VectorXd tnv;                              // (nv)
  MatrixXd Z[2];           // (m, m): the null-space basis, ping-pong so that Z Vnull needs no temporary
  int zi = 0;
  Eigen::HouseholderQR<MatrixXd> qr;
  MatrixXd Qfull, Rinv;  // (m, m)
  VectorXd qr_work;      // (m)
  std::vector<LevelSVD> eq, bd;  // one SVD per level: equality path, bounded path

  // the bounded path
  MatrixXd Wm, Pm;      // (m, m), (nv, m): u = u1 + W δ, q̈ = q̈0 + P δ
  MatrixXd C, Cz, Cx, CzT;  // (nb_max, m), (nb_max, m), (nb_max, m + 2 nv), (nb_max, m + 2 nv)
  MatrixXd T;                // (m, m): the level's unit-metric factor, H⁻¹ = T Tᵀ
  VectorXd d, dz, slack, y0, y, u1v, root_h, c_norms2, dzf;
  std::vector<ActiveBound> rows;
  std::vector<int> fine_end, fine_owner;  // the bounded path's QP ranges (a level split by yield_start) and their level
  ActiveSetQP qp;

  Impl(int nv_, int m_, int max_rows_)
      : nv(nv_), m(m_), max_rows(max_rows_), qp(m_ + 2 * nv_, 2 * (m_ + nv_)) {
    const int nb = 2 * (m + nv), p = m + 2 * nv;
    L = MatrixXd::Zero(nv, nv);
    Linv.resize(nv, nv);
    Minv.resize(nv, nv);
    rhs.resize(nv);
    qdd0.resize(nv);
    Du.resize(nv);
    grow_rows(max_rows);
    delta.resize(m);
    step.resize(m);
    stepz.resize(m);
    coef.resize(m);
    Wd.resize(m);
    tm.resize(m);
    tnv.resize(nv);
    Z[0].resize(m, m);
    Z[1].resize(m, m);
    qr = Eigen::HouseholderQR<MatrixXd>(m, m);
    Qfull.resize(m, m);
    Rinv.resize(m, m);
    qr_work.resize(m);
    Wm.resize(m, m);
    Pm.resize(nv, m);
    C.resize(nb, m);
    Cz.resize(nb, m);
    Cx.resize(nb, p);
    CzT.resize(nb, p);
    T.resize(m, m);
    d.resize(nb);
    dz.resize(nb);
    dzf.resize(nb);
    slack.resize(nb);
    c_norms2.resize(nb);
    y0.resize(p);
    y.resize(p);
    u1v.resize(m);
    root_h.resize(p);
    rows.reserve(nb);
    fine_end.reserve(2 * max_rows + 2);  // a level per row at most, each split in two
    fine_owner.reserve(2 * max_rows + 2);
  }

  void grow_rows(int n) {
    max_rows = n;
    fine_end.reserve(2 * n + 2);
    fine_owner.reserve(2 * n + 2);
    Dall.resize(n, m);
    AMinv.resize(n, nv);
    rall.resize(n);
    rk.resize(n);
    res.resize(n);
    res_free.setZero(n);
    trow.resize(std::max(n, 2 * (m + nv)));
  }

  MatrixXd& Zc() { return Z[zi]; }
  // Z ← Z_old V_null (or V_null) into the other buffer
  void next_Z(bool has_Z, int free, const Ref<const MatrixXd>& Vnull) {
    MatrixXd& dst = Z[1 - zi];
    if (has_Z)
      dst.leftCols(Vnull.cols()).noalias() = Z[zi].leftCols(free) * Vnull;
    else
      dst.leftCols(Vnull.cols()) = Vnull;
    zi = 1 - zi;
  }
};

GaussCore::GaussCore(int nv, Metric metric, const MatrixXd& W, const MatrixXd& actuation, double rank_tol,
                     double damping_eps, bool fast, int max_rows)
    : nv_(nv) {
  if (nv <= 0) throw std::invalid_argument("GaussCore: nv must be positive, got " + std::to_string(nv));
  const bool actuated = actuation.size() > 0;
  if (actuated && actuation.rows() != nv)
    throw std::invalid_argument("GaussCore: the actuation map must have shape (" + std::to_string(nv) + ", m), got " +
                                shape(actuation.rows(), actuation.cols()));
  m_ = actuated ? static_cast<int>(actuation.cols()) : nv;
  if (actuated && (metric == Metric::Minv2 || metric == Metric::Minv1))
    throw std::invalid_argument("GaussCore: M^-2 and M^-1 are joint-space metrics; with an actuation map use I or a constant W");
  if (max_rows < 0) max_rows = 0;
  impl_ = std::make_shared<Impl>(nv, m_, max_rows);
  Impl& s = *impl_;
  s.actuated = actuated;
  s.rank_tol = rank_tol;
  s.damping_eps = damping_eps;
  s.fast = fast;
  s.metric = metric;
  if (actuated) s.D = actuation;
  if (metric == Metric::Identity && actuated) {  // gauss.py: _W = I (m, m) and the constant-W branches
    s.metric = Metric::Constant;
    s.W = MatrixXd::Identity(m_, m_);
  } else if (metric == Metric::Constant) {
    if (W.rows() != m_ || W.cols() != m_)
      throw std::invalid_argument("GaussCore: W must have shape " + shape(m_, m_) + ", got " + shape(W.rows(), W.cols()));
    s.W = W;
  }
  if (s.metric == Metric::Constant) s.DW = actuated ? MatrixXd(s.D * s.W) : s.W;
}

int GaussCore::max_rows() const { return impl_->max_rows; }
const VectorXd& GaussCore::free_residual() const { return impl_->res_free; }

namespace {

// _raise_bad_input at the granularity the core knows (levels, not their constraints)
bool name_bad_input(std::string& message, const StridedMatrix& M, const StridedVector& F,
                    const Ref<const RowMatrixXd>& A, const Ref<const VectorXd>& b, const std::vector<int>& level_end,
                    const StridedVector* u1) {
  if (!M.allFinite()) {
    message = "M (mass matrix) contains NaN or inf; is the robot state (q) finite?";
    return true;
  }
  if (!F.allFinite()) {
    message = "F (= -(C qd + G)) contains NaN or inf; is the robot state (q, qd) finite?";
    return true;
  }
  if (u1 && !u1->allFinite()) {
    message = "u1 (joint-space law) contains NaN or inf";
    return true;
  }
  int lo = 0;
  for (size_t k = 0; k < level_end.size(); ++k) {
    const int hi = level_end[k];
    if (!A.middleRows(lo, hi - lo).allFinite()) {
      message = "levels[" + std::to_string(k) + "].A contains NaN or inf";
      return true;
    }
    if (!b.segment(lo, hi - lo).allFinite()) {
      message = "levels[" + std::to_string(k) + "].b contains NaN or inf (a NaN state or target?)";
      return true;
    }
    lo = hi;
  }
  return false;
}

}  // namespace

int GaussCore::solve(const StridedMatrix& M, const StridedVector& F, const Ref<const RowMatrixXd>& A,
                     const Ref<const VectorXd>& b, const std::vector<int>& level_end, const StridedVector* u1,
                     const Bounds* bounds, SolveResult& out,
                     const std::vector<int>* yield_start) {
  Impl& s = *impl_;
  const int nv = nv_, m = m_;
  // -- shapes (the binding checks them first, with the reference's messages) ----------
  if (M.rows() != nv || M.cols() != nv || F.size() != nv) {
    message_ = "M must be " + shape(nv, nv) + " and F " + shape(nv) + ", got M " + shape(M.rows(), M.cols()) + " and F " +
               shape(F.size());
    return SOLVE_BAD_INPUT;
  }
  if (u1 && u1->size() != m) {
    message_ = "u1 must have shape " + shape(m) + ", got " + shape(u1->size());
    return SOLVE_BAD_INPUT;
  }
  const int n_rows = static_cast<int>(A.rows());
  if ((n_rows > 0 && A.cols() != nv) || b.size() != n_rows) {
    message_ = "levels: the stacked A must be (k, " + std::to_string(nv) + ") and b (k,), got A " +
               shape(A.rows(), A.cols()) + " and b " + shape(b.size());
    return SOLVE_BAD_INPUT;
  }
  const int n_levels = static_cast<int>(level_end.size());
  {
    int prev = 0;
    for (int e : level_end) {
      if (e < prev || e > n_rows) {
        message_ = "levels: level_end must be non-decreasing row ends within the " + std::to_string(n_rows) + " rows";
        return SOLVE_BAD_INPUT;
      }
      prev = e;
    }
    if (prev != n_rows) {
      message_ = "levels: the last level must end at row " + std::to_string(n_rows) + ", got " + std::to_string(prev);
      return SOLVE_BAD_INPUT;
    }
  }
  if (bounds && (bounds->qdd_lo.size() != nv || bounds->qdd_hi.size() != nv || bounds->u_lo.size() != m ||
                 bounds->u_hi.size() != m)) {
    message_ = "bounds: qdd_lo, qdd_hi must have shape " + shape(nv) + " and u_lo, u_hi " + shape(m);
    return SOLVE_BAD_INPUT;
  }
  if (n_rows > s.max_rows) s.grow_rows(n_rows);  // the one allocation a larger skill costs

  out.damping.assign(n_levels, 0.0);
  out.rank.assign(n_levels, 0);
  out.residual.assign(n_levels, 0.0);
  out.active.clear();
  out.limited = out.relaxed = false;
  out.u.resize(m);
  out.qdd.resize(nv);

  // -- Cholesky of M, explicit L⁻¹, M⁻¹ = L⁻ᵀ L⁻¹ ------------------------------------
  s.L.triangularView<Eigen::Lower>() = M;
  const Index failed = Eigen::internal::llt_inplace<double, Eigen::Lower>::blocked(s.L);
  if (failed >= 0) {
    if (name_bad_input(message_, M, F, A, b, level_end, u1)) return SOLVE_BAD_INPUT;
    message_ = "M is not positive definite (leading minor " + std::to_string(failed + 1) + " of " + std::to_string(nv) + ")";
    return SOLVE_NOT_SPD;
  }
  for (int i = 0; i < nv; ++i) {
    if (s.L(i, i) == 0.0) {
      message_ = "M is singular to working precision (pivot " + std::to_string(i + 1) + " of " + std::to_string(nv) + ")";
      return SOLVE_NOT_SPD;
    }
  }
  s.Linv.setIdentity();
  s.L.triangularView<Eigen::Lower>().solveInPlace(s.Linv);
  s.Minv.noalias() = s.Linv.transpose() * s.Linv;
  if (!u1) {
    s.rhs = F;
  } else if (!s.actuated) {
    s.rhs = F + *u1;
  } else {
    s.Du.noalias() = s.D * *u1;
    s.rhs = F + s.Du;
  }
  s.qdd0.noalias() = s.Minv * s.rhs;  // the acceleration u1 alone would give

  // -- D_all = A M⁻¹ W, r_all = b − A q̈0 ----------------------------------------------
  auto Dall = s.Dall.topRows(n_rows);
  switch (s.metric) {
    case Metric::Minv2: Dall = A; break;
    case Metric::Minv1: Dall.noalias() = A * s.Linv.transpose(); break;
    case Metric::Identity: Dall.noalias() = A * s.Minv; break;
    case Metric::Constant:
      s.AMinv.topRows(n_rows).noalias() = A * s.Minv;
      Dall.noalias() = s.AMinv.topRows(n_rows) * s.DW;
      break;
  }
  auto rall = s.rall.head(n_rows);
  s.trow.head(n_rows).noalias() = A * s.qdd0;
  rall = b - s.trow.head(n_rows);

  auto lo_of = [&](int k) { return k == 0 ? 0 : level_end[k - 1]; };
  auto delta = s.delta.head(m);
  bool has_delta = false, has_Z = false;
  int free = m, first = 0;

  // -- fast path: the leading levels that fit in R^m with one QR (_leading_block) ------
  if (s.fast) {
    int n = 0, lead = 0;
    for (int k = 0; k < n_levels; ++k) {
      if (level_end[k] > m) break;
      n = level_end[k];
      ++lead;
    }
    bool ok = n > 0;
    if (ok) {
      s.qr.compute(Dall.topRows(n).transpose());
      const auto R = s.qr.matrixQR().topLeftCorner(n, n);
      for (int i = 0; i < n && ok; ++i) ok = R(i, i) != 0.0;  // exactly singular: the SVD path reports the rank drop
    }
    if (ok) {
      auto Rinv = s.Rinv.topLeftCorner(n, n);
      Rinv.setIdentity();
      s.qr.matrixQR().topLeftCorner(n, n).triangularView<Eigen::Upper>().solveInPlace(Rinv);
      // σ_min(R_kk) ≥ 1/‖R⁻¹‖_F against damping_eps ‖D_lead‖_F, then level by level
      const double eps2 = s.damping_eps * s.damping_eps;
      if (Rinv.squaredNorm() * eps2 * Dall.topRows(n).squaredNorm() >= 1.0) {
        for (int k = 0; k < lead && ok; ++k) {
          const int lo = lo_of(k), h = level_end[k] - lo;
          if (h == 0) continue;
          if (Rinv.block(lo, lo, h, h).squaredNorm() * eps2 * Dall.middleRows(lo, h).squaredNorm() >= 1.0) ok = false;
        }
      }
      if (ok) {
        const bool more = lead < n_levels && level_end.back() > n;
        s.qr.householderQ().evalTo(s.Qfull, s.qr_work);  // Q (m, m): its first n columns are dorgqr's Q
        auto c = s.coef.head(n);
        c.noalias() = Rinv.transpose() * rall.head(n);
        delta.noalias() = s.Qfull.leftCols(n) * c;  // Q R⁻ᵀ r
        has_delta = true;
        for (int k = 0; k < lead; ++k) out.rank[k] = level_end[k] - lo_of(k);
        if (more && n < m) {
          s.Zc().leftCols(m - n) = s.Qfull.rightCols(m - n);
          has_Z = true;
        }
        free = m - n;
        first = lead;
      }
    }
  }

  // -- the SVD recursion over the remaining levels -------------------------------------
  for (int k = first; k < n_levels; ++k) {
    const int lo = lo_of(k), h = level_end[k] - lo;
    if (h == 0 || free == 0) continue;
    const auto Dk = Dall.middleRows(lo, h);
    auto r = s.rk.head(h);
    if (has_delta) {
      s.trow.head(h).noalias() = Dk * delta;
      r = rall.segment(lo, h) - s.trow.head(h);
    } else {
      r = rall.segment(lo, h);
    }
    LevelSVD& lv = level_svd(s.eq, k);
    lv.Dp.resize(h, free);
    if (has_Z)
      lv.Dp.noalias() = Dk * s.Zc().leftCols(free);
    else
      lv.Dp = Dk;
    const bool last = k + 1 == n_levels;  // the last level needs no null-space basis
    // JacobiSVD converges for every finite matrix; a non-finite one is refused before it,
    // because Eigen 3.4 keeps info() == InvalidInput for all later calls of the same shape
    if (!lv.Dp.allFinite()) {
      if (name_bad_input(message_, M, F, A, b, level_end, u1)) return SOLVE_BAD_INPUT;
      message_ = "levels[" + std::to_string(k) + "]: SVD did not converge (info: non-finite level)";
      return SOLVE_SVD_FAILED;
    }
    lv.svd.compute(lv.Dp, Eigen::ComputeThinU | (last ? Eigen::ComputeThinV : Eigen::ComputeFullV));
    const double scale = std::sqrt(Dk.squaredNorm());  // ‖D_k‖_F of the unprojected level
    const double thr = s.rank_tol * scale;
    const auto& sv = lv.svd.singularValues();
    int rank = 0;
    for (Index i = 0; i < sv.size(); ++i) rank += sv[i] > thr;
    out.rank[k] = rank;
    if (rank == 0) continue;
    const double eps = s.damping_eps * scale;
    const double smin = sv[rank - 1];
    auto c = s.coef.head(rank);
    c.noalias() = lv.svd.matrixU().leftCols(rank).transpose() * r;
    if (smin < eps) {
      const double q = smin / eps;
      const double lam2 = eps * eps * (1.0 - q * q);
      out.damping[k] = std::sqrt(lam2);
      for (int i = 0; i < rank; ++i) c[i] *= sv[i] / (sv[i] * sv[i] + lam2);
    } else {
      for (int i = 0; i < rank; ++i) c[i] *= 1.0 / sv[i];
    }
    auto stepz = s.stepz.head(free);
    stepz.noalias() = lv.svd.matrixV().leftCols(rank) * c;  // (D_k Z)⁺ r in free coordinates
    if (has_Z)
      s.step.noalias() = s.Zc().leftCols(free) * stepz;
    else
      s.step = stepz;
    if (has_delta)
      delta += s.step;
    else
      delta = s.step;
    has_delta = true;
    if (!last) {
      s.next_Z(has_Z, free, lv.svd.matrixV().rightCols(free - rank));
      has_Z = true;
      free -= rank;
    }
  }

  // -- back from z coordinates: u = u1 + W δ, q̈ = q̈0 + M⁻¹ D W δ --------------------
  VectorXd& u = out.u;
  VectorXd& qdd = out.qdd;
  if (!has_delta) {
    if (u1)
      u = *u1;
    else
      u.setZero();
    qdd = s.qdd0;
  } else {
    switch (s.metric) {
      case Metric::Minv2:
        s.Wd.noalias() = M * delta;
        qdd = s.qdd0 + delta;  // M⁻¹ M δ
        break;
      case Metric::Minv1:
        s.Wd.noalias() = s.L * delta;
        s.tnv.noalias() = s.Linv.transpose() * delta;  // M⁻¹ L δ = L⁻ᵀ δ
        qdd = s.qdd0 + s.tnv;
        break;
      case Metric::Identity:
        s.Wd = delta;
        s.tnv.noalias() = s.Minv * s.Wd;
        qdd = s.qdd0 + s.tnv;
        break;
      case Metric::Constant:
        s.Wd.noalias() = s.W * delta;
        if (s.actuated) {
          s.Du.noalias() = s.D * s.Wd;
          s.tnv.noalias() = s.Minv * s.Du;
        } else {
          s.tnv.noalias() = s.Minv * s.Wd;
        }
        qdd = s.qdd0 + s.tnv;
        break;
    }
    if (u1)
      u = *u1 + s.Wd;
    else
      u = s.Wd;
  }
  auto res = s.res.head(n_rows);
  res.noalias() = A * qdd;
  res -= b;
  // one finiteness check of what leaves; only if it fails are the inputs searched
  if (!std::isfinite(qdd.squaredNorm() + res.squaredNorm() + u.squaredNorm())) {
    if (name_bad_input(message_, M, F, A, b, level_end, u1)) return SOLVE_BAD_INPUT;
    message_ = "solver produced a non-finite command from finite inputs (ill-conditioned M?)";
    return SOLVE_NONFINITE;
  }
  if (bounds && !((u.array() >= bounds->u_lo.array()).all() && (u.array() <= bounds->u_hi.array()).all() &&
                  (qdd.array() >= bounds->qdd_lo.array()).all() && (qdd.array() <= bounds->qdd_hi.array()).all())) {
    // -- _solve_bounded: the strict-priority solve under the bounds (a hierarchical QP) --
    s.res_free.head(n_rows) = res;  // GaussSolution.free_residual: the rows' residual without the bounds
    out.limited = true;
    out.damping.assign(n_levels, 0.0);
    out.rank.assign(n_levels, 0);
    // _solve_bounded's `yields`: a level's rows from yield_start[k] on are a level of their own
    // right after the level's other rows (the QPs' ranges, `fine_end`, and the level each belongs to)
    s.fine_end.clear();
    s.fine_owner.clear();
    for (int k = 0; k < n_levels; ++k) {
      const int lo = lo_of(k), hi = level_end[k];
      const int cut = (yield_start && (*yield_start)[k] > lo && (*yield_start)[k] < hi) ? (*yield_start)[k] : hi;
      s.fine_end.push_back(cut);
      s.fine_owner.push_back(k);
      if (cut < hi) {
        s.fine_end.push_back(hi);
        s.fine_owner.push_back(k);
      }
    }
    const int n_fine = static_cast<int>(s.fine_end.size());
    auto fine_lo = [&](int k) { return k == 0 ? 0 : s.fine_end[k - 1]; };
    // _maps: u = u1 + W δ, q̈ = q̈0 + P δ
    switch (s.metric) {
      case Metric::Minv2:
        s.Wm = M;
        s.Pm.setIdentity();
        break;
      case Metric::Minv1:
        s.Wm = s.L;
        s.Pm = s.Linv.transpose();
        break;
      case Metric::Identity:
        s.Wm.setIdentity();
        s.Pm = s.Minv;
        break;
      case Metric::Constant:
        s.Wm = s.W;
        s.Pm.noalias() = s.Minv * s.DW;
        break;
    }
    if (u1)
      s.u1v = *u1;
    else
      s.u1v.setZero();
    // _bound_rows: C δ ≤ d, infinite (and NaN) bounds dropped; torque rows first
    s.rows.clear();
    int nb = 0;
    auto add_rows = [&](int kind, const MatrixXd& G, const VectorXd& base, const VectorXd& lo, const VectorXd& hi) {
      for (Index i = 0; i < hi.size(); ++i)
        if (std::isfinite(hi[i])) {
          s.C.row(nb) = G.row(i);
          s.d[nb++] = hi[i] - base[i];
          s.rows.push_back({kind, static_cast<int>(i), +1});
        }
      for (Index i = 0; i < lo.size(); ++i)
        if (std::isfinite(lo[i])) {
          s.C.row(nb) = -G.row(i);
          s.d[nb++] = base[i] - lo[i];
          s.rows.push_back({kind, static_cast<int>(i), -1});
        }
    };
    add_rows(0, s.Wm, s.u1v, bounds->u_lo, bounds->u_hi);
    const int n_torque = nb;
    add_rows(1, s.Pm, s.qdd0, bounds->qdd_lo, bounds->qdd_hi);
    const auto C = s.C.topRows(nb);
    auto d = s.d.head(nb);
    auto dz = s.dz.head(nb);
    for (int i = 0; i < nb; ++i) s.c_norms2[i] = C.row(i).squaredNorm();
    for (int attempt = 0; attempt < 2; ++attempt) {
      std::fill(out.rank.begin(), out.rank.end(), 0);  // the second attempt counts again
      delta.setZero();
      has_Z = false;
      free = m;
      bool feasible = true, solved = false;
      for (int k = 0; k <= n_fine; ++k) {
        if (free == 0) break;
        const int p = free;
        auto T = s.T.topLeftCorner(p, p);
        bool unit = false;  // the last level: T = I
        auto w0 = s.y0.head(p);
        const LevelSVD* lv = nullptr;
        int rank = 0;
        if (k < n_fine) {
          const int lo = fine_lo(k), h = s.fine_end[k] - lo, owner = s.fine_owner[k];
          if (h == 0) continue;
          const auto Dk = Dall.middleRows(lo, h);
          auto r = s.rk.head(h);
          s.trow.head(h).noalias() = Dk * delta;
          r = rall.segment(lo, h) - s.trow.head(h);
          LevelSVD& l = level_svd(s.bd, k);
          l.Dp.resize(h, p);
          if (has_Z)
            l.Dp.noalias() = Dk * s.Zc().leftCols(p);
          else
            l.Dp = Dk;
          if (!l.Dp.allFinite()) {  // (see the equality path)
            message_ = "levels[" + std::to_string(k) + "]: SVD did not converge (info: non-finite level)";
            return SOLVE_SVD_FAILED;
          }
          l.svd.compute(l.Dp, Eigen::ComputeThinU | Eigen::ComputeFullV);
          const double scale = std::sqrt(Dk.squaredNorm());
          const double thr = s.rank_tol * scale;
          const auto& sv = l.svd.singularValues();
          for (Index i = 0; i < sv.size(); ++i) rank += sv[i] > thr;
          out.rank[owner] += rank;
          if (rank == 0) continue;
          const double eps = s.damping_eps * scale;
          const double smin = sv[rank - 1];
          double lam2 = 0.0;
          if (smin < eps) {
            const double q = smin / eps;
            lam2 = eps * eps * (1.0 - q * q);
            out.damping[owner] = std::max(out.damping[owner], std::sqrt(lam2));
          }
          const auto& V = l.svd.matrixV();
          // the QP in unit-metric coordinates w = T⁻¹ y, H⁻¹ = T Tᵀ = V diag(h) Vᵀ
          auto rh = s.root_h.head(p);
          rh.setConstant(1.0 / (std::sqrt(NULL_WEIGHT) * scale));
          for (int i = 0; i < rank; ++i) rh[i] = 1.0 / std::sqrt(sv[i] * sv[i] + lam2);
          T = V * rh.asDiagonal();
          auto c = s.coef.head(rank);
          c.noalias() = l.svd.matrixU().leftCols(rank).transpose() * r;
          w0.setZero();
          for (int i = 0; i < rank; ++i) w0[i] = sv[i] / std::sqrt(sv[i] * sv[i] + lam2) * c[i];
          lv = &l;
        } else {  // the last level: the Gauss metric itself, min ‖δ‖ in what is left
          unit = true;
          if (has_Z) {  // −Zᵀ δ in two steps: a negated product is evaluated into a heap temporary
            w0.noalias() = s.Zc().leftCols(p).transpose() * delta;
            w0 = -w0;
          } else {
            w0 = -delta;
          }
        }
        s.trow.head(nb).noalias() = C * delta;
        dz = d - s.trow.head(nb);
        auto Cz = s.Cz.topLeftCorner(nb, p);
        if (has_Z)
          Cz.noalias() = C * s.Zc().leftCols(p);
        else
          Cz = C;
        int nf = nb;  // the rows this level's QP sees
        if (solved) {  // the level above met the bounds up to the QP's tolerance: from here on they hold exactly
          for (int i = 0; i < nb; ++i) dz[i] = np_max(dz[i], 0.0);
          // a row this level cannot move (numerically zero in its free space) holds whatever
          // it does: left out, its rounding noise cannot pass for a violation
          nf = 0;
          for (int i = 0; i < nb; ++i)
            if (Cz.row(i).squaredNorm() > (ZERO_ROW * ZERO_ROW) * s.c_norms2[i]) {
              if (nf != i) Cz.row(nf) = Cz.row(i);
              s.dzf[nf++] = dz[i];
            }
        } else {
          s.dzf.head(nb) = dz;
        }
        auto w = s.y.head(p);
        auto CzT = s.CzT.topLeftCorner(nf, p);
        if (unit)
          CzT = Cz.topRows(nf);
        else
          CzT.noalias() = Cz.topRows(nf) * T;
        const int status = s.qp.solve(CzT, w0, s.dzf.head(nf), w);
        auto y = s.stepz.head(p);
        if (unit)
          y = w;
        else
          y.noalias() = T * w;
        solved = true;
        if (status == QP_INFEASIBLE) {
          feasible = false;
          break;
        }
        if (status != QP_OPTIMAL) {
          message_ = "bounded solve: the active-set QP of level " + std::to_string(k) + " did not converge";
          return SOLVE_QP_FAILED;
        }
        if (has_Z) {
          s.tm.noalias() = s.Zc().leftCols(p) * y;
          delta += s.tm;
        } else {
          delta += y;
        }
        if (lv) {
          s.next_Z(has_Z, p, lv->svd.matrixV().rightCols(p - rank));
          has_Z = true;
          free = p - rank;
        }
      }
      if (feasible) break;
      if (attempt == 1) {
        message_ = "bounded solve: the relaxed bounds are still infeasible";
        return SOLVE_INFEASIBLE;
      }
      // _relax: min ‖s‖² s.t. C_τ δ ≤ d_τ, C_a δ − s ≤ d_a (the acceleration rows are last)
      const int na = nb - n_torque, px = m + na;
      auto Cx = s.Cx.topLeftCorner(nb, px);
      Cx.leftCols(m) = C;
      Cx.rightCols(na).setZero();
      for (int j = 0; j < na; ++j) Cx(n_torque + j, m + j) = -1.0;
      // H⁻¹ = diag(root_h²): scale the columns, solve in w, x = root_h ∘ w
      auto rh = s.root_h.head(px);
      rh.head(m).setConstant(1.0 / std::sqrt(RELAX_WEIGHT));
      rh.tail(na).setOnes();
      Cx = Cx * rh.asDiagonal();
      auto x0 = s.y0.head(px);
      x0.setZero();
      auto x = s.y.head(px);
      if (s.qp.solve(Cx, x0, d, x) != QP_OPTIMAL) {
        message_ = "bounded solve: the torque bounds alone are infeasible";
        return SOLVE_QP_FAILED;
      }
      x = x.cwiseProduct(rh);
      for (int j = 0; j < na; ++j) {
        const int i = n_torque + j;
        d[i] += np_max(x[m + j], 0.0) * (1.0 + 1e-6) + 1e-9 * (1.0 + std::abs(d[i]));
      }
      out.relaxed = true;
    }
    // the torque bounds hold up to the QP's tolerance: clip that away, keep q̈ consistent
    s.tm.noalias() = s.Wm * delta;
    u = s.u1v + s.tm;
    for (int i = 0; i < m; ++i) u[i] = np_min(np_max(u[i], bounds->u_lo[i]), bounds->u_hi[i]);
    if (s.actuated) {
      s.Du.noalias() = s.D * u;
      s.rhs = s.Du + F;
    } else {
      s.rhs = u + F;
    }
    qdd.noalias() = s.Minv * s.rhs;
    res.noalias() = A * qdd;
    res -= b;
    if (!std::isfinite(qdd.squaredNorm() + res.squaredNorm() + u.squaredNorm())) {
      message_ = "bounded solve produced a non-finite command";
      return SOLVE_NONFINITE;
    }
    auto slack = s.slack.head(nb);
    slack.noalias() = C * delta;
    slack -= d;
    for (int i = 0; i < nb; ++i)
      if (std::abs(slack[i]) <= 1e-7 * (1.0 + std::abs(d[i]))) out.active.push_back(s.rows[i]);
  }
  for (int k = 0; k < n_levels; ++k) {
    const int lo = lo_of(k);
    out.residual[k] = std::sqrt(res.segment(lo, level_end[k] - lo).squaredNorm());
  }
  return SOLVE_OK;
}

}  // namespace motorik
