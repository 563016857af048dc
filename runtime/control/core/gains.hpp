// A gain K: a scalar, a diagonal (k) or a full (k, k) matrix. Reference: constraints/_gains.py.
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

  // K e
  template <typename V>
  Eigen::VectorXd apply(const V& e) const {
    switch (kind) {
      case SCALAR: return s * e;
      case DIAGONAL: return d.cwiseProduct(e);
      default: return m * e;
    }
  }
};

}  // namespace motorik
