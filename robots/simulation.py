"""The DART simulation of a robot, built from the same URDF as its Pinocchio model.

Fixed base, gravity ``(0, 0, −9.81)`` m/s², every joint torque-controlled (DART's FORCE
actuators). By default the world is the exact rigid-body model: joint damping, Coulomb
friction and spring stiffness that a URDF may declare are set to zero, so DART's forward
dynamics equal Pinocchio's ABA to round-off. ``joint_damping=True`` keeps the URDF's
damping and friction: an honest, stated model error between plant and controller.

A world may also hold a *scene* (`SceneObject` s: ground, tables, boxes, balls, tools
welded to a link) and wrist force/torque *sensors*; DART then simulates contact (FCL on
primitive shapes, Dantzig LCP with Coulomb friction and restitution). After every step the
contacts are read once (`contacts`: who touches whom, forces), the sensors update, and
object poses are cheap reads (`object_pose`, `object_states`). In a world with a scene the
robot is built with its URDF's collision geometry, so its links collide with the objects
(a reach into a table stops at its surface; self-collision off unless asked;
`robot_collision.py`). Without a scene nothing of this runs and the world is exactly the
robot alone. DART's sleeping of resting bodies is
switched off: a box at rest on a table still reports its weight.
"""
from __future__ import annotations

import math
import threading
from collections import OrderedDict

import numpy as np
import dartpy as dart

from .contacts import ContactReader
from .errors import RobotError
from .plant import DART_CAPABILITIES
from .robot_collision import ignore_immobile_pairs, name_robot_shapes
from .scene import SceneBuilder, SceneObject, isometry, rpy_matrix
from .sensors import ForceTorqueSensor, ForceTorqueSensorSpec
from .urdf_source import UrdfSource

GRAVITY = np.array([0.0, 0.0, -9.81])  # [m/s^2]

# DART's parse of a URDF (meshes read and converted) costs ~7 ms for the Panda with its
# collision meshes, a clone of the parsed skeleton ~0.7 ms: a learning run builds a world per
# rollout. Parsed once per loaded source (`UrdfSource`: a `load_robot` reads its files once),
# kept for the last few sources; the template is never put in a world.
_TEMPLATES: OrderedDict = OrderedDict()  # (id(source), collide) -> (source, skeleton)
_TEMPLATES_KEPT = 8
_templates_lock = threading.Lock()


def _parse_skeleton(source: UrdfSource, collide: bool):
    loader = dart.utils.DartLoader()
    for package, directory in source.package_dirs.items():
        loader.addPackageDirectory(package, directory)
    options = dart.utils.DartLoader.Options()
    options.mDefaultRootJointType = dart.utils.DartLoader.RootJointType.FIXED
    loader.setOptions(options)
    skel = loader.parseSkeletonString(source.collision_xml if collide else source.xml, dart.common.Uri(source.path))
    if skel is None:
        raise RobotError(f"{source.path}: DART could not build a skeleton from this URDF")
    return skel


def robot_skeleton(source: UrdfSource, collide: bool):
    """A new DART skeleton of ``source``'s robot, with its collision geometry when ``collide``:
    a clone of the one parse of that source (the source object is held with its entry, so its
    id names no other source while the entry exists). The clone is the parse's exact copy: a world built from it steps
    bit for bit as one built from a fresh parse (tests/test_robot_skeleton.py)."""
    key = (id(source), bool(collide))
    with _templates_lock:
        hit = _TEMPLATES.get(key)
        if hit is not None:
            _TEMPLATES.move_to_end(key)
            return hit[1].clone()
    template = _parse_skeleton(source, collide)
    with _templates_lock:
        _TEMPLATES[key] = (source, template)
        _TEMPLATES.move_to_end(key)
        while len(_TEMPLATES) > _TEMPLATES_KEPT:
            _TEMPLATES.popitem(last=False)
    return template.clone()


