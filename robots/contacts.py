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
        self.count = 0
        # per contact point of the last step: the names, read at once (a sensor's set and the
        # pairs need them); the points and forces are converted when first read (only the
        # contacts a sensor feels need them: the 4 box-on-table points of tumble_box cost 30 us
        # a step when every one was converted)
        self.names1: list[str] = []  # the name the force acts on
        self.names2: list[str] = []  # the name that receives its opposite
        self._contacts: list = []  # dart Contact of each point (valid until the next step)
        self._points: list | None = []
        self._forces: list | None = []
        self._pairs: frozenset | None = _NONE

    def clear(self) -> None:
        """Forget the last step's contacts (after a reset of the world)."""
        self.count = 0
        self.names1, self.names2, self._contacts = [], [], []
        self._points, self._forces, self._pairs = [], [], _NONE

    def update(self) -> None:
        """Read the world's last collision result (call once after each step)."""
        result = self.world.getLastCollisionResult()
        n = result.getNumContacts()
        if n == 0:
            if self.count:
                self.clear()
            return
        name_of = self._name_of
        contacts = [result.getContact(i) for i in range(n)]
        self.names1 = [name_of(c.collisionObject1) for c in contacts]
        self.names2 = [name_of(c.collisionObject2) for c in contacts]
        self._contacts = contacts
        self._points = self._forces = self._pairs = None
        self.count = n

    @property
    def points(self) -> list[list[float]]:
        """[m] world, per contact point of the last step."""
        if self._points is None:
            self._points = [c.point.tolist() for c in self._contacts]
        return self._points

    @property
    def forces(self) -> list[list[float]]:
        """[N] world, on ``names1[i]``, per contact point of the last step."""
        if self._forces is None:
            self._forces = [c.force.tolist() for c in self._contacts]
        return self._forces

    @property
    def pairs(self) -> frozenset:
        """See the class docstring (made when first read after a step)."""
        if self._pairs is None:
            self._pairs = self._make_pairs()
        return self._pairs

    def _make_pairs(self) -> frozenset:
        pairs = set()
        for a, b in zip(self.names1, self.names2):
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
        return frozenset(pairs | singles)

    def involves(self, names) -> bool:
        """Whether a contact of the last step acts on the set ``names`` from outside it (one
        with a member on exactly one side); `wrench_on` is zero when none does."""
        for n1, n2 in zip(self.names1, self.names2):
            if (n1 in names) != (n2 in names):
                return True
        return False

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

    def wrench_on(self, names, about, out: np.ndarray | None = None) -> np.ndarray:
        """Total contact wrench ``[F; τ]`` (6,) [N, N m] the rest of the world exerts on the set
        ``names``, world axes, torque about the point ``about`` (3,) [m]; written into ``out``
        (6,) when given (a sensor's buffer), else into a new array.

        Contacts between two members of ``names`` cancel and are left out.
        """
        if out is None:
            out = np.zeros(6)
        if not self.count:
            out.fill(0.0)
            return out
        names = names if isinstance(names, (set, frozenset)) else frozenset(names)
        px, py, pz = float(about[0]), float(about[1]), float(about[2])
        fx = fy = fz = tx = ty = tz = 0.0
        points, forces = self._points, self._forces  # None: not converted yet (only what is used is)
        for i, (n1, n2) in enumerate(zip(self.names1, self.names2)):
            sign = (n1 in names) - (n2 in names)  # contacts inside the set cancel
            if not sign:
                continue
            c = self._contacts[i] if points is None or forces is None else None
            x, y, z = points[i] if points is not None else c.point.tolist()
            f0, f1, f2 = forces[i] if forces is not None else c.force.tolist()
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
