"""The layout of every result file, declared once: a frozen dataclass per file that writes, reads and describes it.

A result file is a :class:`Record`: its fields, in order, are the file's keys (the field's name, unless
:func:`entry` gives another), and their type hints say what each key holds: a nested record, a JSON
array (``tuple[X, ...]``, or ``tuple[X, Y]`` of fixed length), an object keyed by name
(``dict[str, X]``), ``X | None``, or plain JSON (``float``, ``int``, ``bool``, ``str``, ``Path``, a bare
``dict``). The one declaration gives

- :meth:`Record.to_dict` / :meth:`Record.to_json`: the file's content (the same bytes as it has always had),
- :meth:`Record.from_dict` / :meth:`Record.from_json`: the file read back into the record (``from_json(r.to_json())
  == r``), each value checked against its declared type (a file given as an input, ``--indices refractive.json``,
  is a :class:`~checkvalve.errors.DatasetError` naming the key when it has another shape),
- :meth:`Record.json_schema`: its JSON Schema; the files ``<name>.schema.json`` beside this module are written
  by ``python -m checkvalve.schemas`` (one per result file of a stage, and ``stage.json``) and checked against
  the files a report writes.

Every file is strict JSON (RFC 8259: no NaN, no infinity): a number that is undefined is written as null
(:func:`dumps`), and a file holding a bare ``NaN`` is not read.

A result computed here that keeps more than its file (arrays, the data it was fitted to) is a
:class:`Recorded`: its ``to_record()`` is the record of its file, and ``from_json`` returns that record
(the loaded form).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar

from checkvalve.errors import DatasetError
from checkvalve.schemas.strict import dumps, loads, read_record

__all__ = ["Record", "Recorded", "entry", "dumps", "read_record", "schema_path", "load_schema"]

_META = "checkvalve.schemas"
_DRAFT = "https://json-schema.org/draft/2020-12/schema"


@dataclasses.dataclass(frozen=True)
class _Entry:
    key: str | None = None  # the JSON key, if not the field's name
    role: str = "value"  # "value", "name" (the key it is filed under), "inline" (its keys at this level), "transient"
    optional: bool = False  # left out of the file when None


_VALUE = _Entry()


def entry(
    key: str | None = None, *, name: bool = False, inline: bool = False, optional: bool = False,
    transient: bool = False, **kwargs,
):  # fmt: skip
    """A record field with its place in the file (the other keyword arguments go to :func:`dataclasses.field`).

    Parameters
    ----------
    key : str, optional
        The JSON key, where it is not the field's name.
    name : bool
        The field holds the key under which the record is filed in its parent's ``dict[str, ...]`` (not
        written inside the record).
    inline : bool
        A nested record whose keys are written at this level (a result plus the keys a stage adds).
    optional : bool
        Left out of the file when None (and None when the file lacks it).
    transient : bool
        Not in the file at all (e.g. the folder a result was read from).
    **kwargs
        Passed on to :func:`dataclasses.field` (``default``, ``default_factory``, ``repr``...).

    Returns
    -------
    dataclasses.Field
        The field, its :class:`_Entry` (key, role, optional) kept in its metadata.
    """
    role = "name" if name else "inline" if inline else "transient" if transient else "value"
    return dataclasses.field(metadata={_META: _Entry(key, role, optional)}, **kwargs)


@functools.cache
def _layout(cls: type) -> tuple[tuple[dataclasses.Field, str, Any, _Entry], ...]:
    """(field, JSON key, type hint, entry) of every field of ``cls`` that is in the file or filed by name."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        spec = f.metadata.get(_META, _VALUE)
        if spec.role != "transient":
            out.append((f, spec.key or f.name, hints[f.name], spec))
    return tuple(out)


def _record_type(tp) -> bool:
    return isinstance(tp, type) and issubclass(tp, Record)


def _non_none(tp) -> list:
    return [a for a in typing.get_args(tp) if a is not type(None)]


def _is_union(tp) -> bool:
    return typing.get_origin(tp) in (typing.Union, types.UnionType)


def _filed_by_name(tp) -> str | None:
    """The name field of ``tp`` if it is a record filed by name (a ``tuple`` of them is a JSON object)."""
    if not _record_type(tp):
        return None
    return next((f.name for f, _, _, spec in _layout(tp) if spec.role == "name"), None)


def _items(tp):
    """The item type of ``tuple[X, ...]``, else None."""
    args = typing.get_args(tp)
    return args[0] if typing.get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis else None


