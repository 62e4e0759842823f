"""Typed message classes generated from ``.msg`` files (a subset of the ROS 2 IDL).

A ``.msg`` file lists one field per line, ``TYPE NAME [DEFAULT]``, or a constant,
``TYPE NAME=VALUE``; ``#`` starts a comment. Supported types: the ROS 2 primitives
(``bool byte char int8 uint8 int16 uint16 int32 uint32 int64 uint64 float32 float64
string``), bounded strings ``string<=N``, nested messages ``pkg/Name`` (or ``Name`` in
the same package), and arrays of any of them: fixed ``T[N]``, unbounded ``T[]`` and
bounded ``T[<=N]``.

Every message type becomes a Python class (``__slots__``, one attribute per field):
numbers are Python ``int``/``float``/``bool``, numeric arrays are 1-D numpy arrays of
the field's dtype, ``string[]`` is a list of ``str``, arrays of messages are lists of
message instances. ``serialize()`` checks every value against its field first and
raises :class:`MessageFieldError` naming the dotted field path; the CDR encoder and
decoder are compiled once per class (see :mod:`sparsemocap.graph.cdr`).

Use :func:`sparsemocap.msgs.get_message_class` for the project's types; a
:class:`MessageRegistry` loads other folders or the schema text of a recording.
"""

from __future__ import annotations

import ast
import hashlib
import math
import re
import threading
from dataclasses import dataclass, field as dc_field
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np

__all__ = [
    "MessageError", "MessageFieldError", "MessageDecodeError", "MessageDefinitionError",
    "FieldSpec", "MessageSpec", "Message", "MessageRegistry", "parse_msg", "normalize_type_name",
    "PRIMITIVES", "schema_hash",
]


class MessageError(Exception):
    """Base of the message layer's errors."""


class MessageFieldError(MessageError, ValueError):
    """A value does not fit its field; the message names the dotted field path."""


class UnknownFieldError(MessageFieldError, TypeError):
    """A keyword or dictionary key that is not a field of the message."""


class MessageDecodeError(MessageError, ValueError):
    """Bytes that are not a valid CDR encoding of the message type."""


class MessageDefinitionError(MessageError, ValueError):
    """A ``.msg`` text that cannot be parsed; the message names file and line."""


@dataclass(frozen=True)
class Primitive:
    """One primitive type: struct code, numpy dtype, size in bytes and integer range."""

    name: str
    code: str  # struct format character
    dtype: np.dtype
    size: int
    kind: str  # "bool", "int", "float"
    lo: int | None = None
    hi: int | None = None


def _int_prim(name: str, code: str, size: int, signed: bool) -> Primitive:
    bits = 8 * size
    lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    return Primitive(name, code, np.dtype(("<i" if signed else "<u") + str(size)), size, "int", lo, hi)


PRIMITIVES: dict[str, Primitive] = {
    "bool": Primitive("bool", "?", np.dtype("?"), 1, "bool"),
    # ROS 2 maps byte and char to 8-bit unsigned integers on the wire.
    "byte": _int_prim("byte", "B", 1, False),
    "char": _int_prim("char", "B", 1, False),
    "int8": _int_prim("int8", "b", 1, True),
    "uint8": _int_prim("uint8", "B", 1, False),
    "int16": _int_prim("int16", "h", 2, True),
    "uint16": _int_prim("uint16", "H", 2, False),
    "int32": _int_prim("int32", "i", 4, True),
    "uint32": _int_prim("uint32", "I", 4, False),
    "int64": _int_prim("int64", "q", 8, True),
    "uint64": _int_prim("uint64", "Q", 8, False),
    "float32": Primitive("float32", "f", np.dtype("<f4"), 4, "float"),
    "float64": Primitive("float64", "d", np.dtype("<f8"), 8, "float"),
}
FLOAT32_MAX = float(np.finfo(np.float32).max)