class Simulation:
    """A DART world holding one fixed-base robot: the in-process `Plant` (``robots/plant.py``).

    It resets (``set_state``, ``set_time``), holds a world (objects, sensors, contacts), has
    brakes, and leaves the clock to the loop's pacer: ``read`` returns at once and ``step``
    advances the world by ``dt``. Its lifecycle (configure, activate, deactivate) does nothing.

    Parameters
    ----------
    source : UrdfSource
        The reduced URDF (the same text the Pinocchio model was built from).
    joint_names : list of str
        The model's joint order; DART's DOFs are permuted to it.
    tau_max : ndarray, shape (nv,)
        Torque limits [N m]; ``step`` clamps to them and reports which joints clamped.
    dt : float
        Time step [s].
    joint_damping : bool
        Keep the URDF's joint damping and friction (default: exact model, none).
    scene : sequence of SceneObject
        Objects besides the robot (default none: the robot alone in empty space).
    sensors : sequence of ForceTorqueSensorSpec
        Wrist force/torque sensors on robot links.
    robot_collision : bool
        With a scene: the robot's links collide with its objects (their URDF collision
        geometry; default). False: only attached tools collide (the world before issue 24).
    self_collision : bool
        With a scene and ``robot_collision``: the robot's non-adjacent links (and its tools)
        also collide with each other (default off).
    """

    def __init__(self, source: UrdfSource, joint_names: list[str], tau_max: np.ndarray, dt: float = 1e-3,
                 joint_damping: bool = False, scene=(), sensors=(), robot_collision: bool = True,
                 self_collision: bool = False):
        if not (np.isfinite(dt) and dt > 0):
            raise RobotError(f"simulation time step dt must be positive, got {dt!r}")
        in_scene = bool(scene or sensors)
        collide = in_scene and robot_collision and bool(source.collision_xml)
        skel = robot_skeleton(source, collide)
        self.skeleton = skel
        dofs = {skel.getDof(i).getName(): i for i in range(skel.getNumDofs())}
        missing = [n for n in joint_names if n not in dofs]
        if missing or len(dofs) != len(joint_names):
            raise RobotError(f"{source.path}: DART DOFs {sorted(dofs)} do not match the model joints {joint_names}")
        self._perm = np.array([dofs[n] for n in joint_names])  # model index -> DART dof index
        self._identity = bool(np.all(self._perm == np.arange(len(joint_names))))
        for name in joint_names:
            dof = skel.getDof(dofs[name])
            if not joint_damping:
                dof.setDampingCoefficient(0.0)
                dof.setCoulombFriction(0.0)
            dof.setSpringStiffness(0.0)
        for i in range(skel.getNumJoints()):
            joint = skel.getJoint(i)
            joint.setActuatorType(dart.dynamics.ActuatorType.FORCE)
            # limits are the controller's business; the plant is the unconstrained model
            joint.setLimitEnforcement(False)
        self.world = dart.simulation.World()
        self.world.setGravity(GRAVITY)
        self.world.setTimeStep(dt)
        if in_scene:  # the scene's detector before the robot: its meshes are made FCL objects once, not twice
            self._set_detector()
        self.world.addSkeleton(skel)
        self.dt = float(dt)
        self.nv = len(joint_names)
        self.tau_max = np.asarray(tau_max, dtype=float).copy()
        self.clamp_count = 0  # ticks in which at least one torque was clamped
        # the step path's buffers, allocated once: the clamped command, its DART-ordered copy,
        # the clamp mask (`step` returns this one; the next step overwrites it), -tau_max
        self._u = np.zeros(self.nv)
        self._u_dart = np.zeros(self.nv)
        self._clamped = np.zeros(self.nv, dtype=bool)
        self.objects: dict = {}  # name -> scene.BuiltObject
        self.sensors: dict[str, ForceTorqueSensor] = {}
        self.contacts: ContactReader | None = None
        self.robot_collision = collide
        self.robot_links: dict[str, str] = {}  # robot collision shape node -> link name
        if collide:
            self.robot_links = name_robot_shapes(skel)
            skel.setSelfCollisionCheck(bool(self_collision))
            skel.setAdjacentBodyCheck(False)
        if in_scene:
            self._build_scene(list(scene), list(sensors))

    # -- the scene -----------------------------------------------------------------------
    def _build_scene(self, scene: list, sensors: list) -> None:
        world = self.world
        sleep = world.getDeactivationOptions()  # a copy: set it back
        sleep.mEnabled = False  # resting bodies keep reporting their contact forces
        world.setDeactivationOptions(sleep)
        builder = SceneBuilder(world, self.skeleton)
        for obj in scene:
            builder.add(obj)
        self.objects = builder.objects
        ignore_immobile_pairs(world, self.skeleton, builder.static)
        self._free = [b for b in self.objects.values() if b.spec.free]
        for b in self.objects.values():
            # a primitive free object's joint positions are [rotation vector; world position]
            b.fast = b.spec.free and b.spec.shape not in ("urdf", "sdf", "mesh")
            if b.spec.fixed:
                T = b.body.getWorldTransform()
                b.fixed_pose = (np.array(T.translation()), np.array(T.rotation()))
        # object_states: fixed rows once; free primitives from joint positions; the rest from transforms
        self._states = np.zeros((len(self.objects), 13))
        self._fast_rows, self._moving_rows = [], []
        for i, b in enumerate(self.objects.values()):
            if b.spec.fixed:
                T = b.body.getWorldTransform()
                q = T.quaternion()
                self._states[i, :7] = (*T.translation(), q.x(), q.y(), q.z(), q.w())
            elif b.fast:
                self._fast_rows.append((i, b.skeleton))
            else:
                self._moving_rows.append((i, b.body))
        groups = {}
        for spec in sensors:
            if not isinstance(spec, ForceTorqueSensorSpec):
                raise RobotError(f"sensors must be ForceTorqueSensorSpec instances, got {type(spec).__name__}")
            if spec.name in self.sensors or spec.name in self.objects or spec.name in builder.links:
                raise RobotError(f"sensor '{spec.name}': the name is already taken by a sensor, object or robot link")
            body = builder.links.get(spec.link)
            if body is None:
                raise RobotError(f"sensor '{spec.name}': '{spec.link}' is not a link of the robot; "
                                 f"links: {', '.join(builder.links)}")
            measured = self._subtree_names(body)
            self.sensors[spec.name] = ForceTorqueSensor(spec, body, measured)
            groups[spec.name] = measured
        self.contacts = ContactReader(world, {**self.robot_links, **builder.shape_owner}, groups)
        self._sensor_list = list(self.sensors.values())

    def _set_detector(self) -> None:
        """FCL on primitive shapes (boxes, spheres, cylinders as themselves, not as meshes)."""
        detector = dart.collision.FCLCollisionDetector()
        detector.setPrimitiveShapeType(dart.collision.FCLCollisionDetector.PrimitiveShape.PRIMITIVE)
        self.world.getConstraintSolver().setCollisionDetector(detector)

    def _subtree_names(self, body) -> frozenset[str]:
        """Names of ``body`` and every body below it in the robot's tree (links and tools)."""
        out, stack = set(), [body]
        while stack:
            b = stack.pop()
            out.add(b.getName())
            stack.extend(b.getChildBodyNode(i) for i in range(b.getNumChildBodyNodes()))
        return frozenset(out)

    @property
    def object_names(self) -> list[str]:
        """Scene object names in declaration order."""
        return list(self.objects)

    def _object(self, name: str):
        try:
            return self.objects[name]
        except KeyError:
            raise RobotError(f"no scene object '{name}'; objects: {', '.join(self.objects) or 'none'}") from None

    def object_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) [m] and rotation (3, 3) of object ``name``'s frame."""
        b = self._object(name)
        if b.spec.fixed:
            return b.fixed_pose[0].copy(), b.fixed_pose[1].copy()
        T = b.body.getTransform()  # = getWorldTransform(), without its 2x dearer binding (_world_pose)
        return np.array(T.translation()), np.array(T.rotation())

    def object_position(self, name: str) -> np.ndarray:
        """World position (3,) [m] of object ``name``'s frame (a new array; ~1 us for a free object)."""
        b = self._object(name)
        if b.fast:
            return b.skeleton.getPositions()[3:]
        if b.spec.fixed:
            return b.fixed_pose[0].copy()
        return np.array(b.body.getTransform().translation())  # the world pose (see object_pose)

    def object_velocity(self, name: str) -> np.ndarray:
        """World linear (3,) [m/s] and angular (3,) [rad/s] velocity of the object's frame, (6,)."""
        b = self._object(name).body
        return np.concatenate((b.getLinearVelocity(), b.getAngularVelocity()))

    def object_states(self) -> np.ndarray:
        """Every object's state, (k, 13): position (3,) [m], quaternion (x, y, z, w), linear (3,)
        [m/s] and angular (3,) [rad/s] velocity, world frame, rows in `object_names` order
        (a new array; fixed objects' rows are computed once)."""
        out = self._states.copy()
        sqrt, sin, cos = math.sqrt, math.sin, math.cos
        for i, skel in self._fast_rows:
            x = skel.getPositions().tolist()  # [rotation vector; position]
            w = skel.getVelocities().tolist()  # [angular; linear], world axes (DART 6.20's free joint)
            r0, r1, r2 = x[0], x[1], x[2]
            angle = sqrt(r0 * r0 + r1 * r1 + r2 * r2)
            k = sin(angle / 2) / angle if angle > 1e-12 else 0.5
            out[i] = (x[3], x[4], x[5], r0 * k, r1 * k, r2 * k, cos(angle / 2), w[3], w[4], w[5], w[0], w[1], w[2])
        for i, body in self._moving_rows:  # tools and file objects: from DART's transforms
            # getTransform() with no frame is the world transform; dartpy's getWorldTransform
            # binding costs 2.5x as much (12 us against 4.5, the wipe's sponge on every record)
            T = body.getTransform()
            q = T.quaternion()
            out[i, 0:3] = T.translation()
            out[i, 3:7] = (q.x(), q.y(), q.z(), q.w())
            out[i, 7:10] = body.getLinearVelocity()
            out[i, 10:13] = body.getAngularVelocity()
        return out

    def objects_finite(self) -> bool:
        """Every free object's positions and velocities are finite (no contact explosion)."""
        return not self.non_finite_objects()

    def non_finite_objects(self) -> list[str]:
        """Names of the free objects whose state is not finite (a contact explosion).

        Every tick: one dot product per vector (NaN and inf propagate into it, as into the sum
        it replaces; an entry beyond ~1e154 also reads as non-finite, which no object's state is)."""
        out = []
        for b in self._free if self.objects else ():
            s = b.skeleton
            x, v = s.getPositions(), s.getVelocities()
            if not (math.isfinite(x @ x) and math.isfinite(v @ v)):
                out.append(b.spec.name)
        return out

    def quarantine(self, name: str) -> None:
        """Take an exploded object out of the simulation: back at its declared pose, immobile,
        colliding with nothing, so that its NaNs cannot reach the robot (`reset_scene` undoes it)."""
        b = self._object(name)
        if not b.spec.free:
            raise RobotError(f"quarantine('{name}'): only free objects move and can explode")
        s = b.skeleton
        s.setPositions(b.q0)
        s.setVelocities(np.zeros(s.getNumDofs()))
        s.setMobile(False)
        for body in b.bodies:
            for i in range(body.getNumShapeNodes()):
                node = body.getShapeNode(i)
                if node.hasCollisionAspect():
                    node.getCollisionAspect().setCollidable(False)
        b.quarantined = True

    def set_object_pose(self, name: str, position, rpy=(0.0, 0.0, 0.0), velocity=None) -> None:
        """Put a free object at ``position`` (3,) [m] with orientation ``rpy`` [rad], moving with
        ``velocity`` (6,) [linear m/s; angular rad/s] in the world frame (default at rest)."""
        b = self._object(name)
        if not b.spec.free:
            raise RobotError(f"scene object '{name}' is {'fixed' if b.spec.fixed else 'attached'}; only free objects can be moved")
        p = np.asarray(position, dtype=float)
        r = np.asarray(rpy, dtype=float)
        if p.shape != (3,) or r.shape != (3,) or not (np.isfinite(p).all() and np.isfinite(r).all()):
            raise RobotError(f"set_object_pose('{name}'): position and rpy must be 3 finite numbers each")
        joint = b.body.getParentJoint()
        joint.setPositions(np.array(dart.dynamics.FreeJoint.convertToPositions(isometry(p, rpy_matrix(r)))))
        s = b.skeleton
        s.setVelocities(np.zeros(s.getNumDofs()))
        if velocity is not None:
            v = np.asarray(velocity, dtype=float)
            if v.shape != (6,) or not np.isfinite(v).all():
                raise RobotError(f"set_object_pose('{name}'): velocity must be 6 finite numbers")
            joint.setVelocities(np.concatenate((v[3:], v[:3])))  # DART 6.20's free joint: [angular; linear], world axes

    def reset_scene(self) -> None:
        """Free objects back to their declared poses at rest; sensors re-seeded; contacts forgotten."""
        for b in self._free if self.objects else ():
            b.skeleton.setPositions(b.q0)
            b.skeleton.setVelocities(np.zeros(b.skeleton.getNumDofs()))
            if getattr(b, "quarantined", False):
                b.skeleton.setMobile(True)
                for body in b.bodies:
                    for i in range(body.getNumShapeNodes()):
                        node = body.getShapeNode(i)
                        if node.hasCollisionAspect():
                            node.getCollisionAspect().setCollidable(True)
                b.quarantined = False
        for s in self.sensors.values():
            s.reset()
        if self.contacts is not None:
            self.contacts.clear()

    def penetrations(self, tolerance: float = 1e-3) -> list[tuple[str, str, float]]:
        """Pairs of scene names that interpenetrate deeper than ``tolerance`` [m] in the current
        state, as ``(a, b, depth)`` sorted by name (resting contact, depth ~0, is not listed)."""
        if self.contacts is None:
            return []
        group = self.world.getConstraintSolver().getCollisionGroup()
        option = dart.collision.CollisionOption()
        option.maxNumContacts = 1000
        # the constraint solver's own filter: its self-collision setting and immobile pairs
        option.collisionFilter = self.world.getConstraintSolver().getCollisionOption().collisionFilter
        result = dart.collision.CollisionResult()
        group.collide(option, result)
        owner = self.contacts.owner
        deepest: dict[tuple[str, str], float] = {}
        for i in range(result.getNumContacts()):
            c = result.getContact(i)
            a = owner.get(c.collisionObject1.getShapeFrame().getName(), "")
            b = owner.get(c.collisionObject2.getShapeFrame().getName(), "")
            if a == b:  # shapes of one object (a capsule's parts)
                continue
            key = (a, b) if a < b else (b, a)
            deepest[key] = max(deepest.get(key, 0.0), float(c.penetrationDepth))
        return sorted((a, b, d) for (a, b), d in deepest.items() if d > tolerance)

    @property
    def tau_max(self) -> np.ndarray:
        """Torque limits (nv,) [N m] that `step` clamps to (setting them also sets the lower bound)."""
        return self._tau_max

    @tau_max.setter
    def tau_max(self, value) -> None:
        tau = np.array(value, dtype=float).reshape(self.nv)
        self._tau_max, self._neg_tau = tau, -tau

    @property
    def t(self) -> float:
        """Simulated time [s]."""
        return self.world.getTime()

    def set_time(self, t: float) -> None:
        """Set the simulated time [s] (a re-simulation starting where a logged run started:
        each step adds dt to it, so the same start gives the same times, bit for bit)."""
        t = float(t)
        if not np.isfinite(t):
            raise RobotError(f"set_time: t must be finite, got {t}")
        self.world.setTime(t)

    def _to_dart(self, x: np.ndarray) -> np.ndarray:
        if self._identity:
            return x
        y = np.empty_like(x)
        y[self._perm] = x
        return y

    def _from_dart(self, y: np.ndarray) -> np.ndarray:
        return y if self._identity else y[self._perm]

    def set_state(self, q, qd=None) -> None:
        """Set joint positions ``q`` (nv,) and velocities ``qd`` (nv,) (default zero)."""
        q = np.asarray(q, dtype=float)
        qd = np.zeros(self.nv) if qd is None else np.asarray(qd, dtype=float)
        if q.shape != (self.nv,) or qd.shape != (self.nv,):
            raise RobotError(f"set_state: q {q.shape} and qd {qd.shape} must both be ({self.nv},)")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise RobotError("set_state: q or qd contains NaN or inf")
        self.skeleton.setPositions(self._to_dart(q))
        self.skeleton.setVelocities(self._to_dart(qd))

    # -- the plant protocol (robots/plant.py) --------------------------------------------
    capabilities = DART_CAPABILITIES

    def configure(self) -> None:
        """Nothing to connect: the world exists from the constructor on."""

    def activate(self) -> None:
        """Commands are accepted from the start."""

    def deactivate(self) -> list[str]:
        """Nothing to stop: the world simply is not stepped any more."""
        return []

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """The plant protocol's read: the current ``(q, qd)`` (`state`); never blocks."""
        return self.state()

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Current ``(q, qd)``, each a new array of shape (nv,) (the caller may keep them)."""
        skel = self.skeleton
        if self._identity:  # dartpy hands out a fresh array already: no second copy
            return skel.getPositions(), skel.getVelocities()
        return skel.getPositions()[self._perm], skel.getVelocities()[self._perm]

    def step(self, u) -> np.ndarray:
        """Apply torques ``u`` (nv,) [N m] for one step of ``dt``; returns the clamp mask (nv,).

        Torques beyond ``±tau_max`` are clamped; the returned boolean mask says which
        joints were (a buffer the next step overwrites: copy it to keep it), and
        ``clamp_count`` counts the steps with any clamp. NaN or inf torques are refused
        (RobotError) rather than fed to the integrator: this is the tick's one finite check
        of its command. Allocates nothing on the way (the buffers are the simulation's).
        """
        if not isinstance(u, np.ndarray) or u.dtype != np.float64:
            u = np.asarray(u, dtype=float)
        if u.shape != (self.nv,):
            raise RobotError(f"step: u has shape {u.shape}, expected ({self.nv},)")
        if not math.isfinite(u @ u):  # NaN/inf propagate into the dot product (cheaper than isfinite().all())
            raise RobotError(f"step: torque command contains NaN or inf: {u}")
        v = self._u
        # two ufuncs into the buffer: np.clip's Python wrapper costs more than the clamp itself
        np.maximum(u, self._neg_tau, out=v)
        np.minimum(v, self._tau_max, out=v)
        clamped = self._clamped
        np.not_equal(v, u, out=clamped)
        self._advance(v, np.count_nonzero(clamped))
        return clamped

    def step_clamped(self, v: np.ndarray, n_clamped: int) -> None:
        """`step` for a command its caller has already checked finite and clamped to
        ``±tau_max`` (the tick does both in one compiled call: runtime/loop/tick.py): ``v``
        (nv,) float64 [N m] goes to DART as it is; ``n_clamped`` (how many joints the caller
        clamped) counts in ``clamp_count``. Anything else is the caller's error: use `step`."""
        self._advance(v, n_clamped)

    def _advance(self, v: np.ndarray, n_clamped: int) -> None:
        """Apply the clamped command ``v`` for one step of ``dt``; then the contacts and sensors."""
        if n_clamped:
            self.clamp_count += 1
        if self._identity:
            self.skeleton.setForces(v)
        else:
            self._u_dart[self._perm] = v
            self.skeleton.setForces(self._u_dart)
        self.world.step()
        contacts = self.contacts
        if contacts is not None:
            contacts.update()
            for sensor in self._sensor_list:
                sensor.update(contacts)

    # -- brakes ------------------------------------------------------------------------------
    @property
    def braked(self) -> bool:
        """The robot's joint brakes are closed (`engage_brakes`)."""
        return self._braked

    _braked = False

    def engage_brakes(self) -> None:
        """Close the robot's joint brakes, as a real arm's close on a reflex: every joint stops
        where it is and stays there whatever torque is commanded (DART's LOCKED actuators),
        until `release_brakes`. The last resort when the torques cannot keep the joints inside
        their limits (an unmodelled payload beyond what the motors carry)."""
        self.skeleton.setVelocities(np.zeros(self.nv))
        for i in range(self.skeleton.getNumJoints()):
            joint = self.skeleton.getJoint(i)
            if joint.getNumDofs():
                joint.setActuatorType(dart.dynamics.ActuatorType.LOCKED)
        self._braked = True

    def release_brakes(self) -> None:
        """Open the brakes: the joints are torque-controlled again (a no-op when they are open)."""
        if not self._braked:
            return
        for i in range(self.skeleton.getNumJoints()):
            joint = self.skeleton.getJoint(i)
            if joint.getNumDofs():
                joint.setActuatorType(dart.dynamics.ActuatorType.FORCE)
        self._braked = False

    # dynamics as DART sees them, in the model's joint order (for cross-checks)
    def mass_matrix(self) -> np.ndarray:
        """DART's joint-space inertia at the current state, (nv, nv)."""
        M = np.array(self.skeleton.getMassMatrix())
        return M if self._identity else M[np.ix_(self._perm, self._perm)]

    def nonlinear_effects(self) -> np.ndarray:
        """DART's ``C q̇ + G`` at the current state, (nv,)."""
        return np.array(self._from_dart(self.skeleton.getCoriolisAndGravityForces()))