def _load(tp, value, at: str, name: str | None = None):
    """``value`` (as read from JSON) as the type ``tp`` declares; another JSON type is a DatasetError naming ``at``."""
    if value is None:
        if tp is float or tp is Any or (_is_union(tp) and type(None) in typing.get_args(tp)):
            return None  # a float that was not finite is written as null
        _expect(False, at, tp, value)
    if _is_union(tp):
        inner = _non_none(tp)
        for option in inner[:-1]:
            try:
                return _load(option, value, at, name)
            except DatasetError:
                continue
        return _load(inner[-1], value, at, name)
    if _record_type(tp):
        return tp.from_dict(value, name, at=at)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if (item := _items(tp)) is not None:
        if _filed_by_name(item):
            _expect(isinstance(value, dict), at, tp, value)
            return tuple(item.from_dict(v, k, at=_key(at, k)) for k, v in value.items())
        _expect(isinstance(value, list), at, tp, value)
        return tuple(_load(item, v, f"{at}[{i}]") for i, v in enumerate(value))
    if origin is tuple:
        _expect(isinstance(value, list) and len(value) == len(args), at, tp, value)
        return tuple(_load(a, v, f"{at}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if origin is dict:
        _expect(isinstance(value, dict), at, tp, value)
        return {k: _load(args[1], v, _key(at, k), k) for k, v in value.items()}
    _expect(tp not in _JSON_TYPES or _is_json(value, tp), at, tp, value)
    if tp is float and isinstance(value, int) and abs(value) > sys.float_info.max:
        raise DatasetError(f"{at}: the integer of {len(str(abs(value)))} digits is too large for a number")
    return Path(value) if tp is Path else value


#: the Python type of each plain hint's JSON values
_JSON_TYPES = {float: (int, float), int: int, bool: bool, str: str, Path: str, dict: dict, list: list}
#: what a type is called in JSON, for messages
_EXPECTED = {
    type(None): "null",
    float: "a number",
    int: "an integer",
    bool: "true or false",
    str: "a string",
    Path: "a string",
    list: "an array",
}


def _is_json(value, tp) -> bool:
    return isinstance(value, _JSON_TYPES[tp]) and (tp is bool or not isinstance(value, bool))


def _key(at: str, key: str) -> str:
    return f"{at}.{key}" if at else str(key)


def _expected(tp) -> str:
    """What a value of type ``tp`` is in JSON (``"a number"``, ``"an array"``, ``"an object"``)."""
    if _is_union(tp):
        return " or ".join(dict.fromkeys(_expected(a) for a in typing.get_args(tp)))
    if typing.get_origin(tp) is tuple:
        item = _items(tp)
        return (
            "an object" if _filed_by_name(item) else "an array" if item else f"an array of {len(typing.get_args(tp))}"
        )
    return _EXPECTED.get(tp, "an object")


def _expect(ok: bool, at: str, tp, value) -> None:
    """Raise ``<at>: expected <what tp is>, not <what value is>`` unless ``ok``."""
    if not ok:
        raise DatasetError(f"{at or 'the top level'}: expected {_expected(tp)}, not {_expected(type(value))}")


def _dump(tp, value):
    """``value`` as JSON-ready data: records as dicts, tuples as lists (of records filed by name: an object),
    paths as text."""
    if isinstance(value, Record):
        return value.to_dict()
    if isinstance(value, (list, tuple)):
        item = _items(tp) if tp is not None else None
        if (key := _filed_by_name(item)) is not None:
            return {getattr(v, key): v.to_dict() for v in value}
        return [_dump(item, v) for v in value]
    if isinstance(value, dict):
        inner = typing.get_args(tp)[1] if typing.get_origin(tp) is dict else None
        return {k: _dump(inner, v) for k, v in value.items()}
    if isinstance(value, Path):
        return str(value)
    return value


_PLAIN = {
    float: {"type": "number"},
    int: {"type": "integer"},
    bool: {"type": "boolean"},
    str: {"type": "string"},
    Path: {"type": "string"},
    dict: {"type": "object"},
    list: {"type": "array"},
    type(None): {"type": "null"},
    Any: {},
}


def _schema(tp, defs: dict) -> dict:
    if _is_union(tp):
        return {"anyOf": [_schema(a, defs) for a in typing.get_args(tp)]}
    if _record_type(tp):
        if tp.__name__ not in defs:
            defs[tp.__name__] = {}  # placeholder: a record that holds itself
            defs[tp.__name__] = _object_schema(tp, defs)
        return {"$ref": f"#/$defs/{tp.__name__}"}
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if (item := _items(tp)) is not None:
        if _filed_by_name(item):
            return {"type": "object", "additionalProperties": _schema(item, defs)}
        return {"type": "array", "items": _schema(item, defs)}
    if origin is tuple:
        n = len(args)
        return {"type": "array", "prefixItems": [_schema(a, defs) for a in args], "minItems": n, "maxItems": n}
    if origin is dict:
        return {"type": "object", "additionalProperties": _schema(args[1], defs)}
    return dict(_PLAIN[tp])


def _properties(cls: type, defs: dict) -> tuple[dict, list[str]]:
    props: dict = {}
    required: list[str] = []
    for _, key, tp, spec in _layout(cls):
        if spec.role == "inline":
            p, r = _properties(tp, defs)
            props.update(p)
            required += r
        elif spec.role == "value":
            props[key] = _schema(tp, defs)
            if not spec.optional:
                required.append(key)
    return props, required


def _object_schema(cls: type, defs: dict) -> dict:
    props, required = _properties(cls, defs)
    doc = (cls.__doc__ or "").strip().split("\n\n")[0]
    return {
        "description": " ".join(doc.split()),
        "type": "object",
        "properties": props,
        "required": required,
        "additionalProperties": False,
    }


class Record:
    """A frozen dataclass written as one JSON file (or as part of one); see the module docstring.

    ``json_indent`` says how :meth:`to_json` indents it; every file is strict JSON (:func:`dumps`).
    """

    json_indent: ClassVar[int] = 2

    def to_dict(self) -> dict:
        """The record as JSON-ready data, keys in the declared order."""
        out: dict = {}
        for f, key, tp, spec in _layout(type(self)):
            value = getattr(self, f.name)
            if spec.role == "inline":
                out.update(value.to_dict())
            elif spec.role == "value" and not (spec.optional and value is None):
                out[key] = _dump(_non_none(tp)[0] if _is_union(tp) else tp, value)
        return out

    def to_json(self) -> str:
        """The file's text: strict JSON, a number that is not finite written as null."""
        return dumps(self.to_dict(), self.json_indent)

    @classmethod
    def from_dict(cls, data: Mapping, name: str | None = None, *, at: str = ""):
        """The record from JSON data; ``name`` is the key it is filed under in its parent, if any.

        Parameters
        ----------
        data : Mapping
            The record's JSON object, as read (nested records and arrays as plain dicts and lists).
        name : str, optional
            The key under which the record is filed in its parent's object; it fills the field declared
            with ``entry(name=True)``.
        at : str, optional
            Where ``data`` is in its file (dotted keys, ``"materials.acrylic"``), for messages; ``""`` at the top.

        Returns
        -------
        Record
            The record, nested records, tuples and paths rebuilt from their declared types.

        Raises
        ------
        DatasetError
            ``data`` is not an object, a required key (no default, not optional) is missing, or a value is
            not of its declared JSON type (a list for an object, a string for a number, null where a value
            must be given; null stands for a number that was not finite); the message names the key.
        """
        _expect(isinstance(data, Mapping), at, cls, data)
        kwargs = {}
        for f, key, tp, spec in _layout(cls):
            if spec.role == "name":
                kwargs[f.name] = name
            elif spec.role == "inline":
                kwargs[f.name] = tp.from_dict(data, name, at=at)
            elif key in data:
                kwargs[f.name] = _load(tp, data[key], _key(at, key))
            elif spec.optional:
                kwargs[f.name] = None
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                where = f"{at}: " if at else ""
                raise DatasetError(f"{where}no {key!r} in a {cls.__name__} (keys: {', '.join(data) or 'none'})")
        return cls(**kwargs)

    @classmethod
    def from_json(cls, text: str):
        """The record from its file's text.

        Parameters
        ----------
        text : str
            The JSON text of the file.

        Returns
        -------
        Record
            The record, as :meth:`from_dict` builds it.

        Raises
        ------
        DatasetError
            The text is not strict JSON (a bare ``NaN`` is not), or it does not have the record's layout
            (:meth:`from_dict`).
        """
        return cls.from_dict(loads(text))

    @classmethod
    def json_schema(cls) -> dict:
        """The JSON Schema (draft 2020-12) of the record's file."""
        defs: dict = {}
        body = _object_schema(cls, defs)
        return {"$schema": _DRAFT, "title": cls.__name__, **body, "$defs": dict(sorted(defs.items()))}


class Recorded:
    """A result that keeps more than its file: ``to_record()`` is the :class:`Record` written, the loaded form."""

    record_type: ClassVar[type[Record]]

    def to_record(self) -> Record:
        """The record of the result's file (each subclass builds its own)."""
        raise NotImplementedError

    def to_dict(self) -> dict:
        """The content of the result's file."""
        return self.to_record().to_dict()

    def to_json(self) -> str:
        """The result's file as text."""
        return self.to_record().to_json()

    @classmethod
    def from_json(cls, text: str) -> Record:
        """The result read back from its file: its record (without what the file does not keep).

        Parameters
        ----------
        text : str
            The JSON text of the result's file.

        Returns
        -------
        Record
            An instance of ``cls.record_type`` (not of ``cls``: arrays and data are not in the file).
        """
        return cls.record_type.from_json(text)


def schema_path(name: str) -> Path:
    """The schema file ``<name>.schema.json`` shipped beside this module.

    Parameters
    ----------
    name : str
        The result file's name, without extension (e.g. ``"cd_fit"``, ``"stage"``).

    Returns
    -------
    Path
        The path of the schema file (which may not exist if ``name`` is not a result file).
    """
    return Path(__file__).with_name(f"{name}.schema.json")


def load_schema(name: str) -> dict:
    """The JSON Schema of the result file ``name`` (e.g. ``"cd_fit"``).

    Parameters
    ----------
    name : str
        The result file's name, without extension.

    Returns
    -------
    dict
        The schema, as written by ``python -m checkvalve.schemas``.

    Raises
    ------
    FileNotFoundError
        No schema is shipped for ``name``.
    """
    return json.loads(schema_path(name).read_text())
