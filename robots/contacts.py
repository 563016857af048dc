"""The contacts of the last DART step, by scene name: who touches whom, and with which force.

DART's constraint solver stores, in every contact of the world's last collision result,
the contact force it applied over the step (normal and friction, world frame, [N]) to the
body of ``collisionObject1``; the body of ``collisionObject2`` receives its opposite. Each
shape node of a scene is named after its object (`SceneBuilder`), so a contact maps back
to object names without walking the body tree.

`ContactReader.update` runs once after each step (a few microseconds per contact point);
afterwards `pairs`, `force`, `torque` and `wrench_on` are cheap reads.
"""
from __future__ import annotations

import numpy as np

_NONE = frozenset()


class ContactReader:
    """Contacts of a world, read after each step.

    Parameters
    ----------
    world : dart.simulation.World
    shape_owner : dict str -> str
        Shape node name -> object (or robot-tool) name.
    groups : dict str -> frozenset of str
        Extra names standing for a set of objects (a wrist sensor stands for the hand and
        the tools beyond it): a contact of any member is also one of the group.

    Attributes
    ----------
    pairs : frozenset
        The sorted name pairs ``(a, b)`` in contact after the last step, plus every single
        name in contact (groups included), e.g. ``{("ball", "tee"), "ball", "tee"}``.
    count : int
        Contact points of the last step.
    """

    def __init__(self, world, shape_owner: dict[str, str], groups: dict[str, frozenset[str]] | None = None):
        self.world = world
        self.owner = dict(shape_owner)
        # collision object (its Python wrapper, kept alive here so pybind hands back the same
        # one for the same C++ object) -> name: a dict hit instead of two calls and a string per contact
        self._by_object: dict = {}
        self.groups = {g: frozenset(m) for g, m in (groups or {}).items()}
        self._member_of: dict[str, tuple[str, ...]] = {}
        for g, members in self.groups.items():
            for m in members:
                self._member_of[m] = (*self._member_of.get(m, ()), g)
        self.pairs: frozenset = _NONE
        self.count = 0
        # per contact point (Python lists: a few points per step are cheaper as floats than as arrays)
        self.names1: list[str] = []  # the name the force acts on
        self.names2: list[str] = []  # the name that receives its opposite
        self.points: list[list[float]] = []  # [m] world
        self.forces: list[list[float]] = []  # [N] world, on names1[i]

    def clear(self) -> None:
        """Forget the last step's contacts (after a reset of the world)."""
        self.pairs, self.count = _NONE, 0
        self.names1, self.names2, self.points, self.forces = [], [], [], []

    def update(self) -> None:
        """Read the world's last collision result (call once after each step)."""
        result = self.world.getLastCollisionResult()
        n = result.getNumContacts()
        if n == 0:
            if self.count:
                self.clear()
            return
        name_of = self._name_of
        names1, names2, points, forces = [], [], [], []
        pairs = set()
        for i in range(n):
            c = result.getContact(i)
            a = name_of(c.collisionObject1)
            b = name_of(c.collisionObject2)
            names1.append(a)
            names2.append(b)
            points.append(c.point.tolist())
            forces.append(c.force.tolist())
            pairs.add((a, b) if a < b else (b, a))
        singles = set()
        for a, b in list(pairs):
            singles.add(a)
            singles.add(b)
            ga, gb = self._member_of.get(a, ()), self._member_of.get(b, ())
            for g in ga:  # a group is in contact with what its members touch (not with itself)
                if g != b and b not in self.groups[g]:
                    pairs.add((g, b) if g < b else (b, g))
                    singles.add(g)
            for g in gb:
                if g != a and a not in self.groups[g]:
                    pairs.add((g, a) if g < a else (a, g))
                    singles.add(g)
        self.pairs = frozenset(pairs | singles)
        self.names1, self.names2, self.points, self.forces, self.count = names1, names2, points, forces, n

    def _name_of(self, obj) -> str:
        name = self._by_object.get(obj)
        if name is None:
            name = self.owner.get(obj.getShapeFrame().getName(), "")
            if len(self._by_object) < 4096:  # bounded, should the bindings ever hand out fresh wrappers
                self._by_object[obj] = name
        return name

    def touching(self, a: str, b: str | None = None) -> bool:
        """Whether ``a`` touches ``b`` (or anything, when ``b`` is None) after the last step."""
        if b is None:
            return a in self.pairs
        return ((a, b) if a < b else (b, a)) in self.pairs

    def wrench_on(self, names, about) -> np.ndarray:
        """Total contact wrench ``[F; τ]`` (6,) [N, N m] the rest of the world exerts on the set
        ``names``, world axes, torque about the point ``about`` (3,) [m].

        Contacts between two members of ``names`` cancel and are left out.
        """
        out = np.zeros(6)
        if not self.count:
            return out
        names = names if isinstance(names, (set, frozenset)) else frozenset(names)
        px, py, pz = float(about[0]), float(about[1]), float(about[2])
        fx = fy = fz = tx = ty = tz = 0.0
        for n1, n2, (x, y, z), (f0, f1, f2) in zip(self.names1, self.names2, self.points, self.forces):
            sign = (n1 in names) - (n2 in names)  # contacts inside the set cancel
            if not sign:
                continue
            f0, f1, f2 = sign * f0, sign * f1, sign * f2
            rx, ry, rz = x - px, y - py, z - pz
            fx += f0
            fy += f1
            fz += f2
            tx += ry * f2 - rz * f1
            ty += rz * f0 - rx * f2
            tz += rx * f1 - ry * f0
        out[:] = (fx, fy, fz, tx, ty, tz)
        return out
        f = self.forces * sign[:, None]  # (k, 3) on the set; contacts inside the set have sign 0
        r = self.points - np.asarray(about, dtype=float)
        out[:3] = f.sum(axis=0)
        # sum of r x f without np.cross (slow for small arrays)
        out[3] = (r[:, 1] * f[:, 2] - r[:, 2] * f[:, 1]).sum()
        out[4] = (r[:, 2] * f[:, 0] - r[:, 0] * f[:, 2]).sum()
        out[5] = (r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0]).sum()
        return out