_FIELD_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_CONST_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_PKG = re.compile(r"^[a-z][a-z0-9_]*$")
_MSG_NAME = re.compile(r"^[A-Z][A-Za-z0-9]*$")
_TYPE = re.compile(
    r"^(?P<base>[A-Za-z0-9_/]+?)(?:<=(?P<sbound>\d+))?(?:\[(?P<arr>(?:<=)?\d*)\])?$")


def normalize_type_name(name: str) -> str:
    """``"pkg/Name"`` or ``"pkg/msg/Name"`` -> ``"pkg/msg/Name"``; anything else is refused."""
    parts = str(name).strip().split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or parts[1] != "msg" or not _PKG.match(parts[0]) or not _MSG_NAME.match(parts[2]):
        raise LookupError(f"message type name must look like 'pkg/msg/Name' or 'pkg/Name', got {name!r}")
    return "/".join(parts)


def schema_hash(schema_text: str) -> str:
    """The ``_type_hash`` of a type with this schema text: 16 hex digits of its SHA-256."""
    return hashlib.sha256(schema_text.encode("utf-8")).hexdigest()[:16]


def short_type_name(full: str) -> str:
    """``"pkg/msg/Name"`` -> ``"pkg/Name"`` (the form used in ``MSG:`` lines and .msg fields)."""
    pkg, _, name = full.split("/")
    return f"{pkg}/{name}"


@dataclass
class FieldSpec:
    """One field of a message.

    Attributes
    ----------
    name : str
    base : str
        Primitive name, ``"string"`` or the nested type's full name ``"pkg/msg/Name"``.
    array : {None, "fixed", "seq"}
    size : int or None
        Length of a fixed array.
    bound : int or None
        Maximum length of a bounded sequence.
    string_bound : int or None
        Maximum length (bytes) of a bounded string.
    default : object
        Declared default (already parsed), or None.
    """

    name: str
    base: str
    array: str | None = None
    size: int | None = None
    bound: int | None = None
    string_bound: int | None = None
    default: Any = None

    @property
    def prim(self) -> Primitive | None:
        return PRIMITIVES.get(self.base)

    @property
    def is_message(self) -> bool:
        return self.base not in PRIMITIVES and self.base != "string"

    @property
    def type_str(self) -> str:
        """The field's type as written in a normalised ``.msg`` (``float64[9]``, ``std_msgs/Header``)."""
        t = short_type_name(self.base) if self.is_message else self.base
        if self.string_bound is not None:
            t += f"<={self.string_bound}"
        if self.array == "fixed":
            t += f"[{self.size}]"
        elif self.array == "seq":
            t += f"[<={self.bound}]" if self.bound is not None else "[]"
        return t

    def describe(self) -> str:
        """Human text for 'expected ...' in errors, e.g. ``9 float64 values``."""
        base = short_type_name(self.base) if self.is_message else self.base
        if self.array == "fixed":
            return f"{self.size} {base} values"
        if self.array == "seq":
            return f"a sequence of {base}" + (f" of at most {self.bound}" if self.bound is not None else "")
        return base


@dataclass
class MessageSpec:
    """A parsed ``.msg``: full type name, fields in order, constants, and the raw text."""

    name: str
    fields: list[FieldSpec]
    constants: dict[str, Any]
    text: str
    source: str = "<string>"
    dependencies: list[str] = dc_field(default_factory=list)  # direct nested types, full names


def _parse_literal(prim: str, raw: str, where: str) -> Any:
    raw = raw.strip()
    try:
        if prim == "string":
            if len(raw) >= 2 and raw[0] == raw[-1] and raw[0] in "'\"":
                return ast.literal_eval(raw)
            return raw
        p = PRIMITIVES[prim]
        if p.kind == "bool":
            low = raw.lower()
            if low in ("true", "1"):
                return True
            if low in ("false", "0"):
                return False
            raise ValueError(raw)
        if p.kind == "int":
            v = int(raw, 0)
            if not p.lo <= v <= p.hi:
                raise ValueError(f"{v} outside [{p.lo}, {p.hi}]")
            return v
        return float(raw)
    except (ValueError, SyntaxError) as exc:
        raise MessageDefinitionError(f"{where}: expected a {prim} value, got {raw!r} ({exc})") from None


