// A gain K: a scalar, a diagonal (k) or a full (k, k) matrix. Reference: constraints/_gains.py.
//
// The tick uses `apply_to` / `add_to`, which write K e into a caller's buffer and never
// allocate (a full K is a no-alias product); `apply` returns a fresh vector (setup only).
#pragma once

#include <Eigen/Dense>

namespace motorik {

struct Gain {
  enum Kind { SCALAR, DIAGONAL, FULL } kind = SCALAR;
  double s = 0.0;
  Eigen::VectorXd d;
  Eigen::MatrixXd m;

  static Gain scalar(double v) { Gain g; g.kind = SCALAR; g.s = v; return g; }
  static Gain diagonal(const Eigen::VectorXd& v) { Gain g; g.kind = DIAGONAL; g.d = v; return g; }
  static Gain full(const Eigen::MatrixXd& v) { Gain g; g.kind = FULL; g.m = v; return g; }

  // out = K e (out must not alias e)
  template <typename V, typename O>
  void apply_to(const V& e, O&& out) const {
    switch (kind) {
      case SCALAR: out = s * e; break;
      case DIAGONAL: out = d.cwiseProduct(e); break;
      default: out.noalias() = m * e;
    }
  }

  // out += K e (out must not alias e)
  template <typename V, typename O>
  void add_to(const V& e, O&& out) const {
    switch (kind) {
      case SCALAR: out += s * e; break;
      case DIAGONAL: out += d.cwiseProduct(e); break;
      default: out.noalias() += m * e;
    }
  }

  // K e as a new vector (allocates: not for the tick)
  template <typename V>
  Eigen::VectorXd apply(const V& e) const {
    Eigen::VectorXd out(e.size());
    apply_to(e, out);
    return out;
  }
};

}  // namespace motorik
