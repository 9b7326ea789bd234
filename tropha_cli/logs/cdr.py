"""ROS 2 CDR encoding of message dicts, through rosbags' type store (its public API).

``logs/messages.py`` builds messages as plain dicts of their fields; rosbags serialises its own
message classes, generated from the same ``.msg`` definitions the log stores as its schemas
(``logs/schemas.py``). ``CdrEncoder`` registers each definition, turns a dict into the class
(numeric arrays as numpy arrays, as rosbags wants them) and serialises it. The bytes are
standard CDR (little endian, with its encapsulation header): any ROS 2 reader decodes them.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import Any, cast

import numpy as np

# rosbags' names of the primitive types, as numpy dtypes (a numeric array is a numpy array)
_DTYPES = {
    "bool": np.bool_, "byte": np.uint8, "octet": np.uint8, "char": np.uint8, "uint8": np.uint8,
    "int8": np.int8, "int16": np.int16, "uint16": np.uint16, "int32": np.int32,
    "uint32": np.uint32, "int64": np.int64, "uint64": np.uint64, "float32": np.float32,
    "float64": np.float64,
}  # fmt: skip


class CdrEncoder:
    """Encodes message dicts of registered ``ros2msg`` definitions as CDR.

    Every encoder of the process shares one rosbags type store while the definitions it is
    given agree with the store's (every log tropha writes defines the same types): rosbags
    generates and runs Python code for each type it registers and for each serialiser on its
    first use, about 300 such compilations per log when each log had a store of its own. That
    was a third of a simulated trial's time, and a Ctrl-C that landed in one ended the
    process by the SIGINT itself (exit -2, not 130: the interpreter marks an interrupt that
    leaves code run from a string as unhandled, even when it is caught further up). An
    encoder given a definition the shared store has otherwise gets a store of its own.
    """

    def __init__(self) -> None:
        self._store = _shared_store()
        self._registered: list[tuple[str, str]] = []

    def register(self, name: str, text: str) -> None:
        """Add a type from its ``.msg`` definition (with its dependencies' after ``MSG:`` lines,
        as MCAP stores it); ValueError when the text does not define it."""
        from rosbags.typesys import TypesysError

        if self._store is _SHARED["store"]:
            with _SHARED_LOCK:
                known = _SHARED["texts"].get(name)
                try:
                    if known is None:  # new to the store (one the store has is not parsed again)
                        self._store.register(_parsed(name, text))
                        _SHARED["texts"][name] = text
                    shared = known in (None, text)
                except TypesysError:  # a dependency the shared store defines otherwise
                    shared = False
            if not shared:  # a store of its own, with what this encoder registered so far
                self._store = _new_store()
                for known_name, known_text in self._registered:
                    self._store.register(_parsed(known_name, known_text))
        if self._store is not _SHARED["store"]:
            self._store.register(_parsed(name, text))
        self._registered.append((name, text))

    def encode(self, name: str, message: Mapping[str, Any]) -> bytes:
        """The CDR bytes of ``message`` (a dict of every field of ``name``); TypeError, KeyError
        or ValueError naming what does not fit."""
        return bytes(self._store.serialize_cdr(self._build(name, message), name))

    def _build(self, name: str, value: Mapping[str, Any]) -> Any:
        from rosbags.interfaces import Nodetype

        _, fields = self._store.fielddefs[name]
        kwargs = {}
        for field, (kind, desc) in fields:
            desc = cast(Any, desc)  # its shape follows from kind (rosbags' Nodetype)
            if field not in value:
                raise KeyError(f"{name} has no {field!r} field given")
            given = value[field]
            if kind == Nodetype.NAME:
                kwargs[field] = self._build(desc, given)
            elif kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                kwargs[field] = self._sequence(desc[0], given)
            else:
                kwargs[field] = given
        return self._store.types[name](**kwargs)

    def _sequence(self, item: tuple[Any, Any], given: Any) -> Any:
        from rosbags.interfaces import Nodetype

        kind, desc = item
        if kind == Nodetype.NAME:
            return [self._build(desc, x) for x in given]
        if kind == Nodetype.BASE and desc[0] in _DTYPES:
            dtype = _DTYPES[desc[0]]
            if isinstance(given, (bytes, bytearray, memoryview)):
                return np.frombuffer(given, dtype=dtype)
            return np.asarray(given, dtype=dtype)
        return list(given)  # strings


def _parsed(name: str, text: str) -> Any:
    """rosbags' types of a ``.msg`` definition; ValueError when it does not define ``name``."""
    from rosbags.typesys import get_types_from_msg

    try:
        types = get_types_from_msg(text, name)
    except Exception as err:  # the rosbags parser's own errors
        raise ValueError(f"the schema text of {name} does not parse: {err}") from err
    if name not in types:
        raise ValueError(f"the schema text of {name} does not define {name}")
    return types


def _new_store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.EMPTY)  # only the types the logs define


_SHARED: dict[str, Any] = {"store": None, "texts": {}}  # the store, and each name's definition
_SHARED_LOCK = threading.Lock()


def _shared_store() -> Any:
    with _SHARED_LOCK:
        if _SHARED["store"] is None:
            _SHARED["store"] = _new_store()
        return _SHARED["store"]
