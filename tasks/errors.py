"""The one error family of `motorik.tasks`, and source locations.

Every problem with a skill (malformed YAML, a wrong type, an unknown key, a bad guard
expression, a structural defect found by `check`, a frame the robot does not have) is a
`SkillError` whose message starts with ``file:line:col:``. The CLI prints it as one line.
"""
from __future__ import annotations

from motorik.errors import MotorikError

import difflib
from dataclasses import dataclass
from typing import Iterable, Mapping


@dataclass(frozen=True, slots=True)
class Loc:
    """A place in a skill source: file name, 1-based line and column."""

    file: str = "<string>"
    line: int = 1
    col: int = 1

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"

    def shifted(self, dcol: int) -> "Loc":
        """The location `dcol` characters to the right (inside an expression)."""
        return Loc(self.file, self.line, self.col + dcol)


class SkillError(MotorikError):
    """A problem with a skill, located in its source.

    Attributes
    ----------
    loc : Loc or None
        Where the (first) problem is.
    reason : str
        The message without the location prefix.
    problems : list of Problem
        All problems found when the loader could go on after the first one
        (at least the first one itself).
    """

    def __init__(self, reason: str, loc: Loc | None = None, problems: list["Problem"] | None = None):
        self.loc = loc
        self.reason = reason
        self.problems = problems if problems is not None else [Problem("error", reason, loc)]
        text = f"{loc}: {reason}" if loc is not None else reason
        extra = sum(1 for p in self.problems if p.severity == "error") - 1
        if extra > 0:
            text += f" (and {extra} more error{'s' if extra > 1 else ''}; `motorik check` lists all)"
        super().__init__(text, file=loc.file if loc else None, line=loc.line if loc else None,
                         column=loc.col if loc else None)

    @property
    def code(self) -> str:
        """The wire code of the first error (``forbidden`` for a confined path, else ``bad_request``)."""
        first = next((p for p in self.problems if p.severity == "error"), None)
        return (first.code if first is not None else None) or "bad_request"


class InvariantViolation(SkillError):
    """A mode or place invariant failed and no fallback (``on_violation``) was declared."""


@dataclass(frozen=True, slots=True)
class Problem:
    """One finding of the loader or of `check`: severity is "error" or "warning"."""

    severity: str
    message: str
    loc: Loc | None = None
    code: str | None = None  # an error reply's code on the wire (e.g. "forbidden"); None = "bad_request"

    def with_code(self, code: str) -> "Problem":
        return Problem(self.severity, self.message, self.loc, code)

    def __str__(self) -> str:
        where = f"{self.loc}: " if self.loc is not None else ""
        return f"{where}{self.severity}: {self.message}"


def did_you_mean(word: str, candidates: Iterable[str], failed: "Mapping[str, Loc] | None" = None) -> str:
    """A `` (did you mean 'x'?)`` suffix when a close candidate exists, else ``""``.

    `failed` maps names whose own declaration has an error to where: a suggestion among
    them says so (`` (did you mean 'x'? it has its own error at f:3:5)``), so that the user
    is not sent to a name that does not work either."""
    pool = [str(c) for c in candidates]
    if failed:
        pool += [str(f) for f in failed if f not in pool]
    close = difflib.get_close_matches(str(word), pool, n=1, cutoff=0.6)
    if not close:
        return ""
    if failed and close[0] in failed:
        return f" (did you mean '{close[0]}'? it has its own error at {failed[close[0]]})"
    return f" (did you mean '{close[0]}'?)"


def known_names(candidates: Iterable[str], what: str, limit: int = 40) -> str:
    """``"; <what>: a, b, c"``: the names an unknown one could have been, in declaration order
    (the first `limit`, then how many more), or ``"; <what>: none"``; for the end of a message
    after `did_you_mean`."""
    names = [str(c) for c in candidates]
    shown = ", ".join(names[:limit]) + (f", ... ({len(names) - limit} more)" if len(names) > limit else "")
    return f"; {what}: {shown or 'none'}"


def cascade(name: str, loc: "Loc | None") -> SkillError:
    """An error that reports nothing: a use of `name`, whose declaration already failed with
    its own error; raising it stops the use from compiling without a second message."""
    return SkillError(f"'{name}' is broken (reported at its declaration)", loc, problems=[])


class Problems:
    """Collects problems while loading so that one run reports as many as it can."""

    def __init__(self) -> None:
        self.items: list[Problem] = []
        # what the loader declared before it stopped (`loader.Declared`: the names, the scene, the
        # robot), so that a skill with errors still gets its robot checks in the same pass
        self.declared = None

    def error(self, message: str, loc: Loc | None) -> None:
        self.items.append(Problem("error", message, loc))

    def warning(self, message: str, loc: Loc | None) -> None:
        self.items.append(Problem("warning", message, loc))

    def add(self, exc: SkillError) -> None:
        self.items.extend(exc.problems)

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.items if p.severity == "error"]

    def raise_if_errors(self) -> None:
        errs = self.errors
        if errs:
            raise SkillError(errs[0].message, errs[0].loc, problems=list(self.items))
