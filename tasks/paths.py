"""Every path a skill names goes through here: `SkillPaths.resolve`.

A skill names files (``file: stroke.json``), directories (``library: lib``) and, later,
scenes and meshes, relative to the skill file. Loaded on one's own machine (``motorik run``,
``check``) a skill may name any file its user can read: that is the default
(``SkillPaths(None)``, unconfined). A skill that arrives from the wire (the daemon's
``cmd/load``) is confined to the skill directories the daemon was given
(``SkillPaths(roots)``):

1. the path is joined to the skill's directory and normalised *lexically* (``..`` and
   ``.`` removed, ``~`` not expanded), and must lie inside a root: so resolving it never
   walks through a directory outside the roots (no oracle on what exists elsewhere);
2. symlinks are then resolved (``realpath``) and the result must still lie inside a root;
3. it must be an existing regular file (or a directory, for a library).

Any failure of 1-3 is the same `SkillError` with code ``forbidden`` and the same words,
whatever the reason: a caller learns nothing about files outside the roots (nor whether a
name inside them is missing, a directory or a dangling link). Problems with a file's
*contents* are reported without echoing them (`content_error`).
"""
from __future__ import annotations

import os
from typing import Iterable

from .errors import Loc, SkillError

__all__ = ["SkillPaths", "FORBIDDEN", "UNCONFINED"]

FORBIDDEN = "forbidden"


def _inside(path: str, roots: Iterable[str]) -> bool:
    return any(path == r or path.startswith(r.rstrip(os.sep) + os.sep) for r in roots)


class SkillPaths:
    """The resolver of the paths one skill names.

    Parameters
    ----------
    roots : iterable of path, or None
        The directories every path must resolve inside (symlinks resolved), or None for no
        confinement (a skill loaded by its own user).
    """

    def __init__(self, roots: Iterable[str | os.PathLike] | None = None):
        given = None if roots is None else [os.fspath(r) for r in roots]
        self.roots = None if given is None else tuple(os.path.realpath(r) for r in given)
        # as written (a root may sit behind a symlink itself): for the lexical test of rule 1
        self._lexical = None if given is None else tuple(os.path.normpath(os.path.abspath(r)) for r in given)

    @property
    def confined(self) -> bool:
        return self.roots is not None

    def forbidden(self, what: str, raw: str, kind: str, loc: Loc | None) -> SkillError:
        """The one error for a path that is outside the roots, missing, or of the wrong kind."""
        exc = SkillError(f"{what} {raw!r} is forbidden: a skill loaded here may only name an existing {kind} "
                         "inside the skill directories it is served from", loc)
        exc.problems[0] = exc.problems[0].with_code(FORBIDDEN)
        return exc

    def resolve(self, raw: str, base_dir: str, *, what: str, loc: Loc | None, kind: str = "file") -> str:
        """The real path of ``raw`` (a file, or a directory when ``kind == "directory"``).

        `what` starts the message (e.g. ``"primitive 'f': primitive file"``).
        Unconfined: ``~`` is expanded, the path joined to `base_dir`, and it must exist
        (else a located "not found"). Confined: the rules of the module docstring.

        Raises
        ------
        SkillError
            Located at `loc`; code ``forbidden`` when confined.
        """
        want_dir = kind == "directory"
        if self.roots is None:
            path = os.path.join(base_dir, os.path.expanduser(raw))
            if not (os.path.isdir(path) if want_dir else os.path.isfile(path)):
                raise SkillError(f"{what} {raw!r} not found (looked in {base_dir})", loc)
            return path
        if not isinstance(raw, str) or not raw or "\0" in raw:
            raise self.forbidden(what, str(raw), kind, loc)
        lexical = os.path.normpath(os.path.join(os.path.abspath(base_dir), raw))
        if not (_inside(lexical, self._lexical) or _inside(lexical, self.roots)):
            raise self.forbidden(what, raw, kind, loc)
        real = os.path.realpath(lexical)
        if not _inside(real, self.roots) or not (os.path.isdir(real) if want_dir else os.path.isfile(real)):
            raise self.forbidden(what, raw, kind, loc)
        return real

    def content_error(self, what: str, raw: str, detail: str, loc: Loc | None) -> SkillError:
        """A file that resolved but cannot be used: confined, only that it is not valid."""
        if self.roots is None:
            return SkillError(f"{what}: {detail}", loc)
        return SkillError(f"{what}: {raw!r} is not a valid motorik primitive file (run `motorik check` on the "
                          "robot for the details)", loc)


UNCONFINED = SkillPaths(None)
