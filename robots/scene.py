"""Scene objects: what a simulated world holds besides the robot, and how DART builds them.

A `SceneObject` is plain, checked data (a ground, a table, a box, a ball, a tee, a tool
fixed to a robot link); `SceneBuilder` turns a list of them into DART bodies:

* a *free* object gets its own skeleton with a free joint (6 DOF, simulated);
* *fixed* objects (ground, tables, tees) are welded to the world, all in one static
  skeleton, so that DART never checks two immobile bodies against each other;
* an *attached* object (``attach="panda_hand"``, a tool such as a bat or a sponge) is a
  body welded to that robot link inside the robot's skeleton: its mass joins the robot's
  dynamics (`tool_model` gives the controller's Pinocchio model the same inertia).

Poses are ``position`` [m] and ``rpy`` [rad] (roll-pitch-yaw about fixed x, y, z, as in
URDF: ``R = Rz(yaw) Ry(pitch) Rx(roll)``) of the object's frame, in the world or, for an
attached object, in the link's frame. A primitive shape is centred on its frame; a
cylinder or capsule runs along the frame's z axis. A ``plane`` is the half space below its
frame's x-y plane (built as a 40 m x 40 m x 0.2 m slab whose top face lies in that plane).
Inertias assume uniform density (DART's ``computeInertia`` of the shape, or of the bounding
box for a mesh). A capsule collides as a cylinder with two end spheres (DART 6.20's FCL
detector has no capsule). Friction is Coulomb's coefficient [-]; DART combines two touching shapes'
coefficients by their minimum, restitution by their product.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

import numpy as np
import dartpy as dart

from .errors import RobotError

# shape -> number of size values and what they mean
SHAPES: dict[str, tuple[int, str]] = {
    "box": (3, "edge lengths (x, y, z) [m]"),
    "sphere": (1, "radius [m]"),
    "cylinder": (2, "radius and length along z [m]"),
    "capsule": (2, "radius and length of the cylindrical part along z [m]"),
    "plane": (0, "nothing (an unbounded ground)"),
    "mesh": (3, "scale factors (x, y, z) of the mesh file [-]"),
    "urdf": (0, "nothing (sizes, masses and inertias come from the file)"),
    "sdf": (0, "nothing (sizes, masses and inertias come from the file)"),
}
FILE_SHAPES = ("mesh", "urdf", "sdf")
MESH_EXTENSIONS = (".stl", ".obj", ".dae", ".ply", ".off")
PLANE_HALF_EXTENT = 20.0  # [m] half the edge of the slab that stands in for a plane
PLANE_THICKNESS = 0.2  # [m]


def _vec(value, n: int, what: str, name: str) -> tuple[float, ...]:
    try:
        v = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise RobotError(f"scene object '{name}': {what} must be {n} numbers, got {value!r}") from None
    if len(v) != n or not all(math.isfinite(x) for x in v):
        raise RobotError(f"scene object '{name}': {what} must be {n} finite numbers, got {value!r}")
    return v


@dataclass(frozen=True)
class SceneObject:
    """One object of a scene (checked on construction; RobotError naming the object and field).

    Attributes
    ----------
    name : str
        Unique in the world (also against the robot's link names); contacts and forces are
        reported under it.
    shape : str
        One of `SHAPES`.
    size : tuple of float
        As `SHAPES` says for the shape.
    mass : float
        [kg] > 0 for a free or attached object; ignored for a fixed one and for files
        (a URDF/SDF brings its own inertias).
    position, rpy : 3-tuples
        Pose [m], [rad] in the world (or in the ``attach`` link's frame).
    friction : float
        Coulomb coefficient >= 0.
    restitution : float
        In [0, 1].
    fixed : bool or None
        Welded to the world; default: True for a plane, else False.
    attach : str
        Robot link to weld the object to (a tool); "" for none.
    file : str
        Mesh, URDF or SDF path (shapes ``mesh``/``urdf``/``sdf``).
    color : 4-tuple
        RGBA in [0, 1], for viewers.
    """

    name: str
    shape: str
    size: tuple = ()
    mass: float = 1.0
    position: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    friction: float = 1.0
    restitution: float = 0.0
    fixed: bool | None = None
    attach: str = ""
    file: str = ""
    color: tuple = (0.6, 0.6, 0.6, 1.0)

    def __post_init__(self):
        name = self.name
        if not isinstance(name, str) or not name or "/" in name:
            raise RobotError(f"scene object name must be a non-empty string without '/', got {name!r}")
        if self.shape not in SHAPES:
            raise RobotError(f"scene object '{name}': unknown shape {self.shape!r}; shapes: {', '.join(SHAPES)}")
        n, meaning = SHAPES[self.shape]
        size = (1.0, 1.0, 1.0) if (self.shape == "mesh" and not self.size) else self.size
        size = _vec(size, n, f"size ({meaning})", name)
        if any(s <= 0 for s in size):
            raise RobotError(f"scene object '{name}': size must be positive ({meaning}), got {size}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "position", _vec(self.position, 3, "position [m]", name))
        object.__setattr__(self, "rpy", _vec(self.rpy, 3, "rpy [rad]", name))
        object.__setattr__(self, "color", _vec(self.color, 4, "color (RGBA)", name))
        fixed = (self.shape == "plane") if self.fixed is None else bool(self.fixed)
        object.__setattr__(self, "fixed", fixed)
        if self.shape == "plane" and not fixed:
            raise RobotError(f"scene object '{name}': a plane cannot move (fixed must be true)")
        if fixed and self.attach:
            raise RobotError(f"scene object '{name}': an attached object is moved by its link; it cannot also be fixed")
        if not (isinstance(self.mass, (int, float)) and math.isfinite(self.mass)):
            raise RobotError(f"scene object '{name}': mass must be a finite number [kg], got {self.mass!r}")
        if self.mass < 0 or (self.mass == 0 and not fixed and self.shape not in ("urdf", "sdf")):
            raise RobotError(f"scene object '{name}': mass must be > 0 kg for an object that moves, got {self.mass}")
        if not (math.isfinite(self.friction) and self.friction >= 0):
            raise RobotError(f"scene object '{name}': friction must be >= 0, got {self.friction}")
        if not (math.isfinite(self.restitution) and 0 <= self.restitution <= 1):
            raise RobotError(f"scene object '{name}': restitution must be in [0, 1], got {self.restitution}")
        if self.shape in FILE_SHAPES:
            if not self.file:
                raise RobotError(f"scene object '{name}': shape '{self.shape}' needs a file")
            if not os.path.isfile(self.file):
                raise RobotError(f"scene object '{name}': file '{self.file}' does not exist or is not a file")
            if self.attach:
                raise RobotError(f"scene object '{name}': only primitive shapes can be attached to a link (a tool)")
        elif self.file:
            raise RobotError(f"scene object '{name}': a '{self.shape}' takes no file")

    @property
    def free(self) -> bool:
        """Simulated with its own 6 DOF (neither fixed nor attached)."""
        return not self.fixed and not self.attach


def rpy_matrix(rpy) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` (3, 3) for ``rpy = (roll, pitch, yaw)`` [rad] (URDF)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def isometry(position, rotation) -> dart.math.Isometry3:
    """A DART transform from a position (3,) [m] and a rotation matrix (3, 3)."""
    T = dart.math.Isometry3()
    T.set_rotation(np.asarray(rotation, dtype=float))
    T.set_translation(np.asarray(position, dtype=float))
    return T


def primitive_shape(obj: SceneObject):
    """The DART shape of a primitive object (box, sphere, cylinder, capsule; a plane's slab)."""
    s = obj.size
    if obj.shape == "box":
        return dart.dynamics.BoxShape(list(s))
    if obj.shape == "sphere":
        return dart.dynamics.SphereShape(s[0])
    if obj.shape == "cylinder":
        return dart.dynamics.CylinderShape(s[0], s[1])
    if obj.shape == "capsule":
        return dart.dynamics.CapsuleShape(s[0], s[1])
    if obj.shape == "plane":
        e = 2 * PLANE_HALF_EXTENT
        return dart.dynamics.BoxShape([e, e, PLANE_THICKNESS])
    raise RobotError(f"scene object '{obj.name}': '{obj.shape}' is not a primitive shape")  # pragma: no cover


def object_inertia(obj: SceneObject, shape=None) -> tuple[float, np.ndarray]:
    """``(mass [kg], rotational inertia (3, 3) [kg m²] about the object's frame)``, uniform density.

    A mesh uses the inertia of its bounding box (about the box centre, taken as the frame).
    """
    shape = shape if shape is not None else primitive_shape(obj)
    if obj.shape == "mesh":
        lo, hi = _mesh_bounds(shape)
        shape = dart.dynamics.BoxShape(list(np.maximum(hi - lo, 1e-6)))
    return float(obj.mass), np.array(shape.computeInertia(obj.mass))


def _mesh_bounds(shape) -> tuple[np.ndarray, np.ndarray]:
    box = shape.getBoundingBox()
    return np.array(box.getMin()), np.array(box.getMax())


def _mesh_urdf(obj: SceneObject) -> str:
    """A one-link URDF holding the mesh as visual and collision geometry (DART loads meshes via URDF)."""
    scale = " ".join(repr(s) for s in obj.size)
    geom = f"<geometry><mesh filename={quoteattr(os.path.abspath(obj.file))} scale=\"{scale}\"/></geometry>"
    m = max(obj.mass, 1e-9)
    return (f"<robot name={quoteattr(obj.name)}><link name={quoteattr(obj.name)}>"
            f"<inertial><mass value=\"{m!r}\"/><inertia ixx=\"1e-6\" iyy=\"1e-6\" izz=\"1e-6\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/>"
            f"</inertial><visual>{geom}</visual><collision>{geom}</collision></link></robot>")


@dataclass
class BuiltObject:
    """An object in a DART world: its spec, its root body and, when free, its skeleton."""

    spec: SceneObject
    body: object  # dart.dynamics.BodyNode (the root body of a file object)
    skeleton: object  # dart.dynamics.Skeleton it lives in
    bodies: list = field(default_factory=list)  # every body node of the object
    q0: np.ndarray | None = None  # initial free-joint positions (6,) of a free object
    fast: bool = False  # a primitive free object: pose straight from its joint positions
    fixed_pose: tuple | None = None  # (position, rotation) of a fixed object, read once
    quarantined: bool = False  # taken out after a contact explosion (Simulation.quarantine)


class SceneBuilder:
    """Adds `SceneObject` s to a DART world that already holds the robot skeleton.

    Every shape node of an object is named ``"<object>"`` or ``"<object>/<link>/<i>"`` so
    that a contact maps back to its object by name alone (`shape_owner`).
    """

    def __init__(self, world, robot_skeleton):
        self.world = world
        self.robot = robot_skeleton
        self.links = {robot_skeleton.getBodyNode(i).getName(): robot_skeleton.getBodyNode(i)
                      for i in range(robot_skeleton.getNumBodyNodes())}
        self.static = None
        self.objects: dict[str, BuiltObject] = {}
        self.shape_owner: dict[str, str] = {}  # shape node name -> object name

    def add(self, obj: SceneObject) -> BuiltObject:
        if not isinstance(obj, SceneObject):
            raise RobotError(f"scene objects must be SceneObject instances, got {type(obj).__name__}")
        if obj.name in self.objects:
            raise RobotError(f"scene object '{obj.name}' is declared twice")
        if obj.name in self.links:
            raise RobotError(f"scene object '{obj.name}' has the name of a robot link; choose another")
        if obj.attach and obj.attach not in self.links:
            raise RobotError(f"scene object '{obj.name}': attach link '{obj.attach}' is not a link of the robot; "
                             f"links: {', '.join(self.links)}")
        if obj.shape in ("urdf", "sdf", "mesh"):
            built = self._add_file(obj)
        else:
            built = self._add_primitive(obj)
        self.objects[obj.name] = built
        return built

    # -- primitives ----------------------------------------------------------------------
    def _static_skeleton(self):
        if self.static is None:
            self.static = dart.dynamics.Skeleton("scene/static")
            self.world.addSkeleton(self.static)
        return self.static

    def _pose(self, obj: SceneObject) -> dart.math.Isometry3:
        return isometry(obj.position, rpy_matrix(obj.rpy))

    def _add_primitive(self, obj: SceneObject) -> BuiltObject:
        shape = primitive_shape(obj)
        if obj.free:
            skel = dart.dynamics.Skeleton(obj.name)
            joint, body = skel.createFreeJointAndBodyNodePair()
        elif obj.fixed:
            skel = self._static_skeleton()
            joint, body = skel.createWeldJointAndBodyNodePair()
            joint.setTransformFromParentBodyNode(self._pose(obj))
        else:
            skel = self.robot
            joint, body = skel.createWeldJointAndBodyNodePair(self.links[obj.attach])
            joint.setTransformFromParentBodyNode(self._pose(obj))
        joint.setName(f"{obj.name}/joint")
        body.setName(obj.name)
        mass, inertia = object_inertia(obj, shape)
        if obj.fixed:
            mass, inertia = 1.0, np.eye(3)  # immobile: any valid inertia
        body.setInertia(dart.dynamics.Inertia(mass, [0.0, 0.0, 0.0], inertia))
        if obj.shape == "capsule":
            # FCL (DART 6.20) cannot collide a CapsuleShape: a cylinder and two end spheres
            r, length = obj.size
            self._shape_node(body, dart.dynamics.CylinderShape(r, length), obj, obj.name)
            for i, z in enumerate((length / 2, -length / 2)):
                node = self._shape_node(body, dart.dynamics.SphereShape(r), obj, f"{obj.name}/end{i}")
                node.setRelativeTranslation([0.0, 0.0, z])
        else:
            self._shape_node(body, shape, obj, obj.name)
        built = BuiltObject(obj, body, skel, [body])
        if obj.free:
            self.world.addSkeleton(skel)
            built.q0 = np.array(dart.dynamics.FreeJoint.convertToPositions(self._pose(obj)))
            skel.setPositions(built.q0)
        return built

    def _shape_node(self, body, shape, obj: SceneObject, name: str):
        node = body.createShapeNode(shape)
        node.setName(name)
        if obj.shape == "plane":  # the slab's top face is the plane: its centre lies below the frame
            node.setRelativeTranslation([0.0, 0.0, -PLANE_THICKNESS / 2])
        node.createVisualAspect().setRGBA(list(obj.color))
        node.createCollisionAspect()
        dyn = node.createDynamicsAspect()
        dyn.setFrictionCoeff(obj.friction)
        dyn.setRestitutionCoeff(obj.restitution)
        self.shape_owner[name] = obj.name
        return node

    # -- files -------------------------------------------------------------------------------
    def _add_file(self, obj: SceneObject) -> BuiltObject:
        skel = self._load_file(obj)
        skel.setName(obj.name)
        bodies = [skel.getBodyNode(i) for i in range(skel.getNumBodyNodes())]
        for b in bodies:
            link = b.getName()
            nodes = [b.getShapeNode(i) for i in range(b.getNumShapeNodes())]
            for i, node in enumerate(nodes):
                label = obj.name if (len(bodies) == 1 and len(nodes) == 1) else f"{obj.name}/{link}/{i}"
                node.setName(label)
                dyn = node.getDynamicsAspect() if node.hasDynamicsAspect() else node.createDynamicsAspect()
                dyn.setFrictionCoeff(obj.friction)
                dyn.setRestitutionCoeff(obj.restitution)
                self.shape_owner[label] = obj.name
        if len(bodies) == 1:
            bodies[0].setName(obj.name)
        root = bodies[0]
        if obj.shape == "mesh":
            # the mesh's inertia: its bounding box at uniform density, about the frame
            nodes = [root.getShapeNode(i) for i in range(root.getNumShapeNodes())]
            if not nodes:
                raise RobotError(f"scene object '{obj.name}': mesh file '{obj.file}' has no geometry DART can read")
            mass, inertia = object_inertia(obj, nodes[0].getShape())
            if mass > 0 and not obj.fixed:
                root.setInertia(dart.dynamics.Inertia(mass, [0.0, 0.0, 0.0], inertia))
        built = BuiltObject(obj, root, skel, bodies)
        joint = root.getParentJoint()
        if obj.fixed:
            joint.setTransformFromParentBodyNode(self._pose(obj))
        else:
            joint.setPositions(np.array(dart.dynamics.FreeJoint.convertToPositions(self._pose(obj))))
            built.q0 = np.array(skel.getPositions())
        self.world.addSkeleton(skel)
        return built

    def _load_file(self, obj: SceneObject):
        root_type = dart.utils.DartLoader.RootJointType.FIXED if obj.fixed else dart.utils.DartLoader.RootJointType.FLOATING
        if obj.shape == "sdf":
            options = dart.utils.SdfParser.Options()
            options.mDefaultRootJointType = (dart.utils.SdfParser.RootJointType.FIXED if obj.fixed
                                             else dart.utils.SdfParser.RootJointType.FLOATING)
            skel = dart.utils.SdfParser.readSkeleton(dart.common.Uri(os.path.abspath(obj.file)), options)
        else:
            loader = dart.utils.DartLoader()
            options = dart.utils.DartLoader.Options()
            options.mDefaultRootJointType = root_type
            loader.setOptions(options)
            if obj.shape == "mesh":
                skel = loader.parseSkeletonString(_mesh_urdf(obj), dart.common.Uri(os.path.abspath(obj.file)))
            else:
                skel = loader.parseSkeleton(dart.common.Uri(os.path.abspath(obj.file)))
        if skel is None or skel.getNumBodyNodes() == 0:
            raise RobotError(f"scene object '{obj.name}': DART could not read {obj.shape} file '{obj.file}'")
        return skel