def _parse_array_literal(prim: str, raw: str, where: str) -> list:
    raw = raw.strip()
    if not (raw.startswith("[") and raw.endswith("]")):
        raise MessageDefinitionError(f"{where}: expected an array default like [1, 2], got {raw!r}")
    inner = raw[1:-1].strip()
    if not inner:
        return []
    if prim == "string":
        try:
            vals = ast.literal_eval(raw)
        except (ValueError, SyntaxError):
            raise MessageDefinitionError(f"{where}: expected a list of quoted strings, got {raw!r}") from None
        return [str(v) for v in vals]
    return [_parse_literal(prim, item, where) for item in inner.split(",")]


def _strip_comment(line: str) -> str:
    # A '#' inside a quoted string constant is part of the value, not a comment.
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#":
            return line[:i]
    return line


def parse_msg(text: str, type_name: str, source: str = "<string>") -> MessageSpec:
    """Parse the text of one ``.msg`` file.

    Parameters
    ----------
    text : str
        The ``.msg`` text.
    type_name : str
        ``"pkg/msg/Name"`` (or ``"pkg/Name"``); its package resolves unqualified nested names.
    source : str
        File name used in error messages.

    Returns
    -------
    MessageSpec

    Raises
    ------
    MessageDefinitionError
        Naming ``source:line`` and what was expected.
    """
    full = normalize_type_name(type_name)
    pkg = full.split("/")[0]
    fields: list[FieldSpec] = []
    constants: dict[str, Any] = {}
    deps: list[str] = []
    seen: set[str] = set()
    for lineno, raw_line in enumerate(text.splitlines(), 1):
        where = f"{source}:{lineno}"
        line = _strip_comment(raw_line).strip()
        if not line:
            continue
        m = re.match(r"^(\S+)\s+([A-Za-z0-9_]+)\s*=\s*(.*)$", line)
        if m:  # constant
            tstr, name, value = m.groups()
            if tstr not in PRIMITIVES and tstr != "string":
                raise MessageDefinitionError(f"{where}: constant {name!r} must have a primitive or string type, got {tstr!r}")
            if not _CONST_NAME.match(name):
                raise MessageDefinitionError(f"{where}: bad constant name {name!r}")
            if tstr == "string":  # a string constant is the raw rest of the line, comments included
                value = raw_line.split("=", 1)[1].strip()
            constants[name] = _parse_literal(tstr, value, where)
            continue
        parts = line.split(None, 2)
        if len(parts) < 2:
            raise MessageDefinitionError(f"{where}: expected 'TYPE NAME [DEFAULT]' or 'TYPE NAME=VALUE', got {line!r}")
        tstr, name = parts[0], parts[1]
        default_raw = parts[2] if len(parts) == 3 else None
        if not _FIELD_NAME.match(name):
            raise MessageDefinitionError(f"{where}: field name must be lower case [a-z][a-z0-9_]*, got {name!r}")
        if name in seen:
            raise MessageDefinitionError(f"{where}: duplicate field {name!r}")
        seen.add(name)
        tm = _TYPE.match(tstr)
        if not tm:
            raise MessageDefinitionError(f"{where}: cannot parse type {tstr!r}")
        base, sbound, arr = tm.group("base"), tm.group("sbound"), tm.group("arr")
        if sbound is not None and base != "string":
            raise MessageDefinitionError(f"{where}: only strings can be bounded with <=, got {tstr!r}")
        if base == "wstring":
            raise MessageDefinitionError(f"{where}: wstring is not supported")
        if base not in PRIMITIVES and base != "string":
            if "/" in base:
                bp = base.split("/")
                if len(bp) not in (2, 3):
                    raise MessageDefinitionError(f"{where}: bad type name {base!r}")
                ref = base
            else:
                ref = f"{pkg}/{base}"
            try:
                base = normalize_type_name(ref)
            except LookupError:
                raise MessageDefinitionError(f"{where}: unknown type {tstr!r} (expected a primitive or pkg/Name)") from None
            if base not in deps:
                deps.append(base)
        spec = FieldSpec(name, base, string_bound=int(sbound) if sbound is not None else None)
        if arr is not None:
            if arr == "":
                spec.array = "seq"
            elif arr.startswith("<="):
                spec.array, spec.bound = "seq", int(arr[2:])
            else:
                spec.array, spec.size = "fixed", int(arr)
                if spec.size == 0:
                    raise MessageDefinitionError(f"{where}: fixed array {name!r} must have at least one element")
        if default_raw is not None:
            if spec.is_message:
                raise MessageDefinitionError(f"{where}: nested message field {name!r} cannot have a default")
            if spec.array:
                spec.default = _parse_array_literal(spec.base, default_raw, where)
                if spec.array == "fixed" and len(spec.default) != spec.size:
                    raise MessageDefinitionError(f"{where}: default of {name!r} needs {spec.size} values, got {len(spec.default)}")
            else:
                spec.default = _parse_literal(spec.base, default_raw, where)
        fields.append(spec)
    return MessageSpec(full, fields, constants, text, source, deps)


