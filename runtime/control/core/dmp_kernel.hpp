// One DMP stepping in the compiled tick. Reference: motorik.primitives' TransformationSystem.step
// (primitives/transformation.py) with the phase of DiscreteDMP / RhythmicDMP; the parameters
// come from the DMP itself (`step_parameters`), so the two step the same system:
//
//   p  += dt / (phase_tau (1 + coupling))
//   discrete: v = [min(p,1), 1, min(p,1)²], gate = exp(−alpha_s p)    rhythmic: v = [cos 2πp, sin 2πp, 1], gate = 1
//   e   = exp(vᵀ E)  (n_basis)       q = eᵀ W  (n + 1: the forcing sums, then Σ ψ)
//   X   = [y; ẏ; u_k; anchor; q_1..n] (5, n),  Mp[:, 4] = m_u1 · gate / q_{n+1}
//   R   = Mp X (4, n) = [y; ẏ; u_{k+1}; ÿ] at the new time;   X[0..2] = R[0..2]
#pragma once

#include <Eigen/Dense>
#include <cmath>

namespace motorik {

struct DmpKernel {
  using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  bool rhythmic = false;
  int n = 0, nb = 0;
  double phase_tau = 1.0, alpha_s = 0.0, n_cycles = 0.0;  // n_cycles <= 0: never done (rhythmic)
  RowMatrixXd E;        // (3, nb)
  RowMatrixXd W;        // (nb, n + 1)
  Eigen::Matrix<double, 4, 5, Eigen::RowMajor> Mp;
  Eigen::Vector4d m_u1;
  RowMatrixXd X;        // (5, n)
  RowMatrixXd R;        // (4, n)
  Eigen::RowVectorXd e, q;
  double p = 0.0;
  bool dirty = true;    // u_k must be recomputed from the parameters at the current phase

  static constexpr double PHASE_EPS = 1e-9;

  void resize(int n_dims, int n_basis) {
    n = n_dims;
    nb = n_basis;
    E.setZero(3, nb);
    W.setZero(nb, n + 1);
    X.setZero(5, n);
    R.setZero(4, n);
    e.setZero(nb);
    q.setZero(n + 1);
  }

  double fill_v(double ph, Eigen::Vector3d& v) const {
    if (rhythmic) {
      const double a = 2.0 * M_PI * ph;
      v << std::cos(a), std::sin(a), 1.0;
      return 1.0;
    }
    const double pc = ph < 1.0 ? ph : 1.0;
    v << pc, 1.0, pc * pc;
    return std::exp(-alpha_s * ph);
  }

  // attractor point u(p) into X row 2 (the arithmetic of step)
  void attractor() {
    Eigen::Vector3d v;
    const double gate = fill_v(p, v);
    e.noalias() = v.transpose() * E;
    e = e.array().exp().matrix();
    q.noalias() = e * W;
    X.row(2) = q.head(n) * (gate / q(n)) + X.row(3);
  }

  // one step; y, yd, ydd point at rows of R afterwards
  void step(double dt, double coupling) {
    if (dirty) {
      attractor();
      dirty = false;
    }
    p += dt / (phase_tau * (1.0 + coupling));
    Eigen::Vector3d v;
    const double gate = fill_v(p, v);
    e.noalias() = v.transpose() * E;
    e = e.array().exp().matrix();
    q.noalias() = e * W;
    X.row(4) = q.head(n);
    Mp.col(4) = m_u1 * (gate / q(n));
    R.noalias() = Mp * X;
    X.topRows(3) = R.topRows(3);
  }

  double phase() const {
    if (rhythmic) {
      const double f = p - std::floor(p + PHASE_EPS);
      return f > 0.0 ? f : 0.0;
    }
    return p >= 1.0 - PHASE_EPS ? 1.0 : p;
  }

  bool done() const {
    if (rhythmic) return n_cycles > 0.0 && p >= n_cycles - PHASE_EPS;
    return p >= 1.0 - PHASE_EPS;
  }
};

}  // namespace motorik
