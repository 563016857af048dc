"""Tick records across the process boundary: packed in the tick with `marshal`, unpacked in the I/O process.

The tick's record is a dataclass (``runtime/loop/record.py``, owned by the loop) that grows
fields. Nothing here names them: the layout is read from the first record's dataclass
fields, so a new field crosses the ring with no change here (and reaches the state JSON
once ``schemas.py`` lists it).

Packing is one C call, ``marshal.dumps(attrgetter(*fields)(record))`` (~1.2 us for a 7-DOF
record, against ~3.6 us for its JSON and ~14 us for pickle; ``bench/bus.py``). Both
processes run the same interpreter, so marshal's format is shared. marshal writes every
object with the buffer protocol as raw bytes: ndarrays (by design: their bytes are the
array) and also numpy scalars (an ``np.float64`` damping, a phase). The unpacker restores
them from the layout: arrays with the dtype of the first record's array, top-level scalars
by the field's annotation, numbers inside tuples and dicts (phases, errors) as float64 of 8
bytes; a field whose first record holds arrays inside a container is sent as lists. A record marshal cannot write (an object field a future record might carry) is
pickled instead, off the fast path, so the tick never fails for its log.

Every packed record also carries the wall clock when the tick handed it over
(``time.time_ns()``, [ns since the epoch], one C call of ~40 ns appended to the tuple): the
unpacked record has it as ``wall_ns`` (the layout's ``stamp``), the state's ``stamp_ns`` and the
ROS 2 header stamps. A record type with its own ``wall_ns`` field keeps it and gets no stamp.
"""
from __future__ import annotations

import dataclasses
import marshal
import operator
import pickle
import struct
import time
from collections import namedtuple
from typing import Any

import numpy as np

from ..errors import WireError

__all__ = ["RecordPacker", "RecordUnpacker", "layout_of"]

_SCALAR_DTYPES = {"float": np.float64, "int": np.int64, "bool": np.bool_}
STAMP = "wall_ns"  # the unpacked record's attribute for the packer's wall-clock stamp [ns since the epoch]


def _holds_array(value) -> bool:
    if isinstance(value, np.ndarray):
        return True
    if isinstance(value, (tuple, list)):
        return any(_holds_array(v) for v in value)
    if isinstance(value, dict):
        return any(_holds_array(v) for v in value.values())
    return False


