"""The compiled tick core: one call does the numeric work of a tick after the graph step.

``motorik.runtime.control._core`` (C++17, Eigen, Pinocchio; sources in ``core/``, built by
``setup.py``) holds, per running skill, every bound primitive's DMP state, its space, gains
and channels, a preallocated constraint stack and a Gauss solver with the joint limits.
One tick is then::

    CompiledModel.compute(q, qd)           Pinocchio: M, h, g, the frames' J, J̇q̇, poses
    (the task graph steps in Python, reading phases/errors/frame positions from the core)
    CompiledSkill.tick(active, q, qd)      DMP steps -> rows -> arrival -> limits -> null-space law -> solve -> u
    SkillCore.report(...)                  phases, done flags, errors, arrival -> the guards' and the record's dicts

and the loop's own checks are one call each (core/bind_loop.cpp: the measured state's finite
check with the limit watch, the plant's torque clamp with the command's finite check).

Every primitive kind is computed there: joint and frame (position / orientation / pose)
attractors with their stiffness, damping and force channels, and the pressing primitives'
force laws (`ForcePrimitive`: hybrid 4.37-4.40, impedance 4.32-4.33, push), which close their
loop on the sensor wrench copied into the core before each tick; the null-space law is the
proposal's or the passive one (nullspace.py); the arrival values the guards read (goal
distance, goal angle, speed) come out of the same call. A steady-state tick does not
allocate (tests/test_core_alloc.py).

The pure-Python path (`ActiveSkill.control` with `GaussSolver`, `BoundPrimitive`,
`ForcePrimitive`, the DMP's own ``step``) is the reference implementation: it computes the
same numbers and the tests hold the two equal (to 1e-10; tests/test_core_tick.py,
tests/test_core_force.py). Validation happens here, at bind time, never in the tick.

The Python DMP objects stay the source of the primitives' *parameters* (a graph reset sets
``g``/``tau`` on the DMP, then `CompiledSkill.sync` copies the derived arrays over); the
core owns their *state* (position, velocity, phase) while the skill runs.
"""
from __future__ import annotations

import numpy as np

from .errors import ControlError, RuntimeSetupError

__all__ = ["available", "CompiledModel", "CompiledSkill", "import_error", "supports"]

try:  # the extension is built at install time (make); without a compiler the reference path runs
    from . import _core
except ImportError as exc:  # pragma: no cover - depends on the installation
    _core = None
    _IMPORT_ERROR = f"{type(exc).__name__}: {exc}"
else:
    _IMPORT_ERROR = ""

# the core's space codes (core/primitive_core.hpp); its force-law codes are in force_binding.FORCE_LAWS
_JOINT, _POSITION, _ORIENTATION, _POSE = 0, 1, 2, 3
# PrimitiveSpec.on_limits -> PrimitiveCore::OnLimits
_ON_LIMITS = {"stretch": 0, "keep_orientation": 1, "trade": 2}


def available() -> bool:
    """Whether the compiled core was built and imports."""
    return _core is not None


def import_error() -> str:
    """Why the compiled core does not import ("" when it does)."""
    return _IMPORT_ERROR


def bounded() -> bool:
    """Whether the compiled solver enforces joint limits (else a skill with limits on runs on the reference path)."""
    return _core is not None and bool(getattr(_core, "BOUNDED_SOLVER", True))


def supports(bp) -> bool:
    """Whether the core computes this bound primitive's constraint: joint and frame attractors
    with their channels (`BoundPrimitive`), and the pressing primitives' force laws hybrid,
    impedance and push (`ForcePrimitive`); a skill with any other constraint runs on the
    reference path."""
    from .binding import BoundPrimitive
    from .constraints.frame_attractor import FrameAttractor
    from .constraints.joint_attractor import JointAttractor
    from .force_binding import FORCE_LAWS, ForcePrimitive

    if type(bp) is ForcePrimitive:
        return bp.law in FORCE_LAWS and bp.dmp.n_dims == 3
    return type(bp) is BoundPrimitive and type(bp.constraint) in (JointAttractor, FrameAttractor)


class _Changed(set):
    """Names of primitives whose DMP had a parameter set (a DMP holds it weakly, as any set can be)."""

    __slots__ = ("polled",)

    def __init__(self):
        super().__init__()
        self.polled: set[str] = set()  # primitives whose DMP has no watch_params: looked at every tick


def _gain(g):
    return np.asarray(g, dtype=float)


def _is_force(bp) -> bool:
    return hasattr(bp, "law")  # a ForcePrimitive (force_binding); supports() has checked its law


