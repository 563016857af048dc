"""Options of a `Runtime`: explicit fields, validated at construction (never in the tick)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..control.errors import RuntimeSetupError

__all__ = ["RuntimeConfig"]


# [s] the tick periods a runtime takes: at 10 s a tick is no control loop (nothing brakes in
# time), at 1e-9 s a real-time daemon never came up (issue 24); a real-time tick is paced by
# sleeping and spinning, which needs at least 0.1 ms
DT_MIN = 1e-5
DT_MAX = 0.1
DT_MIN_REALTIME = 1e-4


@dataclass
class RuntimeConfig:
    """Options of a `Runtime` (explicit fields; unknown ones are a TypeError).

    Attributes
    ----------
    dt : float
        Tick period [s] (default 1 ms).
    metric : str or ndarray
        Gauss metric: ``"M^-2"``, ``"M^-1"``, ``"I"``, ``"torque"`` or an SPD array.
    posture_kp, posture_kd : float
        Null-space PD to the rest posture [1/s², 1/s] (the joint-space law u0, Thm 16).
    null_space : {"proposal", "passive"}
        How that PD enters (runtime/control/nullspace.py): "proposal" (Sec. 4.4, projected by
        the metric's own projector; not dissipative for ``N = I``) or "passive" (projected onto
        the tasks' null space with the minimum-norm projector first: passive under every
        metric). The same command for ``N = M⁻²``. The compiled core computes both.
    hold_kd : float
        Damping of the safe hold [1/s]: ``u = G − hold_kd M q̇``.
    clamp_storm : int
        Consecutive ticks with a clamped torque that count as a fault.
    watch_limits : bool or None
        Watch the measured state against the robot's joint limits (runtime/loop/safety.py):
        a joint beyond its position box or its velocity limit by the watch's margin is a
        fault and a safe hold in the tick that measures it. None (default): as ``limits``
        (the bare-Gauss studies that turn the limits off are not faulted for leaving them).
    brake_after : float
        [s] A violation that lasts this long inside the safe hold (the hold's torques cannot
        bring it back: a payload beyond what the motors carry) closes the plant's brakes
        (`Simulation.engage_brakes`); a plant without brakes ends the run.
    phase_stop_gain : float
        Phase stopping by the tracking error, ``coupling = gain · ê²`` [1/m² | 1/rad²]
        (Ijspeert et al.): a primitive whose tracking error ê (of all its rows: a pose's
        position and orientation) grows waits for the robot. 0 disables it.
    time_scale_gain : float
        Phase stopping by the limits [s²/m | s²/rad], ``coupling += gain · min(ρ, μ)``: ρ is
        the acceleration the binding joint limits (or torque bounds) took from the primitive's
        rows in the last solve, μ the demand of its reference's own motion ``‖ẍ_d + K_D ẋ_d‖``,
        so the limits stretch its time rather than bend its path
        (runtime/loop/active_skill.py, issue 23); a primitive with ``on_limits: trade`` keeps its
        time. 0 disables it.
    realtime : bool
        Pace ticks to the wall clock.
    rt_priority : int or None
        Real-time mode only: run the loop under ``SCHED_FIFO`` at this priority (1-99) so
        other processes do not preempt a tick (needs root or CAP_SYS_NICE; refused with a
        clear error otherwise). The previous policy is restored when the run ends.
    limits : bool
        Enforce the joint position, velocity and torque limits inside the solve, above every
        task (runtime/control/limits.py). ``False`` leaves only the plant's torque clamp
        (model-error studies that want the bare Gauss law).
    blend_time : float
        Hot swap: the commanded torque (so the acceleration) blends linearly from the old
        skill's stack to the new one's over this many seconds; 0 = switch at once.
    spin_margin : float
        Real time: sleep until this long before a tick is due, then spin [s] (a short sleep
        keeps the core and its caches warm; see ``pacing.Pacer``).
    cpu : int or None
        Real time: pin the loop's thread to this CPU for the run (restored after).
    blas_threads : int or None
        Threads BLAS may use in this process (runtime/loop/threads.py; default 1: a tick's
        small products lose real time to thread wake-ups); None leaves BLAS as it is.
    core : {"auto", "compiled", "reference"}
        Who computes a tick's numbers after the graph step: the compiled core
        (runtime/control/compiled.py) or the pure-Python reference implementation; "auto"
        takes the compiled core when it is built. Both give the same records to 1e-10.
    """

    dt: float = 1e-3
    metric: Any = "M^-2"
    posture_kp: float = 25.0
    posture_kd: float = 10.0
    hold_kd: float = 20.0
    clamp_storm: int = 200
    watch_limits: bool | None = None
    brake_after: float = 0.01
    phase_stop_gain: float = 0.0
    time_scale_gain: float = 1.0
    realtime: bool = False
    rt_priority: int | None = None
    limits: bool = True
    blend_time: float = 0.05
    spin_margin: float = 2e-4
    core: str = "auto"
    cpu: int | None = None
    blas_threads: int | None = 1
    null_space: str = "proposal"

    def __post_init__(self):
        if self.rt_priority is not None and not (isinstance(self.rt_priority, int) and 1 <= self.rt_priority <= 99):
            raise RuntimeSetupError(f"config.rt_priority: expected an integer SCHED_FIFO priority 1-99, got {self.rt_priority!r}")
        if not (isinstance(self.dt, (int, float)) and not isinstance(self.dt, bool) and math.isfinite(self.dt)
                and DT_MIN <= self.dt <= DT_MAX):
            raise RuntimeSetupError(f"config.dt: expected a period in [{DT_MIN:g}, {DT_MAX:g}] s "
                                    f"(limit runtime.loop.config.DT_MIN/DT_MAX), got {self.dt!r}", field="dt",
                                    value=self.dt, expected=f"[{DT_MIN:g}, {DT_MAX:g}] s")
        if self.realtime and self.dt < DT_MIN_REALTIME:
            raise RuntimeSetupError(f"config.dt: {self.dt!r} s is shorter than a real-time tick can be paced "
                                    f"(limit runtime.loop.config.DT_MIN_REALTIME = {DT_MIN_REALTIME:g} s)", field="dt",
                                    value=self.dt, expected=f">= {DT_MIN_REALTIME:g} s in real time")
        for name in ("posture_kp", "posture_kd", "hold_kd", "phase_stop_gain", "time_scale_gain", "blend_time", "spin_margin",
                     "brake_after"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise RuntimeSetupError(f"config.{name}: expected a non-negative number, got {v!r}", field=name)
        if self.cpu is not None and not (isinstance(self.cpu, int) and not isinstance(self.cpu, bool) and self.cpu >= 0):
            raise RuntimeSetupError(f"config.cpu: expected a CPU index >= 0, got {self.cpu!r}", field="cpu")
        if self.blas_threads is not None and not (isinstance(self.blas_threads, int) and self.blas_threads >= 1):
            raise RuntimeSetupError(f"config.blas_threads: expected None or an integer >= 1, got {self.blas_threads!r}",
                                    field="blas_threads")
        if self.core not in ("auto", "compiled", "reference"):
            raise RuntimeSetupError(f"config.core: expected 'auto', 'compiled' or 'reference', got {self.core!r}", field="core")
        if self.null_space not in ("proposal", "passive"):
            raise RuntimeSetupError(f"config.null_space: expected 'proposal' or 'passive', got {self.null_space!r}",
                                    field="null_space", value=self.null_space, expected="'proposal' or 'passive'")
        if self.watch_limits is not None and not isinstance(self.watch_limits, bool):
            raise RuntimeSetupError(f"config.watch_limits: expected true, false or null, got {self.watch_limits!r}",
                                    field="watch_limits")
        if not isinstance(self.limits, bool):
            raise RuntimeSetupError(f"config.limits: expected true or false, got {self.limits!r}", field="limits")