# --------------------------------------------------------------------------- checks
# Each checker returns the value in its canonical Python form or raises
# MessageFieldError("<path>: expected ..., got ..."). The compiled encoders call
# them only when the fast inline type test fails, so valid messages pay little.

def _got(v: Any) -> str:
    r = repr(v)
    if len(r) > 60:
        r = r[:57] + "..."
    return f"{r} ({type(v).__name__})"


def ck_int(v: Any, tname: str, lo: int, hi: int, path: str) -> int:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        raise MessageFieldError(f"{path}: expected {tname} (an integer), got {_got(v)}")
    v = int(v)
    if not lo <= v <= hi:
        raise MessageFieldError(f"{path}: expected {tname} in [{lo}, {hi}], got {v}")
    return v


def ck_float(v: Any, tname: str, path: str) -> float:
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise MessageFieldError(f"{path}: expected {tname} (a number), got {_got(v)}")
    v = float(v)
    if tname == "float32" and math.isfinite(v) and abs(v) > FLOAT32_MAX:
        raise MessageFieldError(f"{path}: expected float32 (|x| <= {FLOAT32_MAX:.7g}), got {v!r}")
    return v


def ck_bool(v: Any, path: str) -> bool:
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    raise MessageFieldError(f"{path}: expected bool, got {_got(v)}")


def ck_str(v: Any, bound: int | None, path: str) -> str:
    if not isinstance(v, str):
        raise MessageFieldError(f"{path}: expected string, got {_got(v)}")
    if bound is not None and len(v.encode("utf-8")) > bound:
        raise MessageFieldError(f"{path}: expected a string of at most {bound} bytes, got {len(v.encode('utf-8'))}")
    return v


def _len_err(spec: FieldSpec, n: int, path: str) -> MessageFieldError:
    base = short_type_name(spec.base) if spec.is_message else spec.base
    if spec.array == "fixed":
        return MessageFieldError(f"{path}: expected {spec.size} {base} values, got {n}")
    return MessageFieldError(f"{path}: expected at most {spec.bound} {base} values, got {n}")


