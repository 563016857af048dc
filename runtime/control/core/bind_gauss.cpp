// Python names of the compiled Gauss solver: _core.GaussSolver (the face of
// motorik.runtime.control.gauss.GaussSolver over GaussCore) and _core.solve_qp (the face of
// active_set.solve_qp over ActiveSetQP). Inputs are read in place (NumPy strides mapped,
// no copy unless the dtype is not float64); bad inputs raise the reference's ControlError
// with the reference's message.
#include <pybind11/gil_safe_call_once.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <string>
#include <vector>

#include "active_set.hpp"
#include "bindings.hpp"
#include "gauss.hpp"

namespace py = pybind11;

namespace motorik {
namespace {

using Eigen::Dynamic;
using Eigen::Index;
using FloatArray = py::array_t<double, py::array::forcecast>;
using MatrixMap = Eigen::Map<const MatrixXd, 0, Eigen::Stride<Dynamic, Dynamic>>;
using VectorMap = Eigen::Map<const VectorXd, 0, Eigen::InnerStride<>>;

const py::object& control_error() {
  PYBIND11_CONSTINIT static py::gil_safe_call_once_and_store<py::object> storage;
  return storage
      .call_once_and_store_result(
          [] { return py::object(py::module_::import("motorik.runtime.control.errors").attr("ControlError")); })
      .get_stored();
}

[[noreturn]] void raise_control_error(const std::string& message) {
  PyErr_SetString(control_error().ptr(), message.c_str());
  throw py::error_already_set();
}

// np.shape(x) as Python prints it: (7, 7), (7,), ()
std::string shape_str(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

// float64 view of x (a conversion only for another dtype or a non-array); strides that Eigen
// cannot map (negative, zero, not a multiple of 8) get a C-contiguous copy
FloatArray as_array(py::handle x) {
  // a float64 ndarray (the common case) is borrowed after a type check; anything else is
  // converted by NumPy (PyArray_FromAny), as np.asarray(x, dtype=float) would
  FloatArray a = FloatArray::check_(x) ? py::reinterpret_borrow<FloatArray>(x) : FloatArray::ensure(x);
  if (!a) {
    PyErr_Clear();
    raise_control_error("expected an array of numbers, got " + std::string(py::str(py::type::handle_of(x).attr("__name__"))));
  }
  for (py::ssize_t i = 0; i < a.ndim(); ++i) {
    const py::ssize_t st = a.strides(i);
    if (a.shape(i) > 1 && (st <= 0 || st % static_cast<py::ssize_t>(sizeof(double)) != 0))
      return py::array_t<double, py::array::forcecast | py::array::c_style>::ensure(a);
  }
  return a;
}

MatrixMap map_matrix(const FloatArray& a) {
  const Index r = a.shape(0), c = a.shape(1);
  const Index rs = r > 1 ? a.strides(0) / 8 : c, cs = c > 1 ? a.strides(1) / 8 : 1;
  return MatrixMap(a.data(), r, c, Eigen::Stride<Dynamic, Dynamic>(cs, rs));  // (outer = column step, inner = row step)
}

VectorMap map_vector(const FloatArray& a) {
  const Index n = a.shape(0);
  return VectorMap(a.data(), n, Eigen::InnerStride<>(n > 1 ? a.strides(0) / 8 : 1));
}

bool all_finite(const FloatArray& a) {
  // element by element through the strides (only on the error path)
  const py::ssize_t n = a.size();
  if (n == 0) return true;
  auto flat = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
  const double* p = flat.data();
  for (py::ssize_t i = 0; i < n; ++i)
    if (!std::isfinite(p[i])) return false;
  return true;
}

// The result: the attributes of gauss.GaussSolution
struct Solution {
  py::array_t<double> u, qdd;
  std::vector<double> damping, residual;
  std::vector<int> rank;
  std::vector<ActiveBound> active;
  bool limited = false, relaxed = false;
};

template <typename T>
py::tuple to_tuple(const std::vector<T>& v) {
  py::tuple t(v.size());
  for (size_t i = 0; i < v.size(); ++i) t[i] = py::cast(v[i]);
  return t;
}

py::tuple active_tuple(const std::vector<ActiveBound>& active) {
  static const char* kinds[2] = {"torque", "acceleration"};
  py::tuple t(active.size());
  for (size_t i = 0; i < active.size(); ++i) {
    const ActiveBound& a = active[i];
    t[i] = py::make_tuple(kinds[a.kind], a.joint, a.side > 0 ? "upper" : "lower");
  }
  return t;
}

Metric metric_of(const std::string& kind) {
  if (kind == "M^-2") return Metric::Minv2;
  if (kind == "M^-1") return Metric::Minv1;
  if (kind == "I") return Metric::Identity;  // GaussCore takes W = I itself with an actuation map
  return Metric::Constant;  // "torque", "array"
}

MatrixXd to_matrix(const FloatArray& a) { return map_matrix(a); }

class Solver {
 public:
  // from (nv, kind, W, actuation, ...): the same checks and messages as gauss.GaussSolver
  Solver(int nv, const std::string& kind, py::object W, py::object actuation, double rank_tol, double damping_eps,
         bool fast, int max_rows)
      : kind_(kind), rank_tol_(rank_tol), damping_eps_(damping_eps), fast_(fast) {
    if (nv <= 0) raise_control_error("GaussSolver: nv must be a positive integer, got " + std::to_string(nv));
    MatrixXd D, Wm;
    int m = nv;
    if (!actuation.is_none()) {
      FloatArray a = as_array(py::getattr(actuation, "D", actuation));  // an ActuationMap or its array
      if (a.ndim() != 2 || a.shape(0) != nv)
        raise_control_error("actuation: the map D must have shape (" + std::to_string(nv) + ", m), got " + shape_str(a));
      if (!all_finite(a)) raise_control_error("actuation: the map D contains NaN or inf");
      const int rank = py::module_::import("numpy.linalg").attr("matrix_rank")(a).cast<int>();
      if (rank < nv)
        raise_control_error("actuation: the map D " + shape_str(a) + " must have full row rank " + std::to_string(nv) +
                            " (every joint actuated)");
      D = to_matrix(a);
      m = static_cast<int>(D.cols());
      actuation_ = a;
    }
    if (kind != "M^-2" && kind != "M^-1" && kind != "I" && kind != "torque" && kind != "array")
      raise_control_error("metric '" + kind + "' unknown; expected one of M^-2, M^-1, I, torque, array");
    if (D.size() && (kind == "M^-2" || kind == "M^-1"))
      raise_control_error("metric '" + kind + "' is a joint-space metric; with an actuation map D (" + std::to_string(nv) +
                          "x" + std::to_string(m) + ") use 'I', 'torque' or an SPD (" + std::to_string(m) + ", " +
                          std::to_string(m) + ") array");
    const bool constant = kind == "torque" || kind == "array";
    if (constant) {
      if (W.is_none())
        raise_control_error("W: metric '" + kind + "' needs its factor W (W W^T = N^-1) of shape (" + std::to_string(m) +
                            ", " + std::to_string(m) + ")");
      FloatArray w = as_array(W);
      if (w.ndim() != 2 || w.shape(0) != m || w.shape(1) != m || !all_finite(w))
        raise_control_error("W must be finite with shape (" + std::to_string(m) + ", " + std::to_string(m) + "), got " +
                            shape_str(w));
      Wm = to_matrix(w);
      W_ = w;
    } else if (!W.is_none()) {
      raise_control_error("W is given for metric '" + kind + "', which does not use one (only 'torque' and 'array' do)");
    }
    core_ = std::make_unique<GaussCore>(nv, metric_of(kind), Wm, D, rank_tol, damping_eps, fast, max_rows);
    Astack_.resize(core_->max_rows(), nv);
    bstack_.resize(core_->max_rows());
    bounds_.qdd_lo.resize(nv);
    bounds_.qdd_hi.resize(nv);
    bounds_.u_lo.resize(m);
    bounds_.u_hi.resize(m);
  }

  static std::unique_ptr<Solver> from_python(py::object solver, int max_rows) {
    py::object cls = py::module_::import("motorik.runtime.control.gauss").attr("GaussSolver");
    if (!py::isinstance(solver, cls))
      raise_control_error("GaussSolver: expected a motorik.runtime.control.gauss.GaussSolver, got " +
                          std::string(py::str(py::type::handle_of(solver).attr("__name__"))));
    const std::string kind = solver.attr("kind").cast<std::string>();
    const bool constant = kind == "torque" || kind == "array";
    return std::make_unique<Solver>(solver.attr("nv").cast<int>(), kind, constant ? py::object(solver.attr("_W")) : py::object(py::none()),
                                    solver.attr("actuation"), solver.attr("rank_tol").cast<double>(),
                                    solver.attr("damping_eps").cast<double>(), solver.attr("fast").cast<bool>(), max_rows);
  }

  Solution solve(py::handle M_in, py::handle F_in, py::handle levels, py::handle u1_in, py::handle bounds_in,
                 py::handle yields_in) {
    const int nv = core_->nv(), m = core_->m();
    FloatArray M = as_array(M_in), F = as_array(F_in);
    if (M.ndim() != 2 || M.shape(0) != nv || M.shape(1) != nv || F.ndim() != 1 || F.shape(0) != nv)
      raise_control_error("M must be (" + std::to_string(nv) + ", " + std::to_string(nv) + ") and F (" + std::to_string(nv) +
                          ",), got M " + shape_str(M) + " and F " + shape_str(F));
    FloatArray u1 = F;  // a placeholder; `has_u1` says whether it is used (array_t has no null state)
    const bool has_u1 = !u1_in.is_none();
    if (has_u1) {
      u1 = as_array(u1_in);
      if (u1.ndim() != 1 || u1.shape(0) != m)
        raise_control_error("u1 must have shape (" + std::to_string(m) + ",), got " + shape_str(u1));
    }
    stack(levels, nv);
    const Bounds* bounds = nullptr;
    if (!bounds_in.is_none()) {
      read_bound(bounds_in, names_.qdd_lo, nv, bounds_.qdd_lo);
      read_bound(bounds_in, names_.qdd_hi, nv, bounds_.qdd_hi);
      read_bound(bounds_in, names_.u_lo, m, bounds_.u_lo);
      read_bound(bounds_in, names_.u_hi, m, bounds_.u_hi);
      bounds = &bounds_;
    }
    const MatrixMap Mm = map_matrix(M);
    const VectorMap Fm = map_vector(F);
    const int rows = static_cast<int>(level_end_.empty() ? 0 : level_end_.back());
    // GaussSolver.solve's `yields` (per level, its last rows that give way first) as the core's yield_start
    const std::vector<int>* yield_start = nullptr;
    if (!yields_in.is_none()) {
      const py::sequence y = py::reinterpret_borrow<py::sequence>(yields_in);
      if (y.size() != level_end_.size())
        raise_control_error("yields: expected one count per level (" + std::to_string(level_end_.size()) + "), got " +
                            std::to_string(y.size()));
      yield_start_.resize(y.size());
      for (size_t k = 0; k < y.size(); ++k) yield_start_[k] = level_end_[k] - y[k].cast<int>();
      yield_start = &yield_start_;
    }
    int status;
    if (has_u1) {
      const VectorMap u1m = map_vector(u1);
      const StridedVector u1r(u1m);
      status = core_->solve(Mm, Fm, Astack_.topRows(rows), bstack_.head(rows), level_end_, &u1r, bounds, result_,
                            yield_start);
    } else {
      status = core_->solve(Mm, Fm, Astack_.topRows(rows), bstack_.head(rows), level_end_, nullptr, bounds, result_,
                            yield_start);
    }
    if (status != SOLVE_OK) {
      if (status == SOLVE_BAD_INPUT) name_bad_input(M, F, has_u1 ? &u1 : nullptr);
      raise_control_error(core_->message());
    }
    Solution out;
    out.u = py::array_t<double>(m);
    std::copy(result_.u.data(), result_.u.data() + m, out.u.mutable_data());
    out.qdd = py::array_t<double>(nv);
    std::copy(result_.qdd.data(), result_.qdd.data() + nv, out.qdd.mutable_data());
    out.damping = result_.damping;
    out.residual = result_.residual;
    out.rank = result_.rank;
    out.active = result_.active;
    out.limited = result_.limited;
    out.relaxed = result_.relaxed;
    return out;
  }

  int nv() const { return core_->nv(); }
  int m() const { return core_->m(); }
  int max_rows() const { return core_->max_rows(); }
  const std::string& kind() const { return kind_; }
  double rank_tol() const { return rank_tol_; }
  double damping_eps() const { return damping_eps_; }
  bool fast() const { return fast_; }
  py::object W() const { return W_ ? W_ : py::object(py::none()); }
  py::object actuation() const { return actuation_ ? actuation_ : py::object(py::none()); }

 private:
  struct Item {
    int level, index, lo, hi;
  };

  // the stack of gauss.GaussSolver.solve: every (A, b) of every level, in order
  void stack(py::handle levels, int nv) {
    level_end_.clear();
    items_.clear();
    int row = 0, k = 0;
    for (py::handle level : levels) {
      auto add = [&](py::handle item, int i) {
        py::object A_obj, b_obj;
        if (PyTuple_Check(item.ptr()) && PyTuple_GET_SIZE(item.ptr()) == 2) {
          A_obj = py::reinterpret_borrow<py::object>(PyTuple_GET_ITEM(item.ptr(), 0));
          b_obj = py::reinterpret_borrow<py::object>(PyTuple_GET_ITEM(item.ptr(), 1));
        } else {
          py::sequence pair;
          if (!PySequence_Check(item.ptr()) || PySequence_Size(item.ptr()) != 2) {
            PyErr_Clear();
            raise_control_error("levels[" + std::to_string(k) + "][" + std::to_string(i) +
                                "]: expected a pair (A, b), got " +
                                std::string(py::str(py::type::handle_of(item).attr("__name__"))));
          }
          pair = py::reinterpret_borrow<py::sequence>(item);
          A_obj = pair[0];
          b_obj = pair[1];
        }
        FloatArray A = as_array(A_obj), b = as_array(b_obj);
        if (A.ndim() != 2 || A.shape(1) != nv || b.ndim() != 1 || b.shape(0) != A.shape(0))
          raise_control_error("levels[" + std::to_string(k) + "][" + std::to_string(i) + "]: A must be (k, " +
                              std::to_string(nv) + ") and b (k,), got A " + shape_str(A) + " and b " + shape_str(b));
        const int h = static_cast<int>(A.shape(0));
        if (row + h > Astack_.rows()) {  // more rows than max_rows: grow once
          const Index cap = std::max<Index>(2 * Astack_.rows(), row + h);
          Astack_.conservativeResize(cap, nv);
          bstack_.conservativeResize(cap);
        }
        if (h > 0) {
          Astack_.middleRows(row, h) = map_matrix(A);
          bstack_.segment(row, h) = map_vector(b);
        }
        items_.push_back({k, i, row, row + h});
        row += h;
      };
      const PyObject* lp = level.ptr();
      if (PyTuple_Check(lp) && PyTuple_GET_SIZE(lp) == 2 && py::isinstance<py::array>(PyTuple_GET_ITEM(lp, 0))) {
        add(level, 0);  // a single (A, b) given without its enclosing list
      } else {
        int i = 0;
        for (py::handle item : level) add(item, i++);
      }
      level_end_.push_back(row);
      ++k;
    }
  }

  void read_bound(py::handle bounds, const py::str& name, int n, VectorXd& dst) {
    FloatArray a = as_array(bounds.attr(name));
    if (a.ndim() != 1 || a.shape(0) != n)
      raise_control_error("bounds." + std::string(name) + " must have shape (" + std::to_string(n) + ",), got " +
                          shape_str(a));
    dst = map_vector(a);
  }

  // gauss.GaussSolver._raise_bad_input: the first non-finite input, named as the reference does
  void name_bad_input(const FloatArray& M, const FloatArray& F, const FloatArray* u1) {
    if (!all_finite(M)) raise_control_error("M (mass matrix) contains NaN or inf; is the robot state (q) finite?");
    if (!all_finite(F)) raise_control_error("F (= -(C qd + G)) contains NaN or inf; is the robot state (q, qd) finite?");
    if (u1 && !all_finite(*u1)) raise_control_error("u1 (joint-space law) contains NaN or inf");
    for (const Item& it : items_) {
      const std::string where = "levels[" + std::to_string(it.level) + "][" + std::to_string(it.index) + "]";
      if (!Astack_.middleRows(it.lo, it.hi - it.lo).allFinite()) raise_control_error(where + ".A contains NaN or inf");
      if (!bstack_.segment(it.lo, it.hi - it.lo).allFinite())
        raise_control_error(where + ".b contains NaN or inf (a NaN state or target?)");
    }
  }

  std::string kind_;
  double rank_tol_, damping_eps_;
  bool fast_;
  py::object W_, actuation_;  // None or the arrays given
  std::unique_ptr<GaussCore> core_;
  RowMatrixXd Astack_;
  VectorXd bstack_;
  std::vector<int> level_end_, yield_start_;
  std::vector<Item> items_;
  Bounds bounds_;
  SolveResult result_;
  struct {  // the attribute names of a bounds object, made once
    py::str qdd_lo{"qdd_lo"}, qdd_hi{"qdd_hi"}, u_lo{"u_lo"}, u_hi{"u_hi"};
  } names_;
};

py::tuple solve_qp(const FloatArray& C, const FloatArray& w0, const FloatArray& d, py::object max_iter) {
  if (C.ndim() != 2 || w0.ndim() != 1 || d.ndim() != 1 || w0.shape(0) != C.shape(1) || d.shape(0) != C.shape(0))
    raise_control_error("solve_qp: C must be (n, p), w0 (p,) and d (n,), got C " + shape_str(C) + ", w0 " + shape_str(w0) +
                        " and d " + shape_str(d));
  const int p = static_cast<int>(C.shape(1)), n = static_cast<int>(C.shape(0));
  const MatrixXd Cm = map_matrix(C);
  const VectorXd w0v = map_vector(w0), dv = map_vector(d);
  ActiveSetQP qp(p, n);
  VectorXd w(p);
  const int status = qp.solve(Cm, w0v, dv, w, max_iter.is_none() ? -1 : max_iter.cast<int>());
  py::array_t<double> wa(p);
  std::copy(w.data(), w.data() + p, wa.mutable_data());
  py::list active;
  for (int j : qp.active()) active.append(j);
  return py::make_tuple(wa, active, status);
}

}  // namespace

void bind_gauss(py::module_& m) {
  py::class_<Solution>(m, "GaussSolution",
                       "The result of one compiled solve: the attributes of motorik.runtime.control.gauss.GaussSolution.")
      .def_readonly("u", &Solution::u, "(m,) motor command [N m]")
      .def_readonly("qdd", &Solution::qdd, "(nv,) predicted joint accelerations [rad/s^2]")
      .def_property_readonly("damping", [](const Solution& s) { return to_tuple(s.damping); })
      .def_property_readonly("rank", [](const Solution& s) { return to_tuple(s.rank); })
      .def_property_readonly("residual", [](const Solution& s) { return to_tuple(s.residual); })
      .def_property_readonly("active", [](const Solution& s) { return active_tuple(s.active); })
      .def_readonly("limited", &Solution::limited)
      .def_readonly("relaxed", &Solution::relaxed)
      .def("__repr__", [](const Solution& s) {
        return py::str("GaussSolution(u={!r}, qdd={!r}, damping={}, rank={}, residual={})")
            .format(s.u, s.qdd, to_tuple(s.damping), to_tuple(s.rank), to_tuple(s.residual));
      });

  py::class_<Solver>(m, "GaussSolver",
                     "The compiled Gauss solver (runtime/control/core/gauss.cpp), equal to "
                     "motorik.runtime.control.gauss.GaussSolver to rounding.\n\n"
                     "GaussSolver(solver, *, max_rows=64): the same solver as a Python GaussSolver.\n"
                     "GaussSolver(nv, kind, W=None, actuation=None, rank_tol=1e-10, damping_eps=1e-3, fast=True, "
                     "max_rows=64): kind 'M^-2', 'M^-1', 'I', 'torque' or 'array'; W (m, m) with W W^T = N^-1 for "
                     "'torque'/'array' (GaussSolver._W). max_rows: the task rows the buffers are sized for (more grow "
                     "them once). One solver per thread: a solve reuses the solver's buffers.")
      .def(py::init<int, const std::string&, py::object, py::object, double, double, bool, int>(), py::arg("nv"),
           py::arg("kind"), py::arg("W") = py::none(), py::arg("actuation") = py::none(), py::arg("rank_tol") = 1e-10,
           py::arg("damping_eps") = 1e-3, py::arg("fast") = true, py::arg("max_rows") = 64)
      .def(py::init(&Solver::from_python), py::arg("solver"), py::kw_only(), py::arg("max_rows") = 64)
      .def("solve", &Solver::solve, py::arg("M"), py::arg("F"), py::arg("levels"), py::arg("u1") = py::none(),
           py::arg("bounds") = py::none(), py::arg("yields") = py::none(),
           "One solve, as motorik.runtime.control.gauss.GaussSolver.solve (same arguments, result attributes and "
           "ControlError messages).")
      .def_property_readonly("nv", &Solver::nv)
      .def_property_readonly("m", &Solver::m)
      .def_property_readonly("kind", &Solver::kind)
      .def_property_readonly("rank_tol", &Solver::rank_tol)
      .def_property_readonly("damping_eps", &Solver::damping_eps)
      .def_property_readonly("fast", &Solver::fast)
      .def_property_readonly("max_rows", &Solver::max_rows)
      .def_property_readonly("W", &Solver::W)
      .def_property_readonly("actuation", &Solver::actuation);

  m.def("solve_qp", &solve_qp, py::arg("C"), py::arg("w0"), py::arg("d"), py::kw_only(),
        py::arg("max_iter") = py::none(),
        "active_set.solve_qp compiled: (w (p,), active row indices, status 0 OPTIMAL / 1 INFEASIBLE / 2 MAX_ITER).");
}

}  // namespace motorik
