"""A claim of the proposal, the ordering we test, and what the data say.

Each study's ``claims(out)`` reads the CSVs of its last run and returns :class:`Claim`
objects; ``python -m lab.learners report`` writes them into REPORT.md and the
tests (reduced runs) assert their ``holds``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Claim", "LEVEL"]

LEVEL = 0.05  # one-sided significance level of every test


@dataclass
class Claim:
    """One tested statement.

    figure : "Fig. 3.5 (LQG)" etc.
    proposal : what the proposal says, in its words where it has them.
    statement : the ordering we test (what the data could refute).
    measured : the numbers, with their spread.
    test : the test and its p-value (or "closed form"/"every seed").
    holds : the statement holds at :data:`LEVEL` (or exactly).
    verdict : "reproduced", "refuted" or "partly" -- of the proposal's claim, given the test.
    """

    figure: str
    proposal: str
    statement: str
    measured: str
    test: str
    holds: bool
    verdict: str
    notes: list = field(default_factory=list)

    def line(self) -> str:
        return f"[{self.verdict}] {self.figure}: {self.statement} -- {self.measured}; {self.test}"