def ck_array(v: Any, spec: FieldSpec, path: str) -> np.ndarray:
    """A numeric array field: returns a 1-D array of exactly the field's dtype."""
    p = spec.prim
    if isinstance(v, (str, bytes, Mapping)) or np.isscalar(v):
        raise MessageFieldError(f"{path}: expected {spec.describe()} (a 1-D array), got {_got(v)}")
    try:
        a = np.asarray(v)
    except (ValueError, TypeError) as exc:
        raise MessageFieldError(f"{path}: expected {spec.describe()}, got {_got(v)} ({exc})") from None
    if a.ndim != 1:
        if a.size == 0 and a.ndim >= 1:
            a = a.reshape(0)
        else:
            raise MessageFieldError(f"{path}: expected {spec.describe()} (a 1-D array), got an array of shape {a.shape}")
    n = a.shape[0]
    if (spec.array == "fixed" and n != spec.size) or (spec.bound is not None and n > spec.bound):
        raise _len_err(spec, n, path)
    if n == 0:
        return np.zeros(0, p.dtype)
    k = a.dtype.kind
    if p.kind == "bool":
        if k != "b":
            raise MessageFieldError(f"{path}: expected {spec.describe()} of bool, got an array of {a.dtype}")
    elif p.kind == "int":
        if k not in "iu":
            if k == "O" and all(isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_)) for x in a):
                a = np.array([int(x) for x in a], dtype=object)
            else:
                raise MessageFieldError(f"{path}: expected {spec.describe()} (integers), got an array of {a.dtype}")
        lo, hi = (int(a.min()), int(a.max()))
        if lo < p.lo or hi > p.hi:
            bad = lo if lo < p.lo else hi
            raise MessageFieldError(f"{path}: expected {p.name} values in [{p.lo}, {p.hi}], got {bad}")
    else:
        if k not in "iuf":
            raise MessageFieldError(f"{path}: expected {spec.describe()} (numbers), got an array of {a.dtype}")
        if p.name == "float32" and k == "f":
            fin = a[np.isfinite(a)]
            if fin.size and np.abs(fin).max() > FLOAT32_MAX:
                raise MessageFieldError(f"{path}: expected float32 values (|x| <= {FLOAT32_MAX:.7g}), got {np.abs(fin).max()!r}")
    return np.ascontiguousarray(a, dtype=p.dtype)


def ck_str_list(v: Any, spec: FieldSpec, path: str) -> list[str]:
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, Iterable):
        raise MessageFieldError(f"{path}: expected {spec.describe()} (a list), got {_got(v)}")
    out = [ck_str(x, spec.string_bound, f"{path}[{i}]") for i, x in enumerate(v)]
    if (spec.array == "fixed" and len(out) != spec.size) or (spec.bound is not None and len(out) > spec.bound):
        raise _len_err(spec, len(out), path)
    return out


def ck_msg(v: Any, cls: type, path: str) -> Any:
    if type(v) is not cls:
        raise MessageFieldError(f"{path}: expected {cls._type}, got {_got(v)}")
    return v


def ck_msg_list(v: Any, spec: FieldSpec, cls: type, path: str) -> list:
    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, Iterable):
        raise MessageFieldError(f"{path}: expected {spec.describe()} (a list), got {_got(v)}")
    out = [ck_msg(x, cls, f"{path}[{i}]") for i, x in enumerate(v)]
    if (spec.array == "fixed" and len(out) != spec.size) or (spec.bound is not None and len(out) > spec.bound):
        raise _len_err(spec, len(out), path)
    return out


# --------------------------------------------------------------------------- classes

