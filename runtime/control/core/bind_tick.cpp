// Python names of the compiled tick: ModelCore and SkillCore (runtime/control/compiled.py wraps them).
#include <dlfcn.h>
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "bindings.hpp"
#include "skill_core.hpp"

namespace py = pybind11;

namespace motorik {

namespace {

Gain to_gain(const py::object& value, int k) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a(value);
  if (a.ndim() == 0) return Gain::scalar(*a.data());
  if (a.ndim() == 1 && a.shape(0) == k) return Gain::diagonal(Eigen::Map<const Eigen::VectorXd>(a.data(), k));
  if (a.ndim() == 2 && a.shape(0) == k && a.shape(1) == k)
    return Gain::full(Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(a.data(), k, k));
  throw std::invalid_argument("gain: expected a scalar, (k,) or (k, k)");
}

Metric to_metric(const std::string& kind) {
  if (kind == "M^-2") return Metric::Minv2;
  if (kind == "M^-1") return Metric::Minv1;
  if (kind == "I") return Metric::Identity;
  return Metric::Constant;
}

// what SkillCore.tick_flags answers: -status when the tick failed, else bit 0: a joint was
// outside its position box (any_outside), bit 1: a bound held (limited)
int tick_flags(const SkillCore& s, int status) {
  if (status) return -status;
  return (s.limits_on() && s.limits().outside.any() ? 1 : 0) | (s.result.limited ? 2 : 0);
}

template <typename T>
py::array view(T& eigen, py::handle owner) {
  // a numpy array over the core's own buffer: the record/snapshot read it without a copy
  return py::array(py::dtype::of<typename T::Scalar>(), {eigen.rows()}, {sizeof(typename T::Scalar)}, eigen.data(), owner);
}

}  // namespace