class CompiledModel:
    """Pinocchio's per-tick terms of a `RobotModel`, computed by the core.

    Parameters
    ----------
    model : motorik.robots.RobotModel
        The controller's model (its ``pin_model`` is copied into the core).
    frames : iterable of str
        Frames whose kinematics the tick needs (primitive spaces and guards).
    """

    def __init__(self, model, frames):
        if _core is None:
            raise RuntimeSetupError(f"the compiled core is not available ({_IMPORT_ERROR}); use config core='reference'")
        self.frames = list(dict.fromkeys(frames))
        self.slots = {f: i for i, f in enumerate(self.frames)}
        self.core = _core.ModelCore(model.pin_model.saveToString(), [model.frame_id(f) for f in self.frames])
        self.compute = self.core.compute  # (q, qd): the tick calls it directly
        # (3,) views the core updates in place: a guard's pos('frame') reads them with no copy
        self.positions = {f: self.core.position_view(i) for f, i in self.slots.items()}
        # M (nv, nv), h = C q̇ + G and g = G (nv,): numpy views of the core's buffers, which every
        # compute overwrites in place (taken once: each read through the binding costs ~1 us)
        self.M, self.h, self.g = self.core.M, self.core.h, self.core.g


class StartModel:
    """`RobotModel`'s cached readers (``position``, ``rotation``, ``jacobian``, ``M``) over the
    compiled model's compute of this tick: what a primitive's (re)start reads on the compiled
    path (``BoundPrimitive.start``: where it starts, its velocity, a force law's contact
    mass), instead of a second ``computeAllTerms`` in Python at every mode switch (cold by
    then: ~80 µs of a switch's ~400 µs extra). The same numbers: `ModelCore` runs
    `RobotModel.compute`'s algorithms in its order on a copy of the same model. Only the
    compiled model's frames are known (every primitive's and guard's)."""

    __slots__ = ("_core", "_slots", "_positions", "M")

    def __init__(self, cmodel: CompiledModel):
        self._core, self._slots, self._positions = cmodel.core, cmodel.slots, cmodel.positions
        self.M = cmodel.M  # (nv, nv) view, as of the last compute

    def position(self, frame: str) -> np.ndarray:
        """World position (3,) [m] (a copy: the next compute overwrites the view)."""
        return self._positions[frame].copy()

    def rotation(self, frame: str) -> np.ndarray:
        """World rotation (3, 3) (a copy)."""
        return self._core.rotation(self._slots[frame])

    def jacobian(self, frame: str) -> np.ndarray:
        """World-aligned Jacobian (6, nv) at the frame's origin (a copy)."""
        return self._core.jacobian(self._slots[frame])