class Message:
    """Base of all generated message classes.

    Class attributes (set per generated class)
    ------------------------------------------
    _type : str
        ``"pkg/msg/Name"``.
    _schema_text : str
        MCAP ``ros2msg`` schema: this type's ``.msg`` text, then for each nested
        dependency a line of 80 ``=``, ``MSG: pkg/Name`` and its text.
    _type_hash : str
        First 16 hex digits of the SHA-256 of ``_schema_text``.
    _fields : dict of str to str
        Field names in order, mapped to their type as written in ``.msg``.
    """

    __slots__ = ()
    _type: str = ""
    _schema_text: str = ""
    _type_hash: str = ""
    _fields: dict[str, str] = {}
    _spec: MessageSpec
    _field_specs: tuple[FieldSpec, ...] = ()
    _nested: dict[str, type] = {}

    # Filled by the codec compiler (sparsemocap.graph.cdr).
    _enc_top = None
    _dec_top = None
    _deserialize = None
    _pack_frame = None  # one-struct encoder (classes without arrays of strings or messages)

    def __init__(self, **kwargs: Any) -> None:  # replaced by a compiled __init__ per class
        raise TypeError("use a generated message class")

    # ---- encoding
    def serialize(self) -> bytes:
        """CDR little-endian bytes with the 4-byte encapsulation header ``00 01 00 00``.

        Raises
        ------
        MessageFieldError
            If a field holds a value that does not fit it (path, expected, got).
        """
        pack = type(self)._pack_frame
        if pack is not None:
            return pack(self, self._type, b"")
        parts = [b"\x00\x01\x00\x00"]
        type(self)._enc_top(self, parts, 0, self._type)
        return b"".join(parts)

    def validate(self) -> None:
        """Raise :class:`MessageFieldError` if any field does not fit (same checks as ``serialize``)."""
        type(self)._enc_top(self, [], 0, self._type)

    @classmethod
    def deserialize(cls, data: bytes | bytearray | memoryview):
        """Decode CDR bytes (with encapsulation header) into an instance.

        Raises
        ------
        MessageDecodeError
            For any malformed, truncated or over-long input.
        """
        return cls._deserialize(data)

    # ---- plain data
    def to_dict(self) -> dict[str, Any]:
        """Plain Python: numbers, str, lists (not arrays) and nested dicts."""
        out: dict[str, Any] = {}
        for spec in self._field_specs:
            v = getattr(self, spec.name)
            if spec.is_message:
                out[spec.name] = [x.to_dict() for x in v] if spec.array else v.to_dict()
            elif isinstance(v, np.ndarray):
                out[spec.name] = v.tolist()
            elif isinstance(v, list):
                out[spec.name] = list(v)
            else:
                out[spec.name] = v
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None, _path: str | None = None):
        """Build an instance from plain data (e.g. parsed YAML); missing fields keep defaults.

        Raises
        ------
        MessageFieldError
            Naming the dotted field path for an unknown key or a value that does not fit.
        """
        path = _path or cls._type
        if d is None:
            d = {}
        if isinstance(d, cls):
            return d
        if not isinstance(d, Mapping):
            raise MessageFieldError(f"{path}: expected a mapping of field names to values, got {_got(d)}")
        unknown = [k for k in d if k not in cls._fields]
        if unknown:
            raise UnknownFieldError(f"{path}: unknown field {unknown[0]!r} (fields: {', '.join(cls._fields)})")
        obj = cls()
        for spec in cls._field_specs:
            if spec.name not in d:
                continue
            v, fp = d[spec.name], f"{path}.{spec.name}"
            p = spec.prim
            if spec.is_message:
                sub = cls._nested[spec.name]
                if spec.array:
                    if isinstance(v, (str, bytes, Mapping)) or not isinstance(v, Iterable):
                        raise MessageFieldError(f"{fp}: expected {spec.describe()} (a list), got {_got(v)}")
                    v = ck_msg_list([sub.from_dict(x, f"{fp}[{i}]") for i, x in enumerate(v)], spec, sub, fp)
                else:
                    v = sub.from_dict(v, fp)
            elif spec.base == "string":
                v = ck_str_list(v, spec, fp) if spec.array else ck_str(v, spec.string_bound, fp)
            elif spec.array:
                v = ck_array(v, spec, fp)
            elif p.kind == "int":
                v = ck_int(v, p.name, p.lo, p.hi, fp)
            elif p.kind == "float":
                v = ck_float(v, p.name, fp)
            else:
                v = ck_bool(v, fp)
            setattr(obj, spec.name, v)
        return obj

    # ---- value semantics
    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        for spec in self._field_specs:
            if not _value_eq(getattr(self, spec.name), getattr(other, spec.name)):
                return False
        return True

    __hash__ = None  # mutable

    def __repr__(self) -> str:
        args = ", ".join(f"{s.name}={_short_repr(getattr(self, s.name))}" for s in self._field_specs)
        return f"{self._type.replace('/', '.')}({args})"

    def __copy__(self):
        new = type(self).__new__(type(self))
        for s in self._field_specs:
            setattr(new, s.name, getattr(self, s.name))
        return new

    def __deepcopy__(self, memo):
        import copy
        new = type(self).__new__(type(self))
        for s in self._field_specs:
            setattr(new, s.name, copy.deepcopy(getattr(self, s.name), memo))
        return new

    def __reduce__(self):
        from sparsemocap.graph import cdr  # noqa: F401  (ensures the codec exists)
        return (_rebuild, (self._type, self._schema_text, self.serialize()))


