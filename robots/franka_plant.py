"""The Franka plant: an FR3 (or anything that speaks the libfranka protocol, such as franky-sim)
driven by pylibfranka's active torque control.

Per cycle of the robot (1 kHz): ``read`` waits until the robot's next state arrives (the robot
owns the clock) and takes it with ``readOnce``, the tick computes motorik's torque ``u`` (gravity
included), and ``step(u)`` sends ``u − g(q)`` through ``writeOnce``, because the robot adds its
own gravity compensation. Before it leaves, the command is shaped to what the FCI accepts
(`command_limits.TorqueShaper`: the torque limits and the 1000 N m/s torque rate); ``applied``
is what the robot got, in motorik's convention (the shaped command plus the model's gravity).

The robot's errors (a reflex, a ``ControlException``) and a lost connection (the robot's TCP
connection closed, or no state for ``loss_cycles`` cycles) raise `PlantFault`; the loop turns it
into a ``fault`` event and a clean end. A robot in torque control that stops receiving commands
stops on its own (libfranka's communication constraints), so ending is always safe.

Why motorik waits for the state itself: pylibfranka's ``readOnce`` holds the GIL and blocks
until libfranka's UDP receive times out, about a second after the robot's last state, so a
lost robot would freeze the process for that long and no Python thread could notice. The plant
instead waits in ``select`` on libfranka's own UDP socket (and its TCP connection to the robot:
a robot that goes away closes it), and calls ``readOnce`` only once a state has arrived, which
then returns at once. The sockets are found as the ones ``pylibfranka.Robot`` opened.

pylibfranka is an optional dependency: ``pip install motorik[franka]``.
"""
from __future__ import annotations

import math
import os
import select
import socket
import subprocess
import sys
import time

import numpy as np
import pinocchio as pin

from .command_limits import CommandLimits, TorqueShaper
from .errors import RobotError
from .plant import PlantCapabilities, PlantFault

__all__ = ["FrankaPlant", "import_pylibfranka"]

FRANKA_CAPABILITIES = PlantCapabilities(reset=False, world=False, owns_clock=True, brakes=False,
                                        command_interfaces=("effort",), shapes_command=True, real=True)
CYCLE = 1e-3  # [s] the robot's control period
# no state for this many robot cycles while commanding = the robot is lost (libfranka itself waits
# about a second). A real FR3 expects a command every millisecond and stops on its own
# (communication_constraints_violation) when too many are missing; a killed franky-sim takes
# ~20 ms to close its TCP connection, so the silence is what tells first
LOSS_CYCLES = 8
CONNECT_TIMEOUT = 5.0  # [s] for the TCP connection to the robot's command port
# [s] for libfranka's handshake, tried in a child process first: pylibfranka's Robot() holds the GIL
# and waits without a timeout for a robot that accepts the connection but does not answer (one
# that another client is controlling: franky-sim then blocks the second client for good)
HANDSHAKE_TIMEOUT = 15.0
# collision thresholds [N m] and [N, N m]: high, so that a skill's intended contact is not a reflex
COLLISION_TORQUE = (100.0, 100.0, 100.0, 100.0, 80.0, 80.0, 80.0)
COLLISION_FORCE = (100.0, 100.0, 100.0, 100.0, 100.0, 100.0)
COMMAND_PORT = 1337  # libfranka's TCP port on the robot


def import_pylibfranka():
    """pylibfranka, or a located RobotError saying how to install it."""
    try:
        import pylibfranka
    except ImportError as exc:
        raise RobotError(f"the Franka plant needs pylibfranka, which is not installed ({exc}); "
                         "pip install motorik[franka]", field="--robot-ip") from None
    return pylibfranka