class CompiledSkill:
    """One running skill's primitives and solver in the core (lives in the tick).

    Parameters
    ----------
    bound : dict name -> BoundPrimitive
        The skill's primitives bound to the robot (their DMPs give the parameters).
    cmodel : CompiledModel
        Shared by every skill of the runtime (one model compute per tick).
    solver : GaussSolver
        Its metric, factor and tolerances are copied.
    posture : PostureLaw or PassivePostureLaw
        The null-space law (the passive one projects onto the task rows' null space in the core).
    dt, phase_stop_gain : float
    limits : JointLimits or None
        None: no bounds (config limits=False).
    time_scale_gain : float
        The phase stopping by the limits (`RuntimeConfig.time_scale_gain`; runtime/loop/active_skill.py).
    """

    def __init__(self, bound, cmodel: CompiledModel, solver, posture, dt: float, phase_stop_gain: float, limits,
                 time_scale_gain: float = 0.0):
        self.bound = bound
        self.dt = float(dt)
        nv = solver.nv
        kind = solver.kind if isinstance(solver.kind, str) else "array"
        W = solver._W if solver._W is not None else np.zeros((0, 0))
        D = solver.actuation if solver.actuation is not None else np.zeros((0, 0))
        max_rows = sum(bp.constraint_rows for bp in bound.values())
        self.core = _core.SkillCore(cmodel.core, kind, W, D, solver.rank_tol, solver.damping_eps, solver.fast,
                                    max_rows, self.dt, float(phase_stop_gain), posture.q_rest, _gain(posture.kp),
                                    _gain(posture.kd), limits is not None, float(time_scale_gain))
        self.limits = limits
        if limits is not None:
            self.core.set_limits(limits.q_lower, limits.q_upper, limits.qd_max, limits.tau_max, limits.braking)
        from .nullspace import PassivePostureLaw

        if isinstance(posture, PassivePostureLaw):
            self.core.set_passive(True, posture.rank_tol)
        self.index: dict[str, int] = {}
        self.versions: list[int] = [-1] * len(bound)  # the DMP's param_version last copied, per index
        # the primitives whose DMP had a parameter set since it was copied (their DMP adds them:
        # `watch_params`), so a tick looks at these only instead of every DMP's param_version
        self._changed = _Changed()
        for name, bp in bound.items():
            self.index[name] = self._add(bp, cmodel, nv)
            watch = getattr(bp.dmp, "watch_params", None)
            if watch is not None:
                watch(self._changed, name)
            else:  # a DMP that cannot say when it changes is polled, as every one was before
                self._changed.polled.add(name)
        self.names = list(bound)
        self.start_model = StartModel(cmodel)  # what a primitive's start reads (ActiveSkill._graph)
        # views of the core's per-primitive outputs (updated in place by every tick; taken after
        # every primitive is added, as the core's storage is then fixed)
        self.phase = self.core.phase
        self.error = self.core.error
        self.done = self.core.done
        self.goal_dist = self.core.goal_dist
        self.goal_angle = self.core.goal_angle
        self.speed = self.core.speed
        self.force_meas = self.core.force_meas
        self.force_cmd = self.core.force_cmd
        self.time_lost = self.core.time_lost
        self.goals = [self.core.goal_view(i) for i in range(len(bound))]
        self.u = self.core.u
        # force primitives: (index, the core's wrench view, the sensor's wrench view, the primitive)
        self._force = [(i, self.core.wrench_view(i), self.bound[n].sensor.wrench, self.bound[n])
                       for n, i in self.index.items() if _is_force(self.bound[n])]
        for i, _, _, bp in self._force:
            if bp.law in ("hybrid", "push"):  # the attractor's set-point is the DMP's position: the core's, live
                bp.constraint.x_d = self.core.desired_view(i)
        self._tick = self.core.tick_flags
        # after each tick: bit 0 a joint was outside its position box, bit 1 a bound held (the
        # loop reads them here: one crossing, not a property call each)
        self.flags = 0

    def _add(self, bp, cmodel: CompiledModel, nv: int) -> int:
        if _is_force(bp):
            return self._add_force(bp, cmodel)
        if bp.kind == "joint":
            space, joints, slot = _JOINT, [int(j) for j in bp.joints], -1
        else:
            space = _POSE if (bp.position and bp.orientation) else (_POSITION if bp.position else _ORIENTATION)
            joints, slot = [], cmodel.slots[bp.frame]
        c = bp.constraint
        i = self.core.add_primitive(bp.name, space, joints, slot, bp.priority, bp.weight, _gain(c.kp), _gain(c.kd),
                                    bp.dmp.n_dims, bp.dmp.n_basis, [int(x) for x in bp._pos], [int(x) for x in bp._force],
                                    [int(x) for x in bp._stiff], [int(x) for x in bp._damp])
        self._set_dmp(i, bp)
        self.core.set_on_limits(i, _ON_LIMITS[getattr(bp.spec, "on_limits", "stretch")])
        return i

    def _add_force(self, bp, cmodel: CompiledModel) -> int:
        from .force_binding import FORCE_LAWS, ORIENTATION_KD, ORIENTATION_KP

        spec = bp.spec.force
        c = bp.constraint
        if bp.law == "impedance":  # the attractor gains are unused: the impedance replaces them
            kp, kd = 0.0, 0.0
            Md, Dd, Pd = float(spec.mass), float(spec.damping), float(spec.stiffness)
        else:
            kp, kd = _gain(c.kp), _gain(c.kd)
            Md, Dd, Pd = 1.0, 0.0, 0.0
        i = self.core.add_force_primitive(bp.name, cmodel.slots[bp.frame], bp.priority, bp.weight, kp, kd,
                                          bp.dmp.n_basis, FORCE_LAWS[bp.law][0], bp.n, bp.T, bp.target, bp.gain,
                                          float(spec.kp), float(spec.kd), Md, Dd, Pd, ORIENTATION_KP, ORIENTATION_KD)
        self._set_dmp(i, bp)
        self.core.set_on_limits(i, _ON_LIMITS[getattr(bp.spec, "on_limits", "stretch")])
        return i

    def _set_dmp(self, i: int, bp) -> None:
        self.versions[i] = bp.dmp.param_version
        k = bp.dmp.step_parameters(self.dt)
        self.core.set_dmp(i, k["rhythmic"], k["E"], k["W"], k["anchor"], k["Mp"], k["m_u1"], k["phase_tau"],
                          k["alpha_s"], k["n_cycles"])

    # -- between ticks (starts and resets: not every tick) -----------------------------
    def start(self, name: str) -> None:
        """The primitive restarted (its Python DMP was reset from the robot's state by
        `BoundPrimitive.start`): copy its start state and parameters into the core."""
        bp = self.bound[name]
        i = self.index[name]
        y, yd = bp.dmp.state
        self._set_dmp(i, bp)
        self.core.start(i, y, yd)
        if _is_force(bp):  # where it started pressing (ForcePrimitive.start set it on the Python side)
            self.core.start_force(i, bp._x_s, bp.orient.R_d, bp._depth if bp.law == "impedance" else 0.0)

    def sync(self, name: str) -> None:
        """A reset changed the primitive's parameters on its DMP (``g``, ``tau``, ...): copy them.

        An orientation primitive's state, which the core owns while it runs, is re-expressed
        about a new goal as `BoundPrimitive.rechart` does on the reference path."""
        bp, i = self.bound[name], self.index[name]
        if getattr(bp, "_ori_dims", None) is None:
            self._set_dmp(i, bp)
            return
        g_old = self.core.anchor(i)
        y, yd = self.core.state(i)
        self._set_dmp(i, bp)
        self.core.set_state(i, *bp.rechart(g_old, y, yd))

    def sync_changed(self, names) -> None:
        """Copy the parameters of those primitives ``names`` whose DMP was changed since the last
        copy (a goal or duration set between ticks: the daemon's ``set``, a user's ``dmp.g =
        ...``). Only the primitives their DMPs said were set are looked at (the others' stay
        marked until they are among ``names``)."""
        changed = self._changed
        if not changed and not changed.polled:
            return
        index, bound, versions = self.index, self.bound, self.versions
        polled = changed.polled
        for name in names:
            if name in changed or name in polled:
                changed.discard(name)
                i = index[name]
                if bound[name].dmp.param_version != versions[i]:
                    self._set_dmp(i, bound[name])

    def gains(self, name: str):
        """``(kp, kd)`` the primitive's attractor uses now (stiffness/damping channels drive them)."""
        return self.core.gains(self.index[name])

    def stop(self, name: str) -> None:
        self.core.stop(self.index[name])

    # -- the tick --------------------------------------------------------------------------
    def tick(self, active_idx, q, qd):
        """Step the active primitives (indices, highest priority first) and solve; returns ``u``
        (a view, overwritten by the next tick). Raises ControlError naming what failed.

        Each force primitive's law reads its sensor's wrench as of the last physics step (copied
        into the core here); afterwards the primitive's ``force_meas``/``force_cmd`` say what the
        core measured and commanded and its ``error``, as on the reference path (a hybrid/push
        primitive's ``constraint.x_d`` is a live view of the core's DMP position)."""
        force = self._force
        for _, dst, src, _ in force:
            np.copyto(dst, src)
        flags = self._tick(active_idx, q, qd)
        if flags < 0:
            raise ControlError(self.core.message)
        self.flags = flags
        if force:
            meas, cmd, err = self.force_meas, self.force_cmd, self.error
            for i, _, _, bp in force:
                bp.force_meas, bp.force_cmd, bp.error = float(meas[i]), float(cmd[i]), float(err[i])
        return self.u

    def report(self, names, idx, S) -> None:
        """Arrival of the primitives ``names`` (their core indices ``idx``) after this tick, as
        `ArrivalReport.report` writes it into a `motorik.tasks.Snapshot` (``goals``,
        ``goal_dist``, ``goal_angle``, ``speeds``), and onto the bound primitives (``goal``,
        ``goal_dist``, ``goal_angle``, ``speed``): computed in the core (`PrimitiveCore::arrival`).

        The tick makes the core's ``SkillCore.report`` instead (these and the phases, done flags
        and errors in one call); this is its written-out form (tests/test_loop_checks.py)."""
        bound, goals = self.bound, self.goals
        dist, angle, speed = self.goal_dist.tolist(), self.goal_angle.tolist(), self.speed.tolist()
        Sg, Sd, Sa, Ss = S.goals, S.goal_dist, S.goal_angle, S.speeds
        for n, i in zip(names, idx):
            bp = bound[n]
            g = bp.goal = goals[i].copy()
            d, a, v = bp.goal_dist, bp.goal_angle, bp.speed = dist[i], angle[i], speed[i]
            Sg[n], Sd[n], Sa[n], Ss[n] = g, d, a, v

    @property
    def limited(self) -> bool:
        return self.core.limited

    @property
    def relaxed(self) -> bool:
        return self.core.relaxed

    @property
    def damping(self) -> float:
        return self.core.damping

    def active_bounds(self):
        """The bounds that hold with equality: (kind, joint, side) tuples, as GaussSolution.active."""
        return self.core.active_bounds()

    def bound_origin(self, joint: int, side: str) -> int:
        return self.core.bound_origin(joint, side == "upper")
