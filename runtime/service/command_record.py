"""What a daemon command did to a running log's runtime, as ``command`` events in that log.

The daemon changes a running skill only at the loop's safe point between two ticks. Each
change it applies while a run's log is open is written to the log's events channel as an
event of kind ``command`` whose message is JSON::

    {"tick": k, "t": t, "verb": "set", "body": {"primitive": "reach", "param": "g", "value": [..]}}

``tick`` is the number of ticks of this log before the change took effect (so it acts on
tick ``k``, 0-based), ``t`` [s] the simulated time of that tick, ``body`` the *resolved*
change (a load's skill source text, never a path; a set's value as a float list). So
``replay --resim`` can apply the same changes before the same ticks (`service.resim`).

A message longer than `PART_CHARS` (a hot-swap load of a long skill: the source is bounded
by ``tasks.input_limits.SKILL_CHARS``) is split into numbered parts, each well inside the
I/O ring's event text limit (``io.handoff.MAX_EVENT_TEXT``); `CommandReader` joins them.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

from ..io.errors import WireError

__all__ = ["COMMAND_KIND", "PART_CHARS", "REPLAYED_VERBS", "Command", "command_messages", "CommandReader"]

COMMAND_KIND = "command"
PART_CHARS = 4096  # [characters] of one event message; MAX_EVENT_TEXT (16 Ki) cuts longer ones
# what --resim knows how to apply; a logged verb outside this set is refused, never skipped
REPLAYED_VERBS = ("set", "pause", "resume", "event", "load", "hold")


@dataclass(frozen=True)
class Command:
    """One applied command: before tick ``tick`` of the log (0-based), at simulated time ``t`` [s]."""

    tick: int
    t: float
    verb: str
    body: dict


def command_messages(tick: int, t: float, verb: str, body: dict) -> list[str]:
    """The event message(s) of one applied command (one unless it is longer than `PART_CHARS`)."""
    text = json.dumps({"tick": int(tick), "t": float(t), "verb": str(verb), "body": body}, allow_nan=False)
    if len(text) <= PART_CHARS:
        return [text]
    room = PART_CHARS - 128  # the part's own fields
    pieces = [text[i:i + room] for i in range(0, len(text), room)]
    return [json.dumps({"tick": int(tick), "verb": str(verb), "part": i, "parts": len(pieces), "text": p})
            for i, p in enumerate(pieces)]


class CommandReader:
    """Parses the ``command`` events of one log, in log order, into `Command` s.

    Every problem raises WireError naming the log, the event's time and what was wrong: a
    message that is not JSON, a missing or mistyped field, a part out of order, a verb that
    `--resim` does not know (`REPLAYED_VERBS`), ticks that go back."""

    def __init__(self, where: str):
        self.where = where
        self.commands: list[Command] = []
        self._parts: list[str] = []
        self._parts_of: tuple | None = None  # (tick, verb, parts) of the message being joined

    def _fail(self, t, what: str):
        raise WireError(f"{self.where}: command event at t={t!r} s: {what}", field="events")

    def add(self, t_event, message: str) -> None:
        try:
            doc = json.loads(message)
        except ValueError as exc:
            self._fail(t_event, f"message is not JSON ({exc})")
        if not isinstance(doc, dict):
            self._fail(t_event, f"message is a JSON {type(doc).__name__}, expected an object")
        if "part" in doc:
            self._add_part(t_event, doc)
            return
        if self._parts_of is not None:
            self._fail(t_event, f"a whole command inside the parts of a {self._parts_of[1]!r} command")
        self._add_doc(t_event, doc)

    def _add_part(self, t_event, doc: dict) -> None:
        key = (doc.get("tick"), doc.get("verb"), doc.get("parts"))
        part = doc.get("part")
        if not isinstance(doc.get("text"), str) or not isinstance(part, int) or not isinstance(key[2], int):
            self._fail(t_event, "a command part needs integer 'part' and 'parts' and a string 'text'")
        if part == 0:
            if self._parts_of is not None:
                self._fail(t_event, "a new command began before the last one's parts were all read")
            self._parts_of, self._parts = key, []
        elif self._parts_of != key or part != len(self._parts):
            self._fail(t_event, f"command part {part} of {key[2]} out of order")
        self._parts.append(doc["text"])
        if len(self._parts) == key[2]:
            text, self._parts_of, self._parts = "".join(self._parts), None, []
            try:
                whole = json.loads(text)
            except ValueError as exc:
                self._fail(t_event, f"the joined parts are not JSON ({exc})")
            if not isinstance(whole, dict):
                self._fail(t_event, "the joined parts are not a JSON object")
            self._add_doc(t_event, whole)

    def _add_doc(self, t_event, doc: dict) -> None:
        tick, t, verb, body = doc.get("tick"), doc.get("t"), doc.get("verb"), doc.get("body")
        if not isinstance(tick, int) or isinstance(tick, bool) or tick < 0:
            self._fail(t_event, f"field 'tick': expected a tick index >= 0, got {tick!r}")
        if not isinstance(t, (int, float)) or isinstance(t, bool):
            self._fail(t_event, f"field 't': expected a time [s], got {t!r}")
        if verb not in REPLAYED_VERBS:
            self._fail(t_event, f"field 'verb': {verb!r} is not a command --resim can apply; "
                                f"it knows {', '.join(REPLAYED_VERBS)}")
        if not isinstance(body, dict):
            self._fail(t_event, f"field 'body': expected an object, got {type(body).__name__}")
        if self.commands and tick < self.commands[-1].tick:
            self._fail(t_event, f"tick {tick} comes after tick {self.commands[-1].tick}")
        self.commands.append(Command(tick, float(t), verb, body))

    def finish(self) -> list[Command]:
        if self._parts_of is not None:
            raise WireError(f"{self.where}: the log ends inside the parts of a {self._parts_of[1]!r} command "
                            f"(part {len(self._parts)} of {self._parts_of[2]})", field="events")
        return self.commands