def _rebuild(type_name: str, schema_text: str, data: bytes):
    try:
        from sparsemocap.msgs import get_message_class
        cls = get_message_class(type_name)
        if cls._schema_text != schema_text:
            raise LookupError
    except LookupError:
        cls = MessageRegistry.from_schema(type_name, schema_text).get(type_name)
    return cls.deserialize(data)


def _value_eq(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        try:
            a, b = np.asarray(a), np.asarray(b)
            return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=a.dtype.kind == "f" and b.dtype.kind == "f"))
        except (TypeError, ValueError):
            return False
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b)  # NaN equals NaN: equality by value
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_value_eq(x, y) for x, y in zip(a, b))
    return a == b


def _short_repr(v: Any) -> str:
    if isinstance(v, np.ndarray):
        return "array(" + np.array2string(v, threshold=8, separator=", ") + f", dtype={v.dtype.name})"
    return repr(v)


def _soft_array(v: Any, spec: FieldSpec, path: str) -> Any:
    """Constructor conversion: lists become arrays of the field dtype; bad values stay as given
    so that ``serialize()`` reports them by field."""
    if type(v) is np.ndarray and v.dtype == spec.prim.dtype:
        return v
    try:
        return ck_array(v, spec, path)
    except MessageFieldError:
        return v


def _unknown_kwargs(cls: type, kw: dict) -> None:
    name = next(iter(kw))
    raise UnknownFieldError(f"{cls._type}: unknown field {name!r} (fields: {', '.join(cls._fields) or 'none'})")


