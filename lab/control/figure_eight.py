"""Table 4.1 in simulation: the Panda's hand tracks a figure-eight under three Gauss metrics.

Setup of Sec. 4.4: an end-effector position task (4.22)-(4.27), one set of task gains
and one set of null-space gains for all metrics, the null-space law
``u0 = M (K_P0 (q_rest − q) − K_D0 q̇)`` and compensation ``u1 = u0 + C + G``; the metrics
``N = M⁻²`` (4.28), ``M⁻¹`` (4.29) and ``I`` (4.30); the figure-eight at 8 s and 4 s per
cycle. The plant is DART; the controller uses either the exact Pinocchio model or one
whose link masses and inertias are scaled (``with_inertia_scaled``), or any model given
(`lab/control/model_error.py` draws non-uniform errors; model learning plugs in a
learned one).

The null-space law is selectable (runtime/control/nullspace.py): ``"proposal"`` is the law
above, projected by each metric's own projector; with it ``N = I`` is not dissipative and
the redundant joints run away. ``"passive"`` (the default) projects the same PD onto the
task's null space with the minimum-norm projector first, which makes its null-space
acceleration the same under every metric.

A uniform inertia scale ``s`` makes the controller's ``M̂ = s M`` and ``ĥ = s h``; every
metric's projector is invariant to it, so each metric commands ``s`` times its exact-model
torque and, at a given state, the task-space error dynamics are the same for all metrics:
``ẍ = s ẍ* − (s − 1) J̇ q̇ + (s − 1) J M⁻¹ h``. Differences between metrics then come only
from their different null-space (joint) trajectories.

The reference starts at the crossing point of the "8" at the rest posture; its amplitude
is ramped in over ``warmup_cycles`` (quintic, zero velocity and acceleration at t = 0),
and the RMS error is taken over the ``cycles`` that follow.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from motorik.robots import RobotError

from motorik.runtime.control.constraints import FrameAttractor
from motorik.runtime.control.errors import ControlError
from motorik.runtime.control.gauss import GaussSolver
from motorik.runtime.control.nullspace import null_space_law

FRAME = "panda_hand"
METRICS = ("M^-2", "M^-1", "I")
PERIODS = (8.0, 4.0)  # [s] per cycle: slow, fast (Table 4.1)
# Table 4.1, real 7-DOF Sarcos Master Arm: RMS error [m] (slow, fast)
PAPER_RMS = {"M^-2": (0.0122, 0.0130), "M^-1": (0.0126, 0.0136), "I": (0.0130, 0.0140)}
DIVERGED_SPEED = 1e3  # [rad/s] a joint this fast means the closed loop has blown up


@dataclass(frozen=True)
class Gains:
    """The gains shared by every metric (Sec. 4.4: "all three controllers are assigned the same gains").

    The null space gets the task's gains (Sec. 4.4 gives no values). With the passive law and
    the earlier (25, 10), ``N = I`` stays bounded on the exact model but its wrist reaches 2.0x
    the velocity limit at 4 s per cycle (the metric's own redundancy resolution drives the
    null space, a drift of ``N_E J_G# ẍ*``): (400, 40) holds it to 0.24x. The proposal's law
    diverges for ``N = I`` at either, and faster with the stiffer gains.
    """

    kp: float = 400.0  # task K_P [1/s²]
    kd: float = 40.0  # task K_D [1/s] (critically damped)
    kp0: float = 400.0  # null-space K_P0 [1/s²]
    kd0: float = 40.0  # null-space K_D0 [1/s] (critically damped; the task's gains)


@dataclass(frozen=True)
class FigureEight:
    """A planar "8" in the world y-z plane: ``y = a sin 2φ``, ``z = b sin φ``, ``φ = 2π t / period``.

    Parameters
    ----------
    center : ndarray, shape (3,)
        Crossing point of the 8 [m].
    period : float
        Seconds per cycle.
    width, height : float
        Amplitudes ``a`` (y) and ``b`` (z) [m].
    ramp : float
        Amplitude ramp-in time [s] (quintic).
    """

    center: np.ndarray
    period: float
    width: float = 0.10
    height: float = 0.15
    ramp: float = 0.0

    def at(self, t: float):
        """Reference position, velocity, acceleration at time ``t``: three (3,) arrays [m, m/s, m/s²]."""
        w = 2.0 * math.pi / self.period
        ph = w * t
        a, b = self.width, self.height
        p = np.array((0.0, a * math.sin(2 * ph), b * math.sin(ph)))
        dp = np.array((0.0, 2 * a * w * math.cos(2 * ph), b * w * math.cos(ph)))
        ddp = np.array((0.0, -4 * a * w * w * math.sin(2 * ph), -b * w * w * math.sin(ph)))
        if self.ramp > 0 and t < self.ramp:
            s_, ds, dds = _smootherstep(t / self.ramp)
            ds, dds = ds / self.ramp, dds / self.ramp ** 2
            return self.center + s_ * p, ds * p + s_ * dp, dds * p + 2 * ds * dp + s_ * ddp
        return self.center + p, dp, ddp


def _smootherstep(x: float):
    """``10x³ − 15x⁴ + 6x⁵`` and its first two derivatives in x."""
    x = min(max(x, 0.0), 1.0)
    return (x ** 3 * (10 - 15 * x + 6 * x * x), 30 * x * x * (1 - x) ** 2, 60 * x * (1 - x) * (1 - 2 * x))


@dataclass
class Track:
    """One simulated run.

    Attributes
    ----------
    metric : str
    period : float
        [s] per cycle.
    model : str
        Label of the controller model.
    t : ndarray, shape (T,)
        [s].
    x, x_ref : ndarray, shape (T, 3)
        Hand position and reference [m].
    measured : ndarray of bool, shape (T,)
        Samples after the warm-up, over which ``rms`` is taken.
    rms : float
        ``sqrt(mean ‖x − x_ref‖²)`` over the measured samples [m].
    clamped_steps : int
        Simulation steps in which a torque hit its limit.
    max_damping : float
        Largest pseudo-inverse damping the solver reported.
    max_joint_speed : float
        ``max |q̇|`` over the run [rad/s]: the null-space motion stays tame if this stays small.
    max_posture_error : float
        ``max |q − q_rest|`` over the run [rad].
    speed_limit_ratio : float
        ``max_t max_j |q̇_j| / q̇_max,j``: above 1 the run left the robot's velocity limits
        (the simulated plant does not enforce them; a real Panda would stop).
    diverged_at : float or None
        Time [s] at which the closed loop blew up (non-finite command, or a joint faster
        than ``DIVERGED_SPEED``), if it did; the arrays then end there.
    """

    metric: str
    period: float
    model: str
    t: np.ndarray
    x: np.ndarray
    x_ref: np.ndarray
    measured: np.ndarray
    rms: float
    clamped_steps: int
    max_damping: float
    max_joint_speed: float = 0.0
    max_posture_error: float = 0.0
    speed_limit_ratio: float = 0.0
    diverged_at: float | None = None


def track(robot, metric: str, period: float, *, cycles: int = 2, warmup_cycles: float = 1.0,
          inertia_scale: float = 1.0, model_label: str = "exact", dt: float = 1e-3,
          gains: Gains = Gains(), plant=None, controller=None, null_space: str = "passive",
          observer=None) -> Track:
    """Simulate the figure-eight under one metric and controller model.

    Parameters
    ----------
    robot : motorik.robots.Robot
        Must have the frame ``panda_hand`` (the Panda).
    metric : {"M^-2", "M^-1", "I"}
    period : float
        Seconds per cycle.
    cycles : int
        Measured cycles after the warm-up.
    warmup_cycles : float
        Cycles over which the amplitude ramps in (not measured).
    inertia_scale : float
        Controller model = true model with masses and inertias times this (1 = exact).
    dt : float
        Control and simulation step [s].
    plant : Simulation, optional
        A DART world to reuse (it is reset to the rest posture), e.g. one with friction and
        a payload (`model_error.ModelPerturbation.plant`).
    controller : model, optional
        The controller's model (``compute``, ``M``, ``h``, frame kinematics); default the
        true model scaled by ``inertia_scale``.
    null_space : {"passive", "proposal"}
        The null-space law (runtime/control/nullspace.py).
    observer : callable(q, qd, u, qd_next), optional
        Called after every simulation step with the state, the command and the next
        velocity (online model learning).

    Returns
    -------
    Track
    """
    true_model = robot.model
    if controller is not None:
        ctrl = controller
    else:
        ctrl = true_model if inertia_scale == 1.0 else true_model.with_inertia_scaled(inertia_scale)
    sim = robot.simulation(dt=dt) if plant is None else plant
    q_rest = true_model.q_rest
    sim.set_state(q_rest, np.zeros(true_model.nv))
    ctrl.compute(q_rest, np.zeros(true_model.nv))
    ref = FigureEight(center=ctrl.position(FRAME).copy(), period=period, ramp=warmup_cycles * period)
    task = FrameAttractor(FRAME, kp=gains.kp, kd=gains.kd, mode="position")
    posture = null_space_law(null_space, q_rest, gains.kp0, gains.kd0)
    solver = GaussSolver(true_model.nv, metric)
    steps = int(round((warmup_cycles + cycles) * period / dt))
    t = np.arange(steps) * dt
    x = np.empty((steps, 3))
    x_ref = np.empty((steps, 3))
    clamped = 0
    max_damping = 0.0
    max_speed = 0.0
    max_posture = 0.0
    diverged_at = None
    inv_qd_max = 1.0 / np.where(np.isfinite(true_model.qd_max) & (true_model.qd_max > 0), true_model.qd_max, np.inf)
    limit_ratio = 0.0
    for i in range(steps):
        q, qd = sim.state()
        speed = float(np.abs(qd).max())
        ratio = float((np.abs(qd) * inv_qd_max).max())
        if ratio > limit_ratio:
            limit_ratio = ratio
        if not speed < DIVERGED_SPEED:  # also catches NaN
            diverged_at = float(t[i])
            t, x, x_ref = t[:i], x[:i], x_ref[:i]
            break
        posture_err = float(np.abs(q - q_rest).max())
        if speed > max_speed:
            max_speed = speed
        if posture_err > max_posture:
            max_posture = posture_err
        ctrl.compute(q, qd)  # kinematics are exact in both models (only inertias differ)
        xd, vd, ad = ref.at(t[i])
        task.x_d, task.xd_d, task.xdd_d = xd, vd, ad  # hot path: skip set_target's checks
        A, b = task.compute(ctrl, q, qd)
        try:
            sol = solver.solve(ctrl.M, -ctrl.h, [[(A, b)]], posture.u1(ctrl, q, qd, A))
            x[i] = ctrl.position(FRAME)
            x_ref[i] = xd
            if sim.step(sol.u).any():
                clamped += 1
            if observer is not None:
                observer(q, qd, np.clip(sol.u, -sim.tau_max, sim.tau_max), sim.state()[1])
        except (ControlError, RobotError):
            # the closed loop blew up (e.g. a runaway null space); keep what came before
            diverged_at = float(t[i])
            t, x, x_ref = t[:i], x[:i], x_ref[:i]
            break
        if sol.damping[0] > max_damping:
            max_damping = sol.damping[0]
    measured = t >= warmup_cycles * period - 1e-9
    err = x[measured] - x_ref[measured]
    rms = float(np.sqrt(np.mean(np.sum(err * err, axis=1)))) if len(err) else float("nan")
    return Track(metric, period, model_label, t, x, x_ref, measured, rms, clamped, max_damping, max_speed,
                 max_posture, limit_ratio, diverged_at)


@dataclass
class StudyResult:
    """All runs of the study, keyed by (model label, period, metric)."""

    tracks: dict = field(default_factory=dict)
    models: tuple = ()
    periods: tuple = ()
    metrics: tuple = ()
    null_space: str = "passive"

    def rms(self, model: str, period: float, metric: str) -> float:
        return self.tracks[(model, period, metric)].rms

    def table(self) -> str:
        """Table 4.1 layout: one row per metric; RMS error [m] per model and speed, then the paper's.

        A ``*`` marks runs in which some torque hit its limit, ``!`` runs whose joint speeds
        left the robot's velocity limits, ``div@t`` runs that blew up at time t. A second
        block gives the null-space behaviour: max |q̇| [rad/s] and max |q − q_rest| [rad].
        """
        speed = {8.0: "slow", 4.0: "fast"}
        heads = [f"{m} {speed.get(p, f'{p:g}s')}" for m in self.models for p in self.periods]
        show_paper = set(self.periods) <= set(PERIODS)
        paper_heads = [f"paper {speed[p]}" for p in self.periods] if show_paper else []
        widths = [max(len(h), 10) for h in heads + paper_heads]

        def row(label, cells):
            return f"{label:<8}" + "".join(f"  {c:>{w}}" for c, w in zip(cells, widths))

        lines = [f"RMS task error [m] of the Panda hand on the figure-eight (Table 4.1; paper = real Sarcos arm); "
                 f"null-space law: {self.null_space}", row("metric", heads + paper_heads)]
        for metric in self.metrics:
            cells = []
            for m in self.models:
                for p in self.periods:
                    tr = self.tracks[(m, p, metric)]
                    cell = f"div@{tr.diverged_at:.1f}s" if tr.diverged_at is not None else f"{tr.rms:.6f}"
                    cells.append(cell + ("*" if tr.clamped_steps else "") + ("!" if tr.speed_limit_ratio > 1 else ""))
            if show_paper:
                cells += [f"{PAPER_RMS[metric][PERIODS.index(p)]:.4f}" for p in self.periods]
            lines.append(row("N=" + metric, cells))
        lines.append("")
        lines.append("null space: max |qd| [rad/s] / max |q - q_rest| [rad] / max |qd_j| / qd_max_j over each run")
        lines.append(row("metric", heads))
        for metric in self.metrics:
            cells = [("div " if tr.diverged_at is not None else "")
                     + f"{tr.max_joint_speed:.3g}/{tr.max_posture_error:.3g}/{tr.speed_limit_ratio:.2g}"
                     for tr in (self.tracks[(m, p, metric)] for m in self.models for p in self.periods)]
            lines.append(row("N=" + metric, cells))
        clamps = sum(tr.clamped_steps for tr in self.tracks.values())
        damp = max(tr.max_damping for tr in self.tracks.values())
        lines.append(f"* = torque limits hit ({clamps} clamped steps in all); ! = joint velocity limits exceeded; "
                     f"largest pseudo-inverse damping: {damp:g}")
        return "\n".join(lines)

    def save_plots(self, outdir: str, command: str) -> list[str]:
        """x-z and y-z paths against the reference, one PNG per controller model, plus the error over time."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        os.makedirs(outdir, exist_ok=True)
        paths = []
        colors = {"M^-2": "tab:blue", "M^-1": "tab:orange", "I": "tab:green"}
        for model in self.models:
            fig, axes = plt.subplots(len(self.periods), 2, figsize=(10, 4.5 * len(self.periods)), squeeze=False)
            for r, period in enumerate(self.periods):
                longest = max((self.tracks[(model, period, m)] for m in self.metrics), key=lambda tr: len(tr.t))
                ref = longest.x_ref[longest.measured]
                for c, (i, j, name) in enumerate(((0, 2, "x-z"), (1, 2, "y-z"))):
                    ax = axes[r][c]
                    ax.plot(ref[:, i], ref[:, j], color="black", lw=0.8, label="reference")
                    for metric in self.metrics:
                        tr = self.tracks[(model, period, metric)]
                        xs = tr.x[tr.measured]
                        label = f"N={metric} (RMS {tr.rms:.2e} m)"
                        if tr.diverged_at is not None:
                            label = f"N={metric} (diverged at {tr.diverged_at:.1f} s)"
                        ax.plot(xs[:, i], xs[:, j], color=colors.get(metric), lw=1.2, alpha=0.8, label=label)
                    # frame the reference: a run that leaves it is clipped, not rescaling the plot
                    half = 0.5 * max(np.ptp(ref[:, i]), np.ptp(ref[:, j])) + 0.05
                    ci, cj = 0.5 * (ref[:, i].max() + ref[:, i].min()), 0.5 * (ref[:, j].max() + ref[:, j].min())
                    ax.set_xlim(ci - half, ci + half)
                    ax.set_ylim(cj - half, cj + half)
                    ax.set_aspect("equal", adjustable="box")
                    ax.set_xlabel(f"{name[0]} [m]")
                    ax.set_ylabel("z [m]")
                    ax.set_title(f"{name} plane, {period:g} s per cycle")
                    ax.legend(fontsize=7)
            fig.suptitle(f"{command}\nPanda hand figure-eight, controller model: {model}, null-space law: {self.null_space}",
                         fontsize=10)
            fig.tight_layout()
            path = os.path.join(outdir, f"paths_{_slug(model)}_{self.null_space}.png")
            fig.savefig(path, dpi=110)
            plt.close(fig)
            paths.append(path)
        fig, axes = plt.subplots(1, len(self.periods), figsize=(6 * len(self.periods), 4), squeeze=False)
        for c, period in enumerate(self.periods):
            ax = axes[0][c]
            for model, style in zip(self.models, ("-", "--", ":")):
                for metric in self.metrics:
                    tr = self.tracks[(model, period, metric)]
                    ax.semilogy(tr.t, np.linalg.norm(tr.x - tr.x_ref, axis=1) + 1e-12, style,
                                color=colors.get(metric), lw=0.8, label=f"{model}, N={metric}")
            ax.set_xlabel("t [s]")
            ax.set_ylabel("‖x − x_ref‖ [m]")
            ax.set_title(f"{period:g} s per cycle (warm-up ramp first)")
            ax.legend(fontsize=7)
        fig.suptitle(command, fontsize=10)
        fig.tight_layout()
        path = os.path.join(outdir, f"error_{self.null_space}.png")
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
        return paths


def _slug(label: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in label).strip("_").lower()


def run_study(robot=None, *, periods=PERIODS, metrics=METRICS, models=(("exact", 1.0), ("inertia +30%", 1.3)),
              cycles: int = 2, warmup_cycles: float = 1.0, dt: float = 1e-3, gains: Gains = Gains(),
              progress: bool = True, null_space: str = "passive") -> StudyResult:
    """Run every (model, period, metric) combination; see ``track`` for the parameters.

    Parameters
    ----------
    robot : Robot, optional
        Default ``load_robot("panda")``.
    models : sequence of (label, inertia_scale)
        Controller models; the plant is always the exact model.
    progress : bool
        Show a tqdm bar over the runs.
    null_space : {"passive", "proposal"}
        The null-space law of every run.
    """
    if robot is None:
        from motorik.robots import load_robot

        robot = load_robot("panda")
    result = StudyResult(models=tuple(m for m, _ in models), periods=tuple(periods), metrics=tuple(metrics),
                         null_space=null_space)
    combos = [(label, scale, p, metric) for label, scale in models for p in periods for metric in metrics]
    from tqdm import tqdm

    plant = robot.simulation(dt=dt)
    for label, scale, period, metric in tqdm(combos, desc=f"figure-eight runs ({null_space})", disable=not progress):
        result.tracks[(label, period, metric)] = track(robot, metric, period, cycles=cycles, warmup_cycles=warmup_cycles,
                                                       inertia_scale=scale, model_label=label, dt=dt, gains=gains,
                                                       plant=plant, null_space=null_space)
    return result