def _plain(value):
    """Arrays inside containers as lists (marshal would write their bytes, shape and dtype lost)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return type(value)(_plain(v) for v in value)
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def layout_of(record) -> dict:
    """The layout of a dataclass record: field names, annotations, array dtypes, and the
    fields that hold arrays inside containers (``nested``: sent as lists).

    JSON-able: it crosses to the I/O process once, before the first record. It is read from
    the first record, which must show what later ones hold (a field that holds arrays inside a
    dict later but not in the first record would arrive as bytes)."""
    if not dataclasses.is_dataclass(record):
        raise WireError(f"record: expected a dataclass instance (the tick's record), got {type(record).__name__}")
    fields = dataclasses.fields(record)
    arrays, nested = {}, []
    for f in fields:
        value = getattr(record, f.name)
        if isinstance(value, np.ndarray):
            arrays[f.name] = value.dtype.str
        elif _holds_array(value):
            nested.append(f.name)
    names = [f.name for f in fields]
    return {"type": type(record).__name__, "fields": names, "stamp": STAMP if STAMP not in names else None,
            "annotations": {f.name: f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
                            for f in fields},
            "arrays": arrays, "nested": nested}


class RecordPacker:
    """Tick side: ``pack(record) -> (kind, bytes)``; the layout is fixed by the first record.

    Lives inside the tick: :meth:`pack` is one ``marshal.dumps`` of one attrgetter tuple.
    ``type`` is the record class the layout was read from: a caller whose records change class
    (a daemon moving between the robot alone and a skill's world) binds again (`bind`).
    """

    MARSHAL, PICKLE = 0, 1

    __slots__ = ("layout", "type", "_get", "_dumps", "_nested", "_clock")

    def __init__(self, record=None):
        self.layout: dict | None = None
        self.type: type | None = None
        self._get = None
        self._dumps = marshal.dumps
        self._nested: tuple[int, ...] = ()
        self._clock = time.time_ns
        if record is not None:
            self.bind(record)

    def bind(self, record) -> dict:
        self.layout = layout_of(record)
        self.type = type(record)
        names = self.layout["fields"]
        self._get = operator.attrgetter(*names)
        self._nested = tuple(names.index(n) for n in self.layout["nested"])
        self._clock = time.time_ns if self.layout["stamp"] else None  # else the record stamps itself
        return self.layout

    def pack(self, record) -> tuple[int, bytes]:
        values = self._get(record)
        if self._clock is not None:
            values = values + (self._clock(),)
        if self._nested:
            values = list(values)
            for i in self._nested:
                values[i] = _plain(values[i])
        try:
            return self.MARSHAL, self._dumps(values)
        except (ValueError, BufferError):  # an object marshal cannot write, a non-contiguous array
            return self.PICKLE, pickle.dumps(tuple(np.ascontiguousarray(v) if isinstance(v, np.ndarray) else v
                                                   for v in values), protocol=5)


_F64 = struct.Struct("=d").unpack  # native order, as marshal wrote the scalar's buffer (np.frombuffer's reading)
_SCALAR_UNPACK = {np.float64: struct.Struct("=d").unpack, np.int64: struct.Struct("=q").unpack,
                  np.bool_: struct.Struct("=?").unpack}
_LEAVES = (str, float, int, bool, type(None))


def _number(b: bytes):
    """A numpy scalar that marshal wrote as its bytes, inside a container: float64 (8 B) or bool (1 B)."""
    if len(b) == 8:
        return _F64(b)[0]
    if len(b) == 1:
        return bool(b[0])
    return b


def _fix(value):
    """`value` with the numpy scalars inside it restored (`_number`); dispatched on the exact type
    first (the I/O process runs this on every record's phases and errors), subclasses after."""
    t = type(value)
    if t in _LEAVES:
        return value
    if t is tuple:  # the leaves inline: no call for a name or a plain float
        return tuple([v if type(v) in _LEAVES else _fix(v) for v in value]) if value else value
    if t is dict:
        return {k: v if type(v) in _LEAVES else _fix(v) for k, v in value.items()}
    if t is bytes:
        return _number(value)
    if t is list:
        return [_fix(v) for v in value]
    if isinstance(value, bytes):
        return _number(value)
    if isinstance(value, tuple):
        return tuple(_fix(v) for v in value)
    if isinstance(value, list):
        return [_fix(v) for v in value]
    if isinstance(value, dict):
        return {k: _fix(v) for k, v in value.items()}
    return value


class RecordUnpacker:
    """I/O side: ``unpack(kind, payload) -> record`` with the same attribute names as the tick's.

    The result is a named tuple of the layout's fields: arrays are read-only float64 (or the
    first record's dtype) views of copied bytes.
    """

    def __init__(self, layout: dict):
        try:
            names = list(layout["fields"])
            if layout.get("stamp"):
                names.append(str(layout["stamp"]))
            self._arrays = {names.index(n): np.dtype(d) for n, d in layout.get("arrays", {}).items()}
            annotations = layout.get("annotations", {})
        except (KeyError, TypeError, ValueError) as exc:
            raise WireError(f"record layout: {exc!r}; expected {{fields, annotations, arrays}}") from None
        self.fields = names
        self._type = namedtuple(str(layout.get("type", "Record")), names)
        self._scalars = {i: _SCALAR_DTYPES[annotations[n]] for i, n in enumerate(names)
                         if annotations.get(n) in _SCALAR_DTYPES and i not in self._arrays}
        self._array_items = tuple(self._arrays.items())
        self._others = tuple(i for i in range(len(names)) if i not in self._arrays)
        self._make = self._type._make

    def unpack(self, kind: int, payload) -> Any:
        values = list(marshal.loads(payload) if kind == RecordPacker.MARSHAL else pickle.loads(payload))
        if len(values) != len(self.fields):
            raise WireError(f"record: {len(values)} values for {len(self.fields)} fields")
        for i, dtype in self._array_items:
            v = values[i]
            values[i] = np.frombuffer(v, dtype) if isinstance(v, (bytes, bytearray)) else np.asarray(v)
        for i in self._others:
            v = values[i]
            t = type(v)
            if t in _LEAVES:
                continue
            if isinstance(v, bytes):
                dtype = self._scalars.get(i)
                values[i] = _SCALAR_UNPACK[dtype](v)[0] if dtype is not None and len(v) == np.dtype(dtype).itemsize \
                    else _number(v)
            elif isinstance(v, (tuple, list, dict)):
                values[i] = _fix(v)
        return self._make(values)
