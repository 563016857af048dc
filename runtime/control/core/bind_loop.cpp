// The loop's per-tick checks, compiled: the measured state's finite check with the limit watch,
// and the torque clamp with the command's finite check (one call each instead of ~10 numpy calls).
//
// Reference: runtime/loop/safety.py (`finite`, `LimitWatch.check` on Python floats) and
// robots/simulation.py (`Simulation.step`'s clamp); tests/test_limit_watch.py and
// tests/test_loop_checks.py hold them equal.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "bindings.hpp"

namespace py = pybind11;

namespace motorik {

namespace {

using In = py::array_t<double, py::array::c_style>;

// NaN and inf propagate into the sum of squares (safety.finite's rule: an entry above ~1e154
// also reads as non-finite, which no robot state or torque is)
bool finite_sq(const double* x, py::ssize_t n) {
  double s = 0.0;
  for (py::ssize_t i = 0; i < n; ++i) s += x[i] * x[i];
  return std::isfinite(s);
}

void need(const py::array& a, py::ssize_t n, const char* what) {
  if (a.ndim() != 1 || a.shape(0) != n) throw std::invalid_argument(std::string(what) + ": expected shape (nv,)");
}

// -1: q or qd not finite; 0: inside what is allowed; 1 + i: joint i too fast (the first one);
// 1 + nv + i: joint i too far outside its box (the first one, when none is too fast). The
// allowed distances are ratcheted down and the over-limit tick counts advanced as LimitWatch.check does.
using Allowed = py::array_t<double, py::array::c_style>;
using Over = py::array_t<std::int64_t, py::array::c_style>;

// the shapes of the limits and the watch's state arrays: (nv,) each
void need_watch(py::ssize_t n, const In& lo, const In& hi, const In& lim, const In& vmax, const Allowed& allowed,
                const Over& over) {
  need(lo, n, "lo");
  need(hi, n, "hi");
  need(lim, n, "lim");
  need(vmax, n, "vmax");
  need(allowed, n, "allowed");
  need(over, n, "over");
}

// watch_state on arrays whose shapes were checked (q and qd of size n)
int watch_checked(const In& q, const In& qd, const In& lo, const In& hi, const In& lim, const In& vmax,
                  Allowed& allowed, Over& over, double margin, std::int64_t grace) {
  const py::ssize_t n = q.size();
  const double *x = q.data(), *v = qd.data(), *l = lo.data(), *h = hi.data(), *vl = lim.data(), *vm = vmax.data();
  if (!finite_sq(x, n) || !finite_sq(v, n)) return -1;
  double* a = allowed.mutable_data();
  std::int64_t* o = over.mutable_data();
  py::ssize_t fast_i = -1, far_i = -1;
  for (py::ssize_t i = 0; i < n; ++i) {
    const double s = std::fabs(v[i]);
    if (s > vl[i]) {
      o[i] += 1;
      if (fast_i < 0 && (s > vm[i] || o[i] >= grace)) fast_i = i;
    } else {
      o[i] = 0;
    }
    const double d = x[i] > h[i] ? x[i] - h[i] : (x[i] < l[i] ? l[i] - x[i] : 0.0);
    if (far_i < 0 && d > a[i]) far_i = i;
    if (d + margin < a[i]) a[i] = d + margin;
  }
  if (fast_i >= 0) return static_cast<int>(1 + fast_i);
  if (far_i >= 0) return static_cast<int>(1 + n + far_i);
  return 0;
}

int watch_state(const In& q, const In& qd, const In& lo, const In& hi, const In& lim, const In& vmax, Allowed allowed,
                Over over, double margin, std::int64_t grace) {
  const py::ssize_t n = q.size();
  need(q, n, "q");
  need(qd, n, "qd");
  need_watch(n, lo, hi, lim, vmax, allowed, over);
  return watch_checked(q, qd, lo, hi, lim, vmax, allowed, over, margin, grace);
}

// watch_state with the limits and the watch's state arrays bound once (LimitWatch holds one): the
// tick's call converts two arguments, not ten. The arrays are kept alive here and updated in place.
class StateWatch {
 public:
  StateWatch(In lo, In hi, In lim, In vmax, Allowed allowed, Over over, double margin, std::int64_t grace)
      : lo_(lo), hi_(hi), lim_(lim), vmax_(vmax), allowed_(allowed), over_(over), margin_(margin), grace_(grace) {
    need_watch(lo_.size(), lo_, hi_, lim_, vmax_, allowed_, over_);
    if (!allowed_.writeable() || !over_.writeable()) throw std::invalid_argument("allowed, over: must be writeable");
  }
  int state(const In& q, const In& qd) {  // the bound arrays were checked once, here only the state
    const py::ssize_t n = lo_.size();
    need(q, n, "q");
    need(qd, n, "qd");
    return watch_checked(q, qd, lo_, hi_, lim_, vmax_, allowed_, over_, margin_, grace_);
  }

 private:
  In lo_, hi_, lim_, vmax_;
  Allowed allowed_;
  Over over_;
  double margin_;
  std::int64_t grace_;
};

// out = clip(u, -tau, tau), mask = out != u; returns how many joints were clamped, or -1 (out
// and mask untouched) when u is not finite
int clamp_command(const In& u, const In& tau, py::array_t<double, py::array::c_style> out,
                  py::array_t<bool, py::array::c_style> mask) {
  const py::ssize_t n = u.size();
  need(u, n, "u");
  need(tau, n, "tau");
  need(out, n, "out");
  need(mask, n, "mask");
  const double *x = u.data(), *t = tau.data();
  if (!finite_sq(x, n)) return -1;
  double* y = out.mutable_data();
  bool* m = mask.mutable_data();
  int clamped = 0;
  for (py::ssize_t i = 0; i < n; ++i) {
    const double c = x[i] < -t[i] ? -t[i] : (x[i] > t[i] ? t[i] : x[i]);  // np.minimum(np.maximum(u, -tau), tau)
    y[i] = c;
    m[i] = c != x[i];
    clamped += m[i];
  }
  return clamped;
}

}  // namespace

void bind_loop(py::module_& m) {
  m.def("watch_state", &watch_state, py::arg("q"), py::arg("qd"), py::arg("lo"), py::arg("hi"), py::arg("lim"),
        py::arg("vmax"), py::arg("allowed").noconvert(), py::arg("over").noconvert(), py::arg("margin"),
        py::arg("grace"),
        "The finite check and LimitWatch.check of a measured state in one call: -1 (not finite), 0 (inside), "
        "1 + i (joint i too fast), 1 + nv + i (joint i too far out); updates allowed and over in place");
  py::class_<StateWatch>(m, "StateWatch")
      .def(py::init<In, In, In, In, Allowed, Over, double, std::int64_t>(),
           py::arg("lo"), py::arg("hi"), py::arg("lim"), py::arg("vmax"), py::arg("allowed").noconvert(),
           py::arg("over").noconvert(), py::arg("margin"), py::arg("grace"))
      .def("state", &StateWatch::state, py::arg("q"), py::arg("qd"), "watch_state(q, qd, ...) with the bound arrays");
  m.def("clamp_command", &clamp_command, py::arg("u"), py::arg("tau"), py::arg("out").noconvert(),
        py::arg("mask").noconvert(),
        "out = clip(u, -tau, tau) and mask = out != u in one call: the number clamped, or -1 when u is not finite");
}

}  // namespace motorik
