"""The one strict TOML table reader every profile and file of tropha uses.

A file is read with :func:`read_document` (a missing or malformed file is a DataError naming it),
``--set FIELD=VALUE`` overrides are applied with :func:`apply_settings`, and the parser takes the
fields it knows from a :class:`Table`, then calls :meth:`Table.done`, which refuses any field it
did not take. Every error names where the value came from: the file and the dotted field
(:class:`~tropha_cli.errors.DataError`), or the ``--set`` option that put it there
(:class:`~tropha_cli.errors.InputError`): a bad value typed on the command line is not a bad file.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tropha_cli.errors import DataError, InputError, TrophaError
from tropha_cli.file_kinds import HEAD_BYTES, other_kind

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

FieldPath = tuple[str, ...]
_REQUIRED: Any = ...  # marks a field without a default
KIND_NAMES = {float: "a number", int: "an integer", str: "a string", bool: "true or false",
              list: "a list", dict: "a table"}  # fmt: skip


@dataclass
class Document:
    """A decoded TOML file, what it is (``rig profile``), and which fields ``--set`` gave."""

    data: dict[str, Any]
    source: str  # the file's path as the user named it, for messages
    what: str = "file"
    hint: str | None = None  # where the format is described
    origins: dict[FieldPath, str] = field(default_factory=dict)  # field -> "--set a.b=v"
    raw: bytes = b""  # the file's bytes (for a hash of what was read)

    def root(self) -> Table:
        """The top-level table."""
        return Table(self.data, self, ())


def read_document(
    path: Path,
    what: str,
    hint: str | None = None,
    missing_hint: str | None = None,
) -> Document:
    """Read and decode a TOML file.

    A file that is not there is a DataError (exit 3, "bad or missing file", as the README's
    table of exit codes says), whether its path came from the command line or from another file.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DataError(
            f"{what} {path} does not exist", hint=missing_hint or "check the path"
        ) from None
    except IsADirectoryError:
        raise DataError(f"{what} {path} is a folder, not a file", hint=missing_hint) from None
    except OSError as err:
        raise DataError(f"cannot read {what} {path}: {err.strerror or err}") from err
    kind = other_kind(raw[:HEAD_BYTES])
    if kind is not None:  # an image, a bank, a camera file ...
        raise DataError(
            f"{path} is {kind}, not a {what}", hint=hint or f"give the {what} (a TOML file)"
        )
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as err:
        raise DataError(
            f"{what} {path} is not UTF-8 text ({err})", hint="save it as UTF-8 TOML"
        ) from err
    except tomllib.TOMLDecodeError as err:
        raise DataError(
            f"{what} {path} is not valid TOML: {err}", hint=hint or "fix the syntax"
        ) from err
    return Document(data, str(path), what, hint, raw=raw)


def document(
    data: Mapping[str, Any], source: str, what: str = "file", hint: str | None = None
) -> Document:
    """A :class:`Document` for data decoded elsewhere (tests, a table inside another file)."""
    return Document(dict(data), str(source), what, hint)