void bind_tick(py::module_& m) {
  py::class_<ModelCore, std::shared_ptr<ModelCore>>(m, "ModelCore")
      .def(py::init<const std::string&, const std::vector<int>&>(), py::arg("serialized"), py::arg("frames"))
      .def("compute", &ModelCore::compute, py::arg("q"), py::arg("qd"))
      .def_property_readonly("nv", &ModelCore::nv)
      .def_readonly("M", &ModelCore::M)
      .def_readonly("h", &ModelCore::h)
      .def_readonly("g", &ModelCore::g)
      .def("jacobian", [](const ModelCore& c, int slot) { return Eigen::MatrixXd(c.J.at(slot)); })
      .def("jdot_qd", [](const ModelCore& c, int slot) { return Eigen::VectorXd(c.jdot_qd.at(slot)); })
      .def("rotation", [](const ModelCore& c, int slot) { return Eigen::Matrix3d(c.rotation.at(slot)); })
      .def("position_view", [](py::object self, int slot) {
        auto& c = self.cast<ModelCore&>();
        auto& p = c.position.at(slot);
        return py::array(py::dtype::of<double>(), {3}, {sizeof(double)}, p.data(), self);
      }, "A (3,) numpy view of a frame's position, updated in place by every compute");

  py::class_<SkillCore>(m, "SkillCore")
      .def(py::init([](std::shared_ptr<ModelCore> model, const std::string& metric, const Eigen::MatrixXd& W,
                       const Eigen::MatrixXd& actuation, double rank_tol, double damping_eps, bool fast, int max_rows,
                       double dt, double stop_gain, const Eigen::VectorXd& q_rest, py::object pkp, py::object pkd,
                       bool limits_on, double time_scale_gain) {
             const int nv = model->nv();
             auto solver = std::make_shared<GaussCore>(nv, to_metric(metric), W, actuation, rank_tol, damping_eps, fast,
                                                       max_rows);
             return new SkillCore(model, solver, dt, stop_gain, q_rest, to_gain(pkp, nv), to_gain(pkd, nv), limits_on,
                                  time_scale_gain);
           }),
           py::arg("model"), py::arg("metric"), py::arg("W"), py::arg("actuation"), py::arg("rank_tol"),
           py::arg("damping_eps"), py::arg("fast"), py::arg("max_rows"), py::arg("dt"), py::arg("phase_stop_gain"),
           py::arg("q_rest"), py::arg("posture_kp"), py::arg("posture_kd"), py::arg("limits"),
           py::arg("time_scale_gain") = 0.0)
      .def("set_on_limits",
           [](SkillCore& s, int i, int mode) {
             if (mode < 0 || mode > 2) throw std::invalid_argument("set_on_limits: mode 0 (stretch), 1 (keep_orientation) or 2 (trade)");
             s.primitive(i).on_limits = static_cast<PrimitiveCore::OnLimits>(mode);
           }, "How the primitive gives way when the limits bind (PrimitiveSpec.on_limits)")
      .def("set_limits", &SkillCore::set_limits)
      .def("add_primitive",
           [](SkillCore& s, const std::string& name, int space, const std::vector<int>& joints, int slot, int priority,
              double weight, py::object kp, py::object kd, int n_dims, int n_basis, const std::vector<int>& pos,
              const std::vector<int>& force, const std::vector<int>& stiff, const std::vector<int>& damp) {
             PrimitiveCore p;
             p.name = name;
             p.space = static_cast<PrimitiveCore::Space>(space);
             p.joints = joints;
             p.slot = slot;
             p.k = space == PrimitiveCore::JOINT ? static_cast<int>(joints.size()) : (space == PrimitiveCore::POSE ? 6 : 3);
             p.priority = priority;
             p.sqrt_w = std::sqrt(weight);
             p.kp = to_gain(kp, p.k);
             p.kd = to_gain(kd, p.k);
             p.pos_idx = pos;
             p.force_idx = force;
             p.stiff_idx = stiff;
             p.damp_idx = damp;
             p.plain = static_cast<int>(pos.size()) == n_dims;
             p.dmp.resize(n_dims, n_basis);
             return s.add(std::move(p));
           })
      .def("add_force_primitive",
           [](SkillCore& s, const std::string& name, int slot, int priority, double weight, py::object kp, py::object kd,
              int n_basis, int law, const Eigen::Vector3d& normal, const Eigen::Matrix<double, 2, 3, Eigen::RowMajor>& T,
              double target, double gain, double contact_kp, double contact_kd, double Md, double Dd, double Pd,
              double ori_kp, double ori_kd) {
             // force_binding.ForcePrimitive: a frame-position DMP (3 dims), 3 rows of its law + 3 of orientation
             if (law < ForceLaw::HYBRID || law > ForceLaw::IMPEDANCE) throw std::invalid_argument("add_force_primitive: law");
             PrimitiveCore p;
             p.name = name;
             p.space = PrimitiveCore::POSITION;
             p.slot = slot;
             p.k = 6;
             p.priority = priority;
             p.sqrt_w = std::sqrt(weight);
             p.kp = to_gain(kp, 3);
             p.kd = to_gain(kd, 3);
             p.pos_idx = {0, 1, 2};
             p.plain = true;
             ForceLaw& f = p.force;
             f.kind = static_cast<ForceLaw::Kind>(law);
             f.n = normal;
             f.T = T;
             f.target = target;
             f.force_cmd = target;
             f.gain = gain;
             f.contact_kp = contact_kp;
             f.contact_kd = contact_kd;
             f.Md = Md;
             f.Dd = Dd;
             f.Pd = Pd;
             f.ori_kp = ori_kp;
             f.ori_kd = ori_kd;
             p.dmp.resize(3, n_basis);
             return s.add(std::move(p));
           })
      .def("start_force",
           [](SkillCore& s, int i, const Eigen::Vector3d& x_s, const Eigen::Matrix3d& R_s, double depth) {
             ForceLaw& f = s.primitive(i).force;
             if (f.kind == ForceLaw::NONE) throw std::invalid_argument("start_force: the primitive has no force law");
             f.x_s = x_s;
             f.R_s = R_s;
             f.depth = depth;
             f.integral = 0.0;
           }, "A force primitive (re)started: the surface point, the orientation to hold, the impedance depth")
      .def("wrench_view", [](py::object self, int i) {
        auto& w = self.cast<SkillCore&>().primitive(i).force.wrench;
        return py::array(py::dtype::of<double>(), {6}, {sizeof(double)}, w.data(), self);
      }, "A (6,) numpy view of the sensor wrench [F; tau] the primitive's force law reads at the next tick "
         "(take it after every primitive is added)")
      .def("desired_view", [](py::object self, int i) {
        auto& R = self.cast<SkillCore&>().primitive(i).dmp.R;  // (4, n) row-major: row 0 is y
        return py::array(py::dtype::of<double>(), {R.cols()}, {sizeof(double)}, R.data(), self);
      }, "A numpy view of the primitive's DMP position y (n_dims,) as of its last tick")
      .def("force_state", [](SkillCore& s, int i) {
        const ForceLaw& f = s.primitive(i).force;
        return py::make_tuple(f.force_meas, f.force_cmd, f.integral);
      }, "(force_meas, force_cmd, integral) [N] of a force primitive after the last tick")
      .def("set_passive", &SkillCore::set_passive, py::arg("on"), py::arg("rank_tol"))
      .def("goal_view", [](py::object self, int i) {
        auto& g = self.cast<SkillCore&>().primitive(i).goal;
        return py::array(py::dtype::of<double>(), {g.size()}, {sizeof(double)}, g.data(), self);
      }, "A numpy view of the primitive's goal as of its last tick (take it after every primitive is added)")
      .def("set_dmp",
           [](SkillCore& s, int i, bool rhythmic, const DmpKernel::RowMatrixXd& E, const DmpKernel::RowMatrixXd& W,
              const Eigen::VectorXd& anchor, const Eigen::Matrix<double, 4, 5, Eigen::RowMajor>& Mp,
              const Eigen::Vector4d& m_u1, double phase_tau, double alpha_s, double n_cycles) {
             DmpKernel& k = s.primitive(i).dmp;
             if (E.rows() != 3 || E.cols() != k.nb || W.rows() != k.nb || W.cols() != k.n + 1 || anchor.size() != k.n)
               throw std::invalid_argument("set_dmp: shapes do not match the primitive's n_dims / n_basis");
             k.rhythmic = rhythmic;
             k.E = E;
             k.W = W;
             k.X.row(3) = anchor.transpose();
             k.Mp = Mp;
             k.m_u1 = m_u1;
             k.phase_tau = phase_tau;
             k.alpha_s = alpha_s;
             k.n_cycles = n_cycles;
             k.dirty = true;  // u_k from the new parameters at the current phase, as the DMP's setters do
           })
      .def("start",
           [](SkillCore& s, int i, const Eigen::VectorXd& y0, const Eigen::VectorXd& yd0) {
             PrimitiveCore& p = s.primitive(i);
             p.dmp.X.row(0) = y0.transpose();
             p.dmp.X.row(1) = yd0.transpose();
             p.dmp.p = 0.0;
             p.dmp.dirty = true;
             p.residual = 0.0;  // a start is on time: the phase stopping begins afresh
             p.time_lost = 0.0;
             s.phase(i) = 0.0;
             s.done(i) = false;
             s.time_lost(i) = 0.0;
           })
      .def("state", [](SkillCore& s, int i) {
        const DmpKernel& k = s.primitive(i).dmp;
        return py::make_tuple(Eigen::VectorXd(k.X.row(0).transpose()), Eigen::VectorXd(k.X.row(1).transpose()));
      }, "The primitive's DMP state (y, yd) while it runs in the core")
      .def("set_state",
           [](SkillCore& s, int i, const Eigen::VectorXd& y, const Eigen::VectorXd& yd) {
             DmpKernel& k = s.primitive(i).dmp;
             if (y.size() != k.n || yd.size() != k.n) throw std::invalid_argument("set_state: y and yd must have n_dims values");
             k.X.row(0) = y.transpose();
             k.X.row(1) = yd.transpose();
             k.dirty = true;  // as TransformationSystem.set_state: the phase is kept
           }, "Move the DMP state without touching the phase (an orientation goal's re-charting)")
      .def("anchor", [](SkillCore& s, int i) { return Eigen::VectorXd(s.primitive(i).dmp.X.row(3).transpose()); },
           "The DMP's anchor (its goal) the core steps with")
      .def("stop", [](SkillCore& s, int i) { s.error(i) = std::numeric_limits<double>::infinity(); })
      .def("set_gains", [](SkillCore& s, int i, py::object kp, py::object kd) {
        PrimitiveCore& p = s.primitive(i);
        p.kp = to_gain(kp, p.k);
        p.kd = to_gain(kd, p.k);
      })
      .def("gains", [](SkillCore& s, int i) {
        auto as_py = [](const Gain& g) -> py::object {
          if (g.kind == Gain::SCALAR) return py::float_(g.s);
          if (g.kind == Gain::DIAGONAL) return py::cast(Eigen::VectorXd(g.d));
          return py::cast(Eigen::MatrixXd(g.m));
        };
        const PrimitiveCore& p = s.primitive(i);
        return py::make_tuple(as_py(p.kp), as_py(p.kd));
      }, "The primitive's current (kp, kd): a channel's stiffness/damping once it has driven them")
      .def("tick",
           [](SkillCore& s, const std::vector<int>& active, const Eigen::Ref<const Eigen::VectorXd>& q,
              const Eigen::Ref<const Eigen::VectorXd>& qd) { return s.tick(active, q, qd); },
           py::arg("active"), py::arg("q"), py::arg("qd"))
      .def("tick_flags",
           [](SkillCore& s, const std::vector<int>& active, const Eigen::Ref<const Eigen::VectorXd>& q,
              const Eigen::Ref<const Eigen::VectorXd>& qd) {
             // tick() and what the loop reads after it, in one crossing (tick_flags above)
             return tick_flags(s, s.tick(active, q, qd));
           },
           py::arg("active"), py::arg("q"), py::arg("qd"))
      .def("report",
           [](SkillCore& s, const std::vector<int>& idx, const py::sequence& names, const py::list& bound, py::dict phase,
              py::dict was_done, py::dict errors, py::dict goals, py::dict dist, py::dict angle, py::dict speeds) {
             // after a tick, what ActiveSkill.control_compiled and CompiledSkill.report wrote in
             // Python, one crossing: per active primitive (names[j], core index idx[j], its bound
             // primitive bound[j]) its phase, done flag, error into the skill's dicts, its arrival
             // (goal: a copy, distance, angle, speed) into the snapshot's dicts and onto the bound
             // primitive. Returns the names whose phase completed this tick (for their events).
             const size_t n = idx.size();
             if (names.size() != n || bound.size() != n) throw std::invalid_argument("report: names, bound and idx differ in length");
             // attribute names interned once and never freed (no destructor runs after the interpreter ends)
             static PyObject* const a_goal = PyUnicode_InternFromString("goal");
             static PyObject* const a_dist = PyUnicode_InternFromString("goal_dist");
             static PyObject* const a_angle = PyUnicode_InternFromString("goal_angle");
             static PyObject* const a_speed = PyUnicode_InternFromString("speed");
             auto set = [](py::handle obj, PyObject* attr, const py::object& value) {
               if (PyObject_SetAttr(obj.ptr(), attr, value.ptr()) != 0) throw py::error_already_set();
             };
             py::list completed;
             for (size_t j = 0; j < n; ++j) {
               const int i = idx[j];
               if (i < 0 || i >= s.size()) throw std::out_of_range("report: primitive index");
               py::handle name = names[j];
               phase[name] = py::float_(s.phase(i));
               const bool done = s.done(i);
               if (done && !py::bool_(was_done[name])) completed.append(name);
               was_done[name] = py::bool_(done);
               errors[name] = py::float_(s.error(i));
               const Eigen::VectorXd& g = s.primitive(i).goal;
               py::array_t<double> goal(g.size());
               std::copy(g.data(), g.data() + g.size(), goal.mutable_data());
               py::float_ d(s.goal_dist(i)), a(s.goal_angle(i)), v(s.speed(i));
               py::handle bp = bound[j];
               set(bp, a_goal, goal);
               set(bp, a_dist, d);
               set(bp, a_angle, a);
               set(bp, a_speed, v);
               goals[name] = goal;
               dist[name] = d;
               angle[name] = a;
               speeds[name] = v;
             }
             return completed;
           },
           py::arg("idx"), py::arg("names"), py::arg("bound"), py::arg("phase"), py::arg("was_done"), py::arg("errors"),
           py::arg("goals"), py::arg("dist"), py::arg("angle"), py::arg("speeds"))
      .def("tick_counting_allocations",
           [](SkillCore& s, const std::vector<int>& active, const Eigen::Ref<const Eigen::VectorXd>& q,
              const Eigen::Ref<const Eigen::VectorXd>& qd) {
             // tests: the heap allocations of the core's tick alone (not of this call's argument
             // conversion), counted by an allocation probe preloaded into the process
             using start_t = void (*)();
             using stop_t = long (*)();
             auto start = reinterpret_cast<start_t>(dlsym(RTLD_DEFAULT, "motorik_alloc_probe_start"));
             auto stop = reinterpret_cast<stop_t>(dlsym(RTLD_DEFAULT, "motorik_alloc_probe_stop"));
             if (start == nullptr || stop == nullptr)
               throw std::runtime_error("tick_counting_allocations: no allocation probe in the process (LD_PRELOAD it)");
             start();
             const int status = s.tick(active, q, qd);
             const long n = stop();
             return py::make_tuple(tick_flags(s, status), n);
           },
           py::arg("active"), py::arg("q"), py::arg("qd"),
           "tick_flags(), returning (its value, heap allocations inside the tick) as counted by a preloaded probe (tests)")
      .def_property_readonly("message", &SkillCore::message)
      .def_property_readonly("u", [](py::object self) { return view(self.cast<SkillCore&>().u, self); })
      .def_property_readonly("phase", [](py::object self) { return view(self.cast<SkillCore&>().phase, self); })
      .def_property_readonly("error", [](py::object self) { return view(self.cast<SkillCore&>().error, self); })
      .def_property_readonly("time_lost", [](py::object self) { return view(self.cast<SkillCore&>().time_lost, self); })
      .def_property_readonly("done", [](py::object self) { return view(self.cast<SkillCore&>().done, self); })
      .def_property_readonly("goal_dist", [](py::object self) { return view(self.cast<SkillCore&>().goal_dist, self); })
      .def_property_readonly("goal_angle", [](py::object self) { return view(self.cast<SkillCore&>().goal_angle, self); })
      .def_property_readonly("speed", [](py::object self) { return view(self.cast<SkillCore&>().speed, self); })
      .def_property_readonly("force_meas", [](py::object self) { return view(self.cast<SkillCore&>().force_meas, self); })
      .def_property_readonly("force_cmd", [](py::object self) { return view(self.cast<SkillCore&>().force_cmd, self); })
      .def_property_readonly("limited", [](const SkillCore& s) { return s.result.limited; })
      .def_property_readonly("relaxed", [](const SkillCore& s) { return s.result.relaxed; })
      .def_property_readonly("damping", [](const SkillCore& s) {
        double d = 0.0;
        for (double x : s.result.damping) d = std::max(d, x);
        return d;
      })
      .def("active_bounds", [](const SkillCore& s) {
        py::list out;
        for (const auto& a : s.result.active)
          out.append(py::make_tuple(a.kind == 0 ? "torque" : "acceleration", a.joint, a.side > 0 ? "upper" : "lower"));
        return py::tuple(out);
      })
      .def("bound_origin", [](const SkillCore& s, int joint, bool upper) {
        return upper ? s.limits().origin_hi(joint) : s.limits().origin_lo(joint);
      })
      .def_property_readonly("outside", [](const SkillCore& s) { return Eigen::VectorXi(s.limits().outside.cast<int>()); })
      .def_property_readonly("any_outside", [](const SkillCore& s) { return s.limits().outside.any(); },
                             "Whether a joint was outside its position box at the last tick (no array made: every tick reads it)")
      .def_property_readonly("qdd", [](const SkillCore& s) { return s.result.qdd; });
}

}  // namespace motorik
