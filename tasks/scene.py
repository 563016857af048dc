"""The ``scene:`` section: the world a skill acts in, parsed and checked into plain data.

A skill declares its objects and sensors inline or names a scene file holding the same
mapping (``scene: tball.scene.yaml``, relative to the skill file)::

    scene:
      objects:
        ground: {shape: plane}
        tee:    {shape: cylinder, radius: 0.012, length: 0.30, position: [0.55, 0.0, 0.15], fixed: true}
        ball:   {shape: sphere, radius: 0.035, mass: 0.145, position: [0.55, 0.0, 0.335], restitution: 0.6}
        bat:    {shape: cylinder, radius: 0.025, length: 0.5, mass: 0.3, attach: panda_hand, position: [0, 0, 0.3]}
        table:  {file: table.urdf, position: [0.6, 0.0, 0.0], fixed: true}
      sensors:
        hand:   {link: panda_hand, noise_force: 0.2, noise_torque: 0.01, seed: 0}

Everything that can be checked without a physics engine is checked here, with
``file:line:col``: unknown keys and shapes, the sizes each shape needs, masses (> 0 for an
object that moves), friction >= 0, restitution in [0, 1], files that do not exist, names
used twice. What needs the robot and DART (attach links and sensor links the robot lacks,
a file DART cannot read, objects that start interpenetrating) is checked by the runtime when
it builds the world, located at the object with the `ObjectSpec.loc` / ``locs`` kept here.

The result is plain data (`SceneSpec`); the runtime hands its fields to ``motorik.robots``
(``SceneObject`` and ``ForceTorqueSensorSpec`` take the same field names), since ``tasks``
never imports the robot layer.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

from . import input_limits
from . import value_limits as VL
from .errors import Loc, Problems, SkillError, did_you_mean
from .paths import UNCONFINED, SkillPaths
from .schema import check_map
from .yamlsrc import Y, parse_yaml, type_name

__all__ = ["SHAPES", "ObjectSpec", "SensorSpec", "SceneSpec", "build_scene"]

# shape -> the size keys it needs (and nothing else of radius/length/size/scale)
SHAPES: dict[str, tuple[str, ...]] = {
    "box": ("size",),
    "sphere": ("radius",),
    "cylinder": ("radius", "length"),
    "capsule": ("radius", "length"),
    "plane": (),
    "mesh": (),  # optional scale
    "urdf": (),
    "sdf": (),
}
FILE_SHAPES = {".urdf": "urdf", ".sdf": "sdf", ".stl": "mesh", ".obj": "mesh", ".dae": "mesh", ".ply": "mesh",
               ".off": "mesh"}
_SIZE_KEYS = ("size", "radius", "length", "scale")


@dataclass(frozen=True)
class ObjectSpec:
    """One scene object, checked (field meanings as ``motorik.robots.SceneObject``).

    ``size``: box (x, y, z), sphere (radius,), cylinder/capsule (radius, length), mesh
    scale (sx, sy, sz), else (). ``file``: absolute path. ``loc``: where the object is
    declared; ``locs``: field -> where its value is written.
    """

    name: str
    shape: str
    size: tuple = ()
    mass: float = 0.0
    position: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    friction: float = 1.0
    restitution: float = 0.0
    fixed: bool = False
    attach: str = ""
    file: str = ""
    color: tuple = (0.6, 0.6, 0.6, 1.0)
    loc: Loc = field(default_factory=Loc)
    locs: dict = field(default_factory=dict)

    @property
    def moves(self) -> bool:
        """Simulated freely (neither fixed nor attached)."""
        return not self.fixed and not self.attach


@dataclass(frozen=True)
class SensorSpec:
    """A wrist force/torque sensor on a robot link (fields as ``motorik.robots.ForceTorqueSensorSpec``)."""

    name: str
    link: str
    noise_force: float = 0.0
    noise_torque: float = 0.0
    seed: int = 0
    loc: Loc = field(default_factory=Loc)
    locs: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SceneSpec:
    """A skill's world: its objects and sensors, in declaration order.

    ``file``: where it was declared (the skill, or the scene file it names).
    """

    objects: tuple[ObjectSpec, ...] = ()
    sensors: tuple[SensorSpec, ...] = ()
    file: str = ""
    loc: Loc = field(default_factory=Loc)

    @property
    def names(self) -> dict[str, str]:
        """Every name of the scene -> ``"object"`` or ``"sensor"``."""
        out = {o.name: "object" for o in self.objects}
        out.update({s.name: "sensor" for s in self.sensors})
        return out

    def object(self, name: str) -> ObjectSpec:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)

    def find(self, name: str) -> ObjectSpec | SensorSpec | None:
        """The object or sensor of that name, or None."""
        for item in (*self.objects, *self.sensors):
            if item.name == name:
                return item
        return None


def _num(n: Y) -> bool:
    return isinstance(n.v, (int, float)) and not isinstance(n.v, bool) and math.isfinite(n.v)


def _vector(node: Y, n: int, what: str, P: Problems, positive: bool = False) -> tuple | None:
    if not (isinstance(node.v, list) and len(node.v) == n and all(_num(i) for i in node.v)):
        P.error(f"{what} must be a list of {n} numbers, got {type_name(node.v)}"
                + (f" of length {len(node.v)}" if isinstance(node.v, list) else ""), node.loc)
        return None
    v = tuple(float(i.v) for i in node.v)
    if positive and any(x <= 0 for x in v):
        P.error(f"{what} must be positive, got {list(v)}", node.loc)
        return None
    return v


def _positive(node: Y, what: str, P: Problems) -> float | None:
    if not _num(node) or node.v <= 0:
        P.error(f"{what} must be a positive number, got {node.v!r}", node.loc)
        return None
    return float(node.v)


def build_scene(node: Y | None, P: Problems, base_dir: str, paths: SkillPaths = UNCONFINED) -> SceneSpec | None:
    """The ``scene:`` value (a mapping, or the name of a scene file) -> `SceneSpec`; problems go to `P`.

    Every file the scene names (the scene file, meshes, URDF/SDF objects) goes through `paths`
    (`tasks.paths`: confined to the skill directories when the daemon loads the skill).
    Returns None when there is no scene or it has errors (reported in `P`).
    """
    if node is None:
        return None
    file = node.loc.file
    if isinstance(node.v, str):
        try:
            path = paths.resolve(node.v, base_dir, what="scene file", loc=node.loc)
        except SkillError as exc:
            P.add(exc)
            return None
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            why = exc.strerror if isinstance(exc, OSError) else ("not UTF-8 text" if isinstance(exc, UnicodeDecodeError)
                                                                 else "not a file name")
            P.error(f"scene file '{node.v}' cannot be read: {why}", node.loc)
            return None
        try:
            node = parse_yaml(text, path)
        except SkillError as exc:
            P.add(exc)
            return None
        file, base_dir = path, os.path.dirname(os.path.abspath(path))
    if not check_map(node, "scene", "scene", P):
        return None
    n_errors = len(P.errors)
    objects: list[ObjectSpec] = []
    sensors: list[SensorSpec] = []
    names: dict[str, Loc] = {}
    count = 0
    for section, builder, out in (("objects", _object, objects), ("sensors", _sensor, sensors)):
        block = node.v.get(section)
        if block is None:
            continue
        if not isinstance(block.v, dict):
            P.error(f"scene: '{section}' must be a mapping of names to entries, got {type_name(block.v)}", block.loc)
            continue
        count += len(block.v)
        if count > input_limits.SCENE_OBJECTS:
            P.error(f"scene: {count} objects and sensors, more than {input_limits.SCENE_OBJECTS} "
                    f"({input_limits.named('SCENE_OBJECTS')})", block.loc)
            return None
        for name, v in block.v.items():
            loc = block.kloc.get(name, block.loc)
            if not name.isidentifier():
                P.error(f"scene name '{name}' must be an identifier (letters, digits, _)", loc)
                continue
            if name in names:
                P.error(f"scene name '{name}' used twice (first at line {names[name].line})", loc)
                continue
            names[name] = loc
            item = builder(name, v, loc, P, base_dir, paths)
            if item is not None:
                out.append(item)
    mesh_bytes = sum(_size(o.file) for o in objects if o.shape == "mesh" and o.file)
    if mesh_bytes > input_limits.SCENE_MESH_BYTES:
        P.error(f"scene: its mesh files have {mesh_bytes} bytes together, more than {input_limits.SCENE_MESH_BYTES} "
                f"({input_limits.named('SCENE_MESH_BYTES')})", node.loc)
    if not objects and not sensors and len(P.errors) == n_errors:
        P.error("scene: declares no objects and no sensors", node.loc)
    if len(P.errors) > n_errors:
        return None
    return SceneSpec(tuple(objects), tuple(sensors), file, node.loc)


def _size(path: str) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return 0  # gone since it was checked: the world's build names it


def _object(name: str, node: Y, loc: Loc, P: Problems, base_dir: str, paths: SkillPaths = UNCONFINED) -> ObjectSpec | None:
    what = f"scene object '{name}'"
    if not check_map(node, "object", what, P):
        return None
    v = node.v
    n_errors = len(P.errors)
    locs = {k: n.loc for k, n in v.items()}
    # the shape: given, or from the file's extension
    if "shape" in v:
        shape = v["shape"].v
        if shape not in SHAPES:
            P.error(f"{what}: unknown shape '{shape}'{did_you_mean(shape, SHAPES)}; shapes: {', '.join(SHAPES)}",
                    v["shape"].loc)
            return None
    elif "file" in v:
        ext = os.path.splitext(v["file"].v)[1].lower()
        shape = FILE_SHAPES.get(ext)
        if shape is None:
            P.error(f"{what}: cannot tell the kind of file '{v['file'].v}' from its extension; expected one of "
                    f"{', '.join(FILE_SHAPES)} (or give shape: mesh|urdf|sdf)", v["file"].loc)
            return None
    else:
        P.error(f"{what}: give a 'shape' ({', '.join(SHAPES)}) or a 'file' (mesh, URDF or SDF)", loc)
        return None
    needs = SHAPES[shape]
    for k in _SIZE_KEYS:
        if k in v and k not in needs and not (shape == "mesh" and k == "scale"):
            P.error(f"{what}: a {shape} takes no '{k}'" + (f" (it needs {', '.join(needs)})" if needs else ""),
                    node.kloc.get(k, v[k].loc))
    for k in needs:
        if k not in v:
            P.error(f"{what}: a {shape} needs '{k}' ({_SIZE_DOC[k]})", loc)
    size: tuple = ()
    if shape == "box" and "size" in v:
        size = _vector(v["size"], 3, f"{what}: size (x, y, z) [m]", P, positive=True) or ()
    elif shape == "sphere" and "radius" in v:
        r = _positive(v["radius"], f"{what}: radius [m]", P)
        size = (r,) if r else ()
    elif shape in ("cylinder", "capsule") and "radius" in v and "length" in v:
        r = _positive(v["radius"], f"{what}: radius [m]", P)
        h = _positive(v["length"], f"{what}: length [m]", P)
        size = (r, h) if (r and h) else ()
    elif shape == "mesh":
        size = _vector(v["scale"], 3, f"{what}: scale", P, positive=True) if "scale" in v else (1.0, 1.0, 1.0)
    # the file
    path = ""
    if shape in ("mesh", "urdf", "sdf"):
        if "file" not in v:
            P.error(f"{what}: a {shape} needs 'file'", loc)
        else:
            rel = v["file"].v
            try:
                path = paths.resolve(rel, base_dir, what=f"{what}: file", loc=v["file"].loc) if isinstance(rel, str) else ""
            except SkillError as exc:
                P.add(exc)
                path = ""
            if not isinstance(rel, str):
                P.error(f"{what}: file: expected a file name", v["file"].loc)
            elif not path:
                pass  # reported: not found, or forbidden
            elif not os.access(path, os.R_OK) or os.path.getsize(path) == 0:
                P.error(f"{what}: file '{rel}' cannot be read or is empty", v["file"].loc)
            elif shape == "mesh" and os.path.getsize(path) > input_limits.MESH_BYTES:
                P.error(f"{what}: mesh file '{rel}' has {os.path.getsize(path)} bytes, more than "
                        f"{input_limits.MESH_BYTES} ({input_limits.named('MESH_BYTES')})", v["file"].loc)
    elif "file" in v:
        P.error(f"{what}: a {shape} takes no 'file'", v["file"].loc)
    # motion: fixed / attached / free
    fixed = bool(v["fixed"].v) if "fixed" in v else shape == "plane"
    attach = v["attach"].v if "attach" in v else ""
    if shape == "plane" and not fixed:
        P.error(f"{what}: a plane cannot move (drop 'fixed: false')", v["fixed"].loc)
    if fixed and attach:
        P.error(f"{what}: an attached object moves with its link; it cannot also be fixed", v["attach"].loc)
    if attach and shape in ("mesh", "urdf", "sdf"):
        P.error(f"{what}: only primitive shapes can be attached to a link (a tool)", v["attach"].loc)
    # mass
    mass = 0.0
    if "mass" in v:
        m = v["mass"]
        if shape in ("urdf", "sdf", "plane"):
            P.error(f"{what}: a {shape} takes no 'mass'"
                    + (" (the file declares its masses)" if shape != "plane" else ""), m.loc)
        elif not _num(m) or not 0 <= m.v <= VL.OBJECT_MASS_MAX:
            P.error(f"{what}: mass must be a number {VL.within(None, 'OBJECT_MASS_MAX', 'kg')}, got {m.v!r}", m.loc)
        elif m.v == 0 and not fixed:
            P.error(f"{what}: mass must be > 0 kg for an object that moves (or make it fixed: true)", m.loc)
        else:
            mass = float(m.v)
    elif not fixed and shape not in ("urdf", "sdf", "plane"):
        P.error(f"{what}: missing 'mass' [kg] (needed for an object that moves; or make it fixed: true)", loc)
    friction, restitution = 1.0, 0.0
    if "friction" in v:
        if _num(v["friction"]) and v["friction"].v >= 0:
            friction = float(v["friction"].v)
        else:
            P.error(f"{what}: friction must be a number >= 0, got {v['friction'].v!r}", v["friction"].loc)
    if "restitution" in v:
        if _num(v["restitution"]) and 0 <= v["restitution"].v <= 1:
            restitution = float(v["restitution"].v)
        else:
            P.error(f"{what}: restitution must be a number in [0, 1], got {v['restitution'].v!r}", v["restitution"].loc)
    position = _vector(v["position"], 3, f"{what}: position [m]", P) if "position" in v else (0.0, 0.0, 0.0)
    rpy = _vector(v["rpy"], 3, f"{what}: rpy [rad]", P) if "rpy" in v else (0.0, 0.0, 0.0)
    color = (0.6, 0.6, 0.6, 1.0)
    if "color" in v:
        n = 4 if isinstance(v["color"].v, list) and len(v["color"].v) == 4 else 3
        c = _vector(v["color"], n, f"{what}: color (r, g, b[, a] in [0, 1])", P)
        if c is not None and not all(0 <= x <= 1 for x in c):
            P.error(f"{what}: color components must be in [0, 1], got {list(c)}", v["color"].loc)
        elif c is not None:
            color = c if len(c) == 4 else (*c, 1.0)
    if len(P.errors) > n_errors:
        return None
    return ObjectSpec(name, shape, size, mass, position or (0.0, 0.0, 0.0), rpy or (0.0, 0.0, 0.0), friction,
                      restitution, fixed, attach, path, color, loc, locs)


_SIZE_DOC = {"size": "edge lengths [x, y, z] in m", "radius": "m", "length": "m, along the object's z axis"}


def _sensor(name: str, node: Y, loc: Loc, P: Problems, base_dir: str, paths: SkillPaths = UNCONFINED) -> SensorSpec | None:
    what = f"sensor '{name}'"
    if not check_map(node, "sensor", what, P):
        return None
    v = node.v
    if "link" not in v:
        return None  # reported by check_map (required)
    locs = {k: n.loc for k, n in v.items()}
    nf = float(v["noise_force"].v) if "noise_force" in v else 0.0
    nt = float(v["noise_torque"].v) if "noise_torque" in v else 0.0
    seed = int(v["seed"].v) if "seed" in v else 0
    return SensorSpec(name, v["link"].v, nf, nt, seed, loc, locs)