def parse_setting(item: str, option: str = "--set") -> tuple[FieldPath, Any]:
    """``stage.settle_ms=50`` -> (("stage", "settle_ms"), 50); a bare word is a string."""
    key, sep, text = item.partition("=")
    parts = tuple(p.strip() for p in key.split("."))
    if not sep or not all(parts):
        raise InputError(
            f"{option} {item!r} is not FIELD=VALUE", hint=f"e.g. {option} stage.settle_ms=50"
        )
    try:
        value = tomllib.loads(f"v = {text.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = text.strip()  # a bare word: a string, as on a command line
    return parts, value


def apply_setting(data: dict[str, Any], item: str, option: str = "--set") -> FieldPath:
    """Apply ``stage.settle_ms=50`` (a dotted field, a TOML value or a bare string) to ``data``.

    Returns the field path it set. A part of the path that is a value, not a table, is an
    InputError naming the option.
    """
    return _apply(data, item, option)[-1]


def _apply(data: dict[str, Any], item: str, option: str) -> list[FieldPath]:
    """Apply one setting; the paths it set or created (a table made only by ``--set`` is its)."""
    parts, value = parse_setting(item, option)
    table, made = data, []
    for depth, part in enumerate(parts[:-1]):
        if part not in table:
            made.append(parts[: depth + 1])
        nxt = table.setdefault(part, {})
        if not isinstance(nxt, dict):
            where = ".".join(parts[: depth + 1])
            raise InputError(
                f"{option} {item}: '{where}' is a value, not a table",
                hint="name a field inside a table",
            )
        table = nxt
    table[parts[-1]] = value
    return [*made, parts]


def apply_settings(doc: Document, settings: Iterable[str], option: str = "--set") -> Document:
    """Apply command-line overrides to ``doc`` in order, remembering which option set which field."""
    for item in settings:
        for path in _apply(doc.data, item, option):
            doc.origins[path] = f"{option} {item.strip()}"
    return doc


def load_document(
    path: Path,
    what: str,
    settings: Iterable[str] = (),
    hint: str | None = None,
    missing_hint: str | None = None,
) -> Document:
    """Read a profile named on the command line and apply its ``--set`` overrides (a missing
    file is a DataError, exit 3, like any other)."""
    doc = read_document(path, what, hint=hint, missing_hint=missing_hint)
    return apply_settings(doc, settings)


class Table:
    """A TOML table being read: takes fields by name and kind, then refuses leftovers."""

    def __init__(self, data: Any, doc: Document, path: FieldPath) -> None:
        self.doc = doc
        self.path = path
        if not isinstance(data, Mapping):
            raise self.error(None, f"[{self.name or 'top level'}] must be a table, not {data!r}")
        self.data: dict[str, Any] = dict(data)
        self.used: set[str] = set()

    @property
    def name(self) -> str:
        """The dotted name of this table (``stage.axes``); empty at the top level."""
        return ".".join(self.path)

    @property
    def source(self) -> str:
        """The file this table was read from."""
        return self.doc.source

    def field(self, key: str) -> str:
        """The dotted name of a field of this table."""
        return ".".join((*self.path, key))

    def __contains__(self, key: str) -> bool:
        return key in self.data

    def keys(self) -> list[str]:
        """The field names present, in file order."""
        return list(self.data)

    def origin(self, key: str | None = None) -> str | None:
        """The ``--set`` option that gave this field (or the table holding it), if one did."""
        path = (*self.path, key) if key is not None else self.path
        for n in range(len(path), 0, -1):
            found = self.doc.origins.get(path[:n])
            if found is not None:
                return found
        return None

    def error(self, key: str | None, problem: str, hint: str | None = None) -> TrophaError:
        """An error about a field (or this table, with ``key`` None), naming its real source."""
        origin = self.origin(key)
        if origin is not None:
            return InputError(
                f"{origin}: {problem}", hint=hint or f"fix the value given to {origin.split()[0]}"
            )
        return DataError(f"{self.source}: {problem}", hint=hint or self.doc.hint)

    def raw(self, key: str, default: Any = _REQUIRED) -> Any:
        """The value as it is, without a type check (arrays the caller checks itself)."""
        self.used.add(key)
        if key not in self.data:
            if default is _REQUIRED:
                raise self.error(key, f"missing field '{self.field(key)}'")
            return default
        return self.data[key]

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = _REQUIRED) -> Any:
        """A field of the given type(s); an int is taken where a float is wanted, a bool never."""
        self.used.add(key)
        if key not in self.data:
            if default is _REQUIRED:
                raise self.error(key, f"missing field '{self.field(key)}'")
            return default
        value = self.data[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
            names = " or ".join(KIND_NAMES.get(k, k.__name__) for k in kinds)
            raise self.error(key, f"field '{self.field(key)}' must be {names}, not {value!r}")
        return value

    def number(self, key: str, default: Any = _REQUIRED) -> Any:
        """A finite number (int or float); an absent field gives ``default`` as it is."""
        if key not in self.data and default is not _REQUIRED:
            self.used.add(key)
            return default
        value = self.get(key, float)
        if not math.isfinite(value):
            raise self.error(key, f"field '{self.field(key)}' = {value!r} is not a finite number")
        return value

    def positive(self, key: str, default: Any = _REQUIRED, allow_zero: bool = False) -> Any:
        """A finite number > 0 (or >= 0 with ``allow_zero``); absent: ``default``."""
        if key not in self.data and default is not _REQUIRED:
            self.used.add(key)
            return default
        value = self.number(key)
        if value < 0 or (value == 0 and not allow_zero):
            want = ">= 0" if allow_zero else "positive"
            raise self.error(key, f"field '{self.field(key)}' must be {want}, not {value:g}")
        return value

    def optional_positive(self, key: str) -> float | None:
        """A positive number, or None when the field is absent."""
        return self.positive(key, None)  # type: ignore[no-any-return]

    def integer(self, key: str, default: Any = _REQUIRED, minimum: int | None = None) -> Any:
        """An integer, at least ``minimum`` if given; absent: ``default``."""
        if key not in self.data and default is not _REQUIRED:
            self.used.add(key)
            return default
        value = self.get(key, int)
        if minimum is not None and value < minimum:
            raise self.error(
                key, f"field '{self.field(key)}' must be at least {minimum}, not {value}"
            )
        return value

    def table(self, key: str, default: Any = _REQUIRED) -> Table:
        """A sub-table; with a default (``{}``), an absent one reads as empty."""
        self.used.add(key)
        if key not in self.data:
            if default is _REQUIRED:
                raise self.error(key, f"no [{self.field(key)}] table")
            return Table(dict(default), self.doc, (*self.path, key))
        return Table(self.data[key], self.doc, (*self.path, key))

    def rest(self) -> dict[str, Any]:
        """The fields not taken yet, taken as they are (for tables that keep free-form keys)."""
        left = {k: v for k, v in self.data.items() if k not in self.used}
        self.used.update(left)
        return left

    def done(self) -> None:
        """Refuse any field that the parser did not take (a typo must not pass silently)."""
        unknown = [k for k in self.data if k not in self.used]
        if unknown:
            known = ", ".join(sorted(self.used)) or "none"
            raise self.error(
                unknown[0],
                f"unknown field '{self.field(unknown[0])}'",
                hint=f"known fields of [{self.name or 'top level'}]: {known}",
            )