class FrankaPlant:
    """An FR3 behind pylibfranka, as a `robots.plant.Plant`.

    Parameters
    ----------
    model : RobotModel
        The robot's model (its gravity is subtracted from every command).
    address : str
        The robot's (or franky-sim's) IP address or host name.
    limits : CommandLimits
        What the robot's interface accepts (``command_limits.FR3_LIMITS``).
    dt : float
        The loop's period; must be the robot's 1 ms.
    """

    capabilities = FRANKA_CAPABILITIES

    def __init__(self, model, address: str, limits: CommandLimits, dt: float = CYCLE, loss_cycles: int = LOSS_CYCLES):
        if abs(dt - CYCLE) > 1e-12:
            raise RobotError(f"the Franka runs at {1 / CYCLE:.0f} Hz: dt must be {CYCLE} s, got {dt}", field="dt")
        self.address = str(address)
        self.dt = CYCLE
        self.nv = int(model.nv)
        if self.nv != 7:
            raise RobotError(f"the Franka plant drives 7 joints; robot '{model.name}' has {self.nv}")
        self.limits = limits
        self.tau_max = np.asarray(limits.tau_max, dtype=float)
        self._pin = model.pin_model
        self._data = self._pin.createData()
        self.shaper = TorqueShaper(limits, CYCLE)
        self.applied = np.zeros(self.nv)
        self.sent = np.zeros(self.nv)
        self._q = np.zeros(self.nv)
        self._qd = np.zeros(self.nv)
        self._t = 0.0
        self._time0 = None  # the robot's clock [s] at configure
        self._robot = None
        self._control = None
        self._lib = None
        self._state = None
        self.missed_cycles = 0  # robot cycles that passed without a command from us
        self.cycles = 0  # states read while active
        self.fault = ""
        self.loss_cycles = int(loss_cycles)
        self._last_read = 0.0
        self.read_at = 0.0  # time.perf_counter() when the last state arrived (the loop's statistics)
        self._udp = None  # dups of libfranka's sockets: the state stream and the TCP connection
        self._tcp = None

    # -- lifecycle ------------------------------------------------------------------------
    def configure(self) -> None:
        """Connect, set the collision behaviour, read the first state (raises PlantFault)."""
        lib = self._lib = import_pylibfranka()
        self._reachable()
        self._handshake()
        before = _socket_fds()
        try:
            self._robot = lib.Robot(self.address, lib.RealtimeConfig.kIgnore)
            self._find_sockets(before)
            self._robot.set_collision_behavior(COLLISION_TORQUE, COLLISION_TORQUE, COLLISION_FORCE, COLLISION_FORCE)
            state = self._robot.read_once()
        except (lib.NetworkException, lib.CommandException, lib.FrankaException, RuntimeError) as exc:
            raise PlantFault(f"robot {self.address}: {type(exc).__name__}: {_one_line(exc)}", field="--robot-ip") from None
        self._time0 = state.time.to_sec()
        self._take(state)

    def _find_sockets(self, before: set) -> None:
        for fd in sorted(_socket_fds() - before):
            try:
                sock = socket.socket(fileno=os.dup(fd))
            except OSError:
                continue
            if sock.type == socket.SOCK_DGRAM and self._udp is None:
                self._udp = sock
                continue
            if sock.type == socket.SOCK_STREAM and self._tcp is None:
                try:
                    if sock.getpeername()[1] == COMMAND_PORT:
                        self._tcp = sock
                        continue
                except OSError:
                    pass
            sock.close()
        if self._udp is None:
            raise PlantFault(f"robot {self.address}: libfranka's state socket was not found; cannot watch the "
                             "connection")

    def _reachable(self) -> None:
        """Fail in seconds, with the address named, when nothing listens on the robot's port
        (libfranka would raise too, but after its own, longer timeout)."""
        try:
            with socket.create_connection((self.address, COMMAND_PORT), timeout=CONNECT_TIMEOUT):
                pass
        except OSError as exc:
            raise PlantFault(f"robot {self.address}: cannot connect to port {COMMAND_PORT} ({exc.strerror or exc}); "
                             "is the robot (or franky-sim) running at this address?", field="--robot-ip") from None

    def _handshake(self) -> None:
        """libfranka's connect, once, in a child process bounded by HANDSHAKE_TIMEOUT: a robot
        that never answers is a PlantFault in seconds instead of a process frozen in Robot()."""
        probe = ("import sys, pylibfranka\n"
                 "try:\n"
                 "    pylibfranka.Robot(sys.argv[1], pylibfranka.RealtimeConfig.kIgnore)\n"
                 "except Exception as exc:\n"
                 "    print(type(exc).__name__ + ': ' + ' '.join(str(exc).split()), file=sys.stderr)\n"
                 "    sys.exit(1)\n")
        try:
            done = subprocess.run([sys.executable, "-c", probe, self.address], capture_output=True, text=True,
                                  timeout=HANDSHAKE_TIMEOUT)
        except subprocess.TimeoutExpired:
            raise PlantFault(f"robot {self.address}: accepts connections but did not answer libfranka's handshake in "
                             f"{HANDSHAKE_TIMEOUT:.0f} s; is another client controlling it?", field="--robot-ip") from None
        if done.returncode != 0:
            why = (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[-1]
            raise PlantFault(f"robot {self.address}: libfranka cannot connect: {why}", field="--robot-ip")

    def activate(self) -> None:
        """Start torque control; the first command holds what the robot holds (zero torque
        besides its own gravity compensation), so the rate limit starts from it."""
        lib = self._lib
        try:
            self._control = self._robot.start_torque_control()
        except (lib.NetworkException, lib.CommandException, lib.ControlException, RuntimeError) as exc:
            raise PlantFault(f"robot {self.address}: cannot start torque control: {_one_line(exc)}") from None
        self.shaper.reset(np.zeros(self.nv))
        self._last_read = time.perf_counter()

    def deactivate(self) -> list[str]:
        """End torque control (motion finished); the robot holds with its own controller.
        Never raises: ending is the safe thing whatever state the connection is in (without our
        commands the robot stops by itself); what failed on the way comes back as lines."""
        problems: list[str] = []
        lib = self._lib
        errors = (lib.NetworkException, lib.CommandException, lib.ControlException, RuntimeError) if lib else ()
        control, self._control = self._control, None
        if control is not None and not self.fault:
            try:
                command = lib.Torques([0.0] * self.nv)
                command.motion_finished = True
                control.writeOnce(command)
            except errors as exc:
                problems.append(f"robot {self.address}: ending torque control: {_one_line(exc)}")
        robot, self._robot = self._robot, None
        if robot is not None and not self.fault:
            try:
                robot.stop()
            except errors as exc:
                problems.append(f"robot {self.address}: stop: {_one_line(exc)}")
        for sock in (self._udp, self._tcp):
            if sock is not None:
                sock.close()  # our duplicates only: libfranka's sockets close with its objects
        self._udp = self._tcp = None
        return problems

    # -- waiting for the state ----------------------------------------------------------------
    def _wait_for_state(self) -> None:
        """Until a state is waiting on libfranka's UDP socket (raises PlantFault when the robot
        closed its TCP connection or sent nothing for ``loss_cycles`` cycles since the last)."""
        # the silence counts from the last state, but only while we listen: after a tick of our own
        # that overran (a loaded machine), the robot gets two more cycles from now to be heard
        deadline = max(self._last_read + self.loss_cycles * CYCLE, time.perf_counter() + 2 * CYCLE)
        watch = [self._udp] if self._tcp is None else [self._udp, self._tcp]
        while True:
            remaining = deadline - time.perf_counter()
            ready, _, _ = select.select(watch, (), (), max(0.0, remaining))
            if self._udp in ready:
                return
            if self._tcp is not None and self._tcp in ready:
                try:
                    alive = bool(self._tcp.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT))
                except BlockingIOError:
                    alive = True
                except OSError:
                    alive = False
                if not alive:
                    self._fail(f"robot {self.address}: connection lost: the robot closed its connection "
                               f"({self._silent_cycles()} cycles after its last state)", self._silent_cycles())
                watch = [self._udp]  # a reply waiting for libfranka: only the state stream from here
                continue
            if remaining <= 0 or not ready:
                self._fail(f"robot {self.address}: connection lost: no state for {self._silent_cycles()} cycles "
                           f"({self.loss_cycles} allowed)", self._silent_cycles())

    def _silent_cycles(self) -> int:
        return int((time.perf_counter() - self._last_read) / CYCLE)

    # -- one cycle ------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Robot time [s] of the last state: from zero at the first cycle after `activate` (before
        it, the time since `configure`)."""
        return self._t

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The last state read ``(q, qd)`` (7,), (7,); never blocks (raises before `configure`:
        there is no state of the robot yet, and zeros would be a posture it is not in)."""
        if self._time0 is None and self._robot is None:
            raise PlantFault(f"robot {self.address}: the plant is not configured (configure() reads where the "
                             "robot stands)")
        return self._q.copy(), self._qd.copy()

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """Block until the robot's next state; ``(q, qd)`` (7,), (7,). Raises PlantFault."""
        if self.fault:  # lost for good: every later read says so at once (never a loop spinning on old state)
            raise PlantFault(self.fault)
        control = self._control
        if control is None:
            return self.state()
        lib = self._lib
        before = self._t
        self._wait_for_state()
        try:
            state, duration = control.readOnce()
        except (lib.ControlException, lib.NetworkException, lib.FrankaException, RuntimeError) as exc:
            self._fail(f"robot {self.address}: {type(exc).__name__}: {_one_line(exc)}")
        self._last_read = self.read_at = time.perf_counter()
        self.cycles += 1
        # readOnce reports the robot time since the last read: more than one cycle = cycles missed
        period = int(round(duration.to_sec() / CYCLE)) if self.cycles > 1 else 1
        if period > 1:
            self.missed_cycles += period - 1
        if self.cycles == 1:  # robot time counts from the first commanded cycle, as a simulation's from 0
            self._time0 = state.time.to_sec()
        self._take(state)
        if self._t <= before and self.cycles > 1:
            self._fail(f"robot {self.address}: its clock did not advance ({self._t:.3f} s)")
        return self._q.copy(), self._qd.copy()

    def _take(self, state) -> None:
        self._state = state
        self._q[:] = state.q
        self._qd[:] = state.dq
        self._t = state.time.to_sec() - (self._time0 or 0.0)

    def step(self, u) -> np.ndarray:
        """Send ``u − g(q)`` (7,) [N m], shaped to the FCI's torque and torque-rate limits;
        returns the mask of joints whose command was shaped (raises PlantFault when the robot
        refuses it, RobotError for a non-finite ``u``)."""
        u = np.asarray(u, dtype=float)
        if u.shape != (self.nv,):
            raise RobotError(f"step: u has shape {u.shape}, expected ({self.nv},)")
        if not math.isfinite(float(u @ u)):
            raise RobotError(f"step: torque command contains NaN or inf: {u}")
        g = pin.computeGeneralizedGravity(self._pin, self._data, self._q)
        if self._state is not None:
            # the rate is limited against what the robot last received (its tau_J_d), as libfranka's
            # own limitRate does: after a lost or late command of ours the robot still holds the one
            # before it, and a step from our last *sent* command would reach it as two steps at once
            self.shaper.last[:] = self._state.tau_J_d
        sent = self.shaper.shape(u - g)
        self.sent[:] = sent
        np.add(sent, g, out=self.applied)
        control = self._control
        if control is not None:
            lib = self._lib
            try:
                control.writeOnce(lib.Torques(sent.tolist()))
            except (lib.ControlException, lib.NetworkException, lib.FrankaException, RuntimeError) as exc:
                self._fail(f"robot {self.address}: {type(exc).__name__}: {_one_line(exc)}")
        return self.shaper.mask

    def _fail(self, message: str, cycles: int | None = None):
        self.fault = message
        self._control = None
        raise PlantFault(message, cycles=cycles)

    @property
    def robot_state(self):
        """The last pylibfranka RobotState (tau_J_d: what the robot received)."""
        return self._state


def _socket_fds() -> set[int]:
    """This process's open socket file descriptors."""
    out = set()
    for name in os.listdir("/proc/self/fd"):
        try:
            if os.readlink(f"/proc/self/fd/{name}").startswith("socket:"):
                out.add(int(name))
        except OSError:
            continue
    return out


def _one_line(exc) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