class MessageRegistry:
    """Message specs and their generated classes, loaded from ``.msg`` folders or schema text.

    Parameters
    ----------
    roots : iterable of path, optional
        Folders laid out as ``<root>/<package>/<Name>.msg``.
    """

    def __init__(self, roots: Iterable[str | Path] = ()) -> None:
        self._specs: dict[str, MessageSpec] = {}
        self._classes: dict[str, type] = {}
        self._lock = threading.RLock()  # one class per type even if threads race to build it
        for root in roots:
            self.load_directory(root)

    # ---- loading
    def add_text(self, type_name: str, text: str, source: str = "<string>") -> MessageSpec:
        spec = parse_msg(text, type_name, source)
        if spec.name in self._classes:
            raise MessageDefinitionError(f"{source}: type {spec.name} is already defined and in use")
        self._specs[spec.name] = spec
        return spec

    def load_directory(self, root: str | Path) -> None:
        """Add every ``<root>/<package>/<Name>.msg``."""
        root = Path(root)
        for path in sorted(root.glob("*/*.msg")):
            self.add_text(f"{path.parent.name}/msg/{path.stem}", path.read_text(encoding="utf-8"), str(path))

    @classmethod
    def from_schema(cls, type_name: str, schema_text: str) -> "MessageRegistry":
        """Registry holding the types of one ``ros2msg`` schema (as stored in an MCAP file)."""
        reg = cls()
        name = normalize_type_name(type_name)
        for i, block in enumerate(re.split(r"^={3,}\s*$", schema_text, flags=re.MULTILINE)):
            m = re.search(r"^MSG:\s+(\S+)\s*$", block, flags=re.MULTILINE)
            if m:
                block = block[:m.start()] + block[m.end():]
                bname = m.group(1)
            elif i == 0:
                bname = name
            else:
                raise MessageDefinitionError(f"schema of {name}: block {i} has no 'MSG: pkg/Name' line")
            reg.add_text(bname, block.strip("\n") + "\n", f"schema of {name}")
        return reg

    # ---- lookup
    def names(self) -> list[str]:
        """Known type names, ``pkg/msg/Name``, sorted."""
        return sorted(self._specs)

    def get(self, name: str) -> type:
        """The class for ``"pkg/msg/Name"`` or ``"pkg/Name"``.

        Raises
        ------
        LookupError
            Naming the known types.
        """
        try:
            full = normalize_type_name(name)
        except LookupError as exc:
            raise LookupError(f"{exc}; known types: {', '.join(self.names())}") from None
        cls = self._classes.get(full)
        if cls is None:
            if full not in self._specs:
                raise LookupError(f"unknown message type {name!r}; known types: {', '.join(self.names())}")
            with self._lock:
                cls = self._classes.get(full) or self._build(full, ())
        return cls

    def schema_text(self, full: str) -> str:
        """The ``ros2msg`` schema text: own text, then each dependency (depth first, once)."""
        order: list[str] = []

        def visit(n: str) -> None:
            for d in self._specs[n].dependencies:
                if d not in order and d != full:
                    order.append(d)
                    visit(d)

        visit(full)
        parts = [self._specs[full].text.rstrip("\n")]
        for d in order:
            parts.append("=" * 80 + "\nMSG: " + short_type_name(d) + "\n" + self._specs[d].text.rstrip("\n"))
        return "\n".join(parts) + "\n"

    def _build(self, full: str, stack: tuple[str, ...]) -> type:
        if full in stack:
            raise MessageDefinitionError(f"{self._specs[full].source}: {full} contains itself ({' -> '.join(stack + (full,))})")
        spec = self._specs[full]
        nested: dict[str, type] = {}
        for f in spec.fields:
            if f.is_message:
                if f.base not in self._specs:
                    raise MessageDefinitionError(
                        f"{spec.source}: field {f.name!r} has unknown type {short_type_name(f.base)}; known types: {', '.join(self.names())}")
                nested[f.name] = self._classes.get(f.base) or self._build(f.base, stack + (full,))
        schema = self.schema_text(full)
        ns: dict[str, Any] = {
            "__slots__": tuple(f.name for f in spec.fields),
            "__module__": "sparsemocap.msgs",
            "__qualname__": full.split("/")[-1],
            "__doc__": f"Message {full}.\n\n" + spec.text,
            "_type": full,
            "_schema_text": schema,
            "_type_hash": schema_hash(schema),
            "_fields": {f.name: f.type_str for f in spec.fields},
            "_spec": spec,
            "_field_specs": tuple(spec.fields),
            "_nested": nested,
        }
        for k, v in spec.constants.items():
            if k in ns["__slots__"]:
                raise MessageDefinitionError(f"{spec.source}: constant {k!r} clashes with a field name")
            ns[k] = v
        ns.update(_EXTRAS.get(full, {}))
        cls = type(full.split("/")[-1], (Message,), ns)
        from sparsemocap.graph import cdr
        cdr.compile_class(cls)
        self._classes[full] = cls
        return cls


# Convenience methods for the time types (as rclpy's Time.to_msg / nanoseconds).
def _to_ns(self) -> int:
    """The time as integer nanoseconds."""
    return int(self.sec) * 1_000_000_000 + int(self.nanosec)


@classmethod
def _from_ns(cls, ns: int):
    """Build from integer nanoseconds (floor division, so nanosec is in [0, 1e9))."""
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return cls(sec=sec, nanosec=nsec)


def _to_sec(self) -> float:
    """The time in seconds (float)."""
    return self.sec + self.nanosec * 1e-9


_EXTRAS: dict[str, dict[str, Any]] = {
    "builtin_interfaces/msg/Time": {"to_ns": _to_ns, "from_ns": _from_ns, "to_sec": _to_sec},
    "builtin_interfaces/msg/Duration": {"to_ns": _to_ns, "from_ns": _from_ns, "to_sec": _to_sec},
}
