"""CDR (XCDR1, little endian) encoding of message classes, compiled per class.

The layout is what ROS 2 (Fast-CDR) and rosbag2 write: a 4-byte encapsulation
header ``00 01 00 00``, then the fields in order, each primitive aligned to its
own size relative to the byte after the header; a string is a ``uint32`` length
that counts the terminating NUL, the UTF-8 bytes and the NUL; an unbounded or
bounded array is a ``uint32`` count then the elements (no padding when empty);
a fixed array is just its elements; a nested message is its fields inline; a
message with no fields is one zero byte.

For speed, each class gets Python source generated once (``compile_class``), and
values are type-checked inline, calling the slow checkers of
:mod:`sparsemocap.graph.messages` only when a fast test fails, so that a bad value
raises ``MessageFieldError`` naming its field.

- Encoding (``_pack_frame``): after the checks, the whole message — and, for a
  publisher, its transport envelope in front — is written by ONE ``struct.pack``
  whose format depends only on the string byte lengths and sequence counts (cached
  per such shape); numeric arrays enter as ``ndarray.tobytes()``. Classes with arrays
  of strings or of messages use the general encoder (``_enc_top``: one struct per run
  of primitives, parts joined).
- Decoding (``_deserialize``): one private copy of the bytes, placed so that the
  body starts 8-aligned in memory; runs of primitives are one ``unpack_from`` (fixed
  arrays inside a run are skipped by it); numeric arrays are slices of one
  ``numpy.frombuffer`` view per dtype of that copy — writable, aligned, independent
  of the caller's buffer — and it can read a payload in place inside a larger frame
  (``start``), which saves the transport a slice copy.
"""

from __future__ import annotations

import functools
import struct
from typing import Any

import numpy as np

from sparsemocap.graph import messages as _m

__all__ = ["compile_class", "decode"]

_U32 = struct.Struct("<I")
_ZEROS = [b"\x00" * i for i in range(8)]
_DECODE_ERRORS = (struct.error, ValueError, TypeError, IndexError, OverflowError, MemoryError, BufferError)
# Decoders read from a private copy of the bytes with 4 bytes in front, so the body
# (after the 4-byte encapsulation header) starts at offset ORIGIN = 8: CDR alignment
# (relative to the body) is then plain memory alignment, and numeric arrays can be
# writable, aligned numpy views of that copy instead of one copy each.
_PADS = tuple(bytearray(i) for i in range(8))
_Z4 = _PADS[4]
ORIGIN = 8


class _Gen:
    """Source builder for one encoder or decoder function body."""

    def __init__(self, glb: dict[str, Any], start_known: bool) -> None:
        self.glb = glb
        self.lines: list[str] = []
        self.ind = 1
        self.mod, self.rem = (8, 0) if start_known else (1, 0)  # offset ≡ rem (mod mod)
        self.run: list[tuple[str, str | None]] = []  # (struct code, value expr or target)
        self.n = 0

    def var(self, prefix: str) -> str:
        self.n += 1
        return f"{prefix}{self.n}"

    def const(self, value: Any, prefix: str = "_K") -> str:
        for k, v in self.glb.items():
            if v is value:
                return k
        name = f"{prefix}__{len(self.glb)}"  # '__' cannot clash with _F32 or _C_<field> names
        self.glb[name] = value
        return name

    def emit(self, line: str) -> None:
        self.lines.append("    " * self.ind + line)

    def advance(self, nbytes: int) -> None:
        self.rem = (self.rem + nbytes) % self.mod

    def align(self, n: int, runtime_guard: str | None = None) -> None:
        """Align the offset to ``n`` (static padding if known, else at run time)."""
        if n == 1:
            return
        if self.mod >= n:
            pad = (-self.rem) % n
            if pad:
                self.run.append(("x" * pad, None))
                self.advance(pad)
            return
        self.flush()
        self.runtime_pad(n)
        self.mod, self.rem = n, 0

    def runtime_pad(self, n: int) -> None:
        raise NotImplementedError

    def flush(self) -> None:
        raise NotImplementedError


class _EncGen(_Gen):
    def runtime_pad(self, n: int) -> None:
        self.emit(f"p_ = -off & {n - 1}")
        self.emit("if p_:")
        self.emit("    parts.append(_ZEROS[p_]); off += p_")

    def flush(self) -> None:
        if not self.run:
            return
        st = struct.Struct("<" + "".join(c for c, _ in self.run))
        name = self.const(st, "_S")
        args = ", ".join(e for _, e in self.run if e is not None)
        self.emit(f"parts.append({name}.pack({args})); off += {st.size}")
        self.run = []

    def prim(self, p: "_m.Primitive", expr: str) -> None:
        self.align(p.size)
        self.run.append((p.code, expr))
        self.advance(p.size)

    def fields(self, cls: type, obj: str, suffix: str) -> None:
        specs = cls._field_specs
        if not specs:  # ROS 2 gives an empty struct one dummy uint8 member
            self.prim(_m.PRIMITIVES["uint8"], "0")
            return
        for f in specs:
            self.field(cls, f, obj, suffix + "." + f.name)

    def field(self, cls: type, f: "_m.FieldSpec", obj: str, path: str) -> None:
        v = self.var("v")
        pth = f"P + {path!r}"
        fs = self.const(f, "_F")
        self.emit(f"{v} = {obj}.{f.name}")
        p = f.prim
        if f.is_message:
            sub = cls._nested[f.name]
            c = self.const(sub, "_C")
            if not f.array:
                self.emit(f"if type({v}) is not {c}: ck_msg({v}, {c}, {pth})")
                self.fields(sub, v, path)
                return
            self.emit(f"if type({v}) is not list or not all(type(x_) is {c} for x_ in {v}): {v} = ck_msg_list({v}, {fs}, {c}, {pth})")
            self.length_checks(f, v, fs, pth, f"ck_msg_list({v}, {fs}, {c}, {pth})")
            if f.array == "seq":
                self.prim(_m.PRIMITIVES["uint32"], f"len({v})")
            self.flush()
            i = self.var("i")
            self.emit(f"for {i}, x_ in enumerate({v}):")
            self.emit(f"    off = {c}._enc_any(x_, parts, off, {pth} + '[' + str({i}) + ']')")
            self.mod, self.rem = 1, 0
            return
        if f.base == "string":
            if not f.array:
                self.emit(f"if type({v}) is not str: {v} = ck_str({v}, {f.string_bound}, {pth})")
                b = self.var("b")
                self.emit(f"{b} = {v}.encode()")
                if f.string_bound is not None:
                    self.emit(f"if len({b}) > {f.string_bound}: ck_str({v}, {f.string_bound}, {pth})")
                self.prim(_m.PRIMITIVES["uint32"], f"len({b}) + 1")
                self.flush()
                self.emit(f"parts.append({b}); parts.append(b'\\x00'); off += len({b}) + 1")
                self.mod, self.rem = 1, 0
                return
            self.emit(f"if type({v}) is not list or not all(type(x_) is str for x_ in {v}): {v} = ck_str_list({v}, {fs}, {pth})")
            self.length_checks(f, v, fs, pth, f"ck_str_list({v}, {fs}, {pth})")
            if f.array == "seq":
                self.prim(_m.PRIMITIVES["uint32"], f"len({v})")
            self.flush()
            self.emit(f"off = _enc_strs({v}, parts, off, {f.string_bound}, {pth})")
            self.mod, self.rem = 1, 0
            return
        if f.array:
            self.array_checks(f, v, fs, pth)
            if f.array == "fixed":
                self.align(p.size)
                self.flush()
                self.emit(f"parts.append({v}.tobytes()); off += {f.size * p.size}")
                self.advance(f.size * p.size)
                return
            n = self.var("n")
            self.emit(f"{n} = len({v})")
            self.prim(_m.PRIMITIVES["uint32"], n)
            self.flush()
            self.emit(f"if {n}:")
            self.ind += 1
            if p.size > 4:  # elements after the 4-aligned count need more alignment
                if self.mod >= p.size:
                    pad = (-self.rem) % p.size
                    if pad:
                        self.emit(f"parts.append(_ZEROS[{pad}]); off += {pad}")
                else:
                    self.runtime_pad(p.size)
            self.emit(f"parts.append({v}.tobytes()); off += {n} * {p.size}")
            self.ind -= 1
            self.mod, self.rem = min(p.size, 4), 0
            return
        if p.kind == "int":
            self.emit(f"if type({v}) is not int or not ({p.lo} <= {v} <= {p.hi}): {v} = ck_int({v}, {p.name!r}, {p.lo}, {p.hi}, {pth})")
        elif p.name == "float32":
            self.emit(f"if type({v}) is not float or not (-_F32 <= {v} <= _F32): {v} = ck_float({v}, 'float32', {pth})")
        elif p.kind == "float":
            self.emit(f"if type({v}) is not float: {v} = ck_float({v}, 'float64', {pth})")
        else:
            self.emit(f"if type({v}) is not bool: {v} = ck_bool({v}, {pth})")
        self.prim(p, v)

    def array_checks(self, f: "_m.FieldSpec", v: str, fs: str, pth: str) -> None:
        """Emit the numeric-array field checks: dtype, shape and bound, slow path only on a mismatch."""
        dt = self.const(f.prim.dtype, "_DT")
        shape = f"{v}.shape != ({f.size},)" if f.array == "fixed" else f"{v}.ndim != 1"
        # `is` first: numpy's native dtypes are singletons, and `!=` costs more than the copy
        self.emit(f"if type({v}) is not _nd or ({v}.dtype is not {dt} and {v}.dtype != {dt}) or {shape}: "
                  f"{v} = ck_array({v}, {fs}, {pth})")
        if f.bound is not None:
            self.emit(f"if len({v}) > {f.bound}: ck_array({v}, {fs}, {pth})")

    def length_checks(self, f, v, fs, pth, slow_call) -> None:
        if f.array == "fixed":
            self.emit(f"if len({v}) != {f.size}: {slow_call}")
        elif f.bound is not None:
            self.emit(f"if len({v}) > {f.bound}: {slow_call}")


class _Unsupported(Exception):
    """A field the one-pack encoder does not handle (arrays of strings or messages)."""


class _PackGen(_EncGen):
    """Encoder source that checks fields as :class:`_EncGen` does, then writes the whole frame
    with ONE ``struct.pack``: its format depends only on the string byte lengths and
    sequence counts, so it is built once per such "shape" and cached (``_pack_format``).

    ``items`` describe the layout: ``("p", code, size)`` a primitive, ``("s",)`` a string
    (count, bytes, NUL), ``("a", nbytes, align)`` a fixed array's bytes, ``("q", size)`` a
    sequence (count, bytes); each ``s``/``q`` takes its length from the next key entry.
    """

    def __init__(self, glb: dict[str, Any]) -> None:
        super().__init__(glb, True)
        self.items: list[tuple] = []
        self.args: list[str] = []
        self.key: list[str] = []

    def align(self, n: int, runtime_guard: str | None = None) -> None:
        pass  # padding is computed by _pack_format

    def flush(self) -> None:
        pass

    def prim(self, p: "_m.Primitive", expr: str) -> None:
        self.items.append(("p", p.code, p.size))
        self.args.append(expr)

    def field(self, cls: type, f: "_m.FieldSpec", obj: str, path: str) -> None:
        if (f.is_message or f.base == "string") and f.array:
            raise _Unsupported(f.name)
        if f.base == "string":
            v = self.var("v")
            pth = f"P + {path!r}"
            self.emit(f"{v} = {obj}.{f.name}")
            self.emit(f"if type({v}) is not str: {v} = ck_str({v}, {f.string_bound}, {pth})")
            b = self.var("b")
            self.emit(f"{b} = {v}.encode()")
            if f.string_bound is not None:
                self.emit(f"if len({b}) > {f.string_bound}: ck_str({v}, {f.string_bound}, {pth})")
            self.items.append(("s",))
            self.key.append(f"len({b})")
            self.args += [f"len({b}) + 1", b]
            return
        if f.array and not f.is_message:
            p = f.prim
            v = self.var("v")
            pth = f"P + {path!r}"
            fs = self.const(f, "_F")
            self.emit(f"{v} = {obj}.{f.name}")
            self.array_checks(f, v, fs, pth)
            if f.array == "fixed":
                self.items.append(("a", f.size * p.size, p.size))
                self.args.append(f"{v}.tobytes()")
                return
            n = self.var("n")
            self.emit(f"{n} = len({v})")
            self.items.append(("q", p.size))
            self.key.append(n)
            self.args += [n, f"{v}.tobytes()"]
            return
        super().field(cls, f, obj, path)


def _pack_format(items: tuple, cache: dict, key: tuple) -> struct.Struct:
    """The Struct that writes ``head`` (``key[0]`` bytes), the CDR header and a message of this shape."""
    fmt = [f"<{key[0]}s4s"]
    off = 0
    k = 1

    def pad(n: int) -> None:
        nonlocal off
        p = -off % n
        if p:
            fmt.append(f"{p}x")
            off += p

    for it in items:
        if it[0] == "p":
            pad(it[2])
            fmt.append(it[1])
            off += it[2]
        elif it[0] == "s":
            n = key[k]
            k += 1
            pad(4)
            fmt.append(f"I{n}sx")  # count (bytes + NUL), bytes, NUL
            off += 5 + n
        elif it[0] == "a":
            pad(it[2])
            fmt.append(f"{it[1]}s")
            off += it[1]
        else:  # sequence of primitives: count, then (aligned if 8-byte) elements
            n = key[k] * it[1]
            k += 1
            pad(4)
            fmt.append("I")
            off += 4
            if n and it[1] > 4:
                pad(it[1])
            fmt.append(f"{n}s")
            off += n
    if len(cache) > 1024:  # shapes of a stream repeat; unbounded variety should not grow forever
        cache.clear()
    st = cache[key] = struct.Struct("".join(fmt))
    return st


class _DecGen(_Gen):
    """Decoder source. With ``views``, numeric arrays are slices of one numpy view per dtype of the
    whole buffer (made once per message: a slice costs a third of ``np.frombuffer``); the
    buffer starts the body at ORIGIN, so every CDR-aligned array is aligned in the view too."""

    def __init__(self, glb: dict[str, Any], start_known: bool, views: bool = False) -> None:
        super().__init__(glb, start_known)
        self.views: dict[str, tuple[str, str, int]] | None = {} if views else None
        self.deferred: list[str] = []  # fixed arrays inside the pending run: assigned after its unpack

    def view(self, dtype: np.dtype, dt: str) -> str:
        key = dtype.str
        if key not in self.views:
            self.views[key] = (f"_w{len(self.views)}", dt, dtype.itemsize)
        return self.views[key][0]

    def view_lines(self) -> list[str]:
        lines = [f"    {name} = _fb(buf, {dt}, L // {size})" for name, dt, size in (self.views or {}).values()]
        return lines

    def runtime_pad(self, n: int) -> None:
        self.emit(f"off += -off & {n - 1}")

    def flush(self) -> None:
        if not self.run:
            return
        st = struct.Struct("<" + "".join(c for c, _ in self.run))
        targets = [t for _, t in self.run if t is not None]
        if self.views is not None and len(self.run) == 1 and self.run[0][0] in "?B":
            # A lone byte or bool (e.g. after a string): indexing the bytearray costs a fifth of a
            # struct call; past the end it raises IndexError, a decode error like struct.error.
            code, tgt = self.run[0]
            self.emit(f"{tgt} = buf[off]{' != 0' if code == '?' else ''}; off += 1")
            self.run = []
            return
        if targets:  # unpack_from also checks that the whole run, arrays included, is there
            self.emit(f"{', '.join(targets)}, = {self.const(st, '_S')}.unpack_from(buf, off)")
        else:
            self.emit(f"if off + {st.size} > L: raise _DE('%d bytes left, {st.size} needed' % (L - off))")
        for line in self.deferred:
            self.emit(line)
        self.emit(f"off += {st.size}")
        self.run = []
        self.deferred = []

    def prim(self, p: "_m.Primitive", target: str) -> None:
        self.align(p.size)
        self.run.append((p.code, target))
        self.advance(p.size)

    def fields(self, cls: type, obj: str) -> None:
        specs = cls._field_specs
        if not specs:
            self.prim(_m.PRIMITIVES["uint8"], "_")
            return
        for f in specs:
            self.field(cls, f, obj)

    def field(self, cls: type, f: "_m.FieldSpec", obj: str) -> None:
        tgt = f"{obj}.{f.name}"
        p = f.prim
        if f.is_message:
            sub = cls._nested[f.name]
            c = self.const(sub, "_C")
            if not f.array:
                o = self.var("o")
                self.emit(f"{tgt} = {o} = _new({c})")
                self.fields(sub, o)
                return
            n = self.count(f)
            self.flush()
            self.emit(f"if {n} > L - off: raise _DE('{f.name}: %d elements cannot fit in %d bytes' % ({n}, L - off))")
            lst = self.var("l")
            self.emit(f"{lst} = []")
            self.emit(f"for _i in range({n}):")
            self.emit(f"    x_, off = {c}._dec_any(buf, off, L); {lst}.append(x_)")
            self.emit(f"{tgt} = {lst}")
            self.mod, self.rem = 1, 0
            return
        if f.base == "string":
            if not f.array:
                n = self.var("n")
                self.prim(_m.PRIMITIVES["uint32"], n)
                self.flush()
                self.emit(f"if {n} <= 1 and off + {n} <= L: {tgt} = ''; off += {n}")
                self.emit("else:")  # _dec_str inlined; called only to raise its error
                self.emit(f"    e_ = off + {n}")
                self.emit(f"    if e_ > L or buf[e_ - 1]: _dec_str(buf, off, {n}, L)")
                self.emit(f"    {tgt} = buf[off:e_ - 1].decode(); off = e_")
                self.mod, self.rem = 1, 0
                return
            n = self.count(f)
            self.flush()
            self.emit(f"{tgt}, off = _dec_strs(buf, off, {n}, L)")
            self.mod, self.rem = 1, 0
            return
        dt = self.const(p.dtype, "_DT")
        conv = " != 0" if p.kind == "bool" else ""  # views of the decoder's private, aligned copy
        if p.kind == "bool":
            dt = self.const(np.dtype("u1"), "_DT")
        shift = {1: 0, 2: 1, 4: 2, 8: 3}[p.size]
        w = self.view(p.dtype if p.kind != "bool" else np.dtype("u1"), dt) if (
            self.views is not None and f.array) else None
        if f.array == "fixed":
            self.align(p.size)
            if w is None:
                self.flush()
            nb = f.size * p.size
            if w is None:
                self.emit(f"{tgt} = _fb(buf, {dt}, {f.size}, off){conv}; off += {nb}")
            else:  # part of the run: skipped by its unpack, sliced from the view after it
                rel = struct.calcsize("<" + "".join(c for c, _ in self.run))
                at = f"(off + {rel}) >> {shift}" if rel else f"off >> {shift}"
                self.run.append((f"{nb}x", None))
                self.deferred.append(f"{tgt} = {w}[{at}:({at}) + {f.size}]{conv}")
            self.advance(nb)
            return
        if f.array == "seq":
            n = self.count(f)
            self.flush()
            self.emit(f"if {n}:")
            self.ind += 1
            if p.size > 4:
                if self.mod >= p.size:
                    pad = (-self.rem) % p.size
                    if pad:
                        self.emit(f"off += {pad}")
                else:
                    self.runtime_pad(p.size)
            self.emit(f"if {n} * {p.size} > L - off: raise _DE('{f.name}: %d elements cannot fit in %d bytes' % ({n}, L - off))")
            if w is None:
                self.emit(f"{tgt} = _fb(buf, {dt}, {n}, off){conv}; off += {n} * {p.size}")
            else:
                self.emit(f"{tgt} = {w}[off >> {shift}:(off >> {shift}) + {n}]{conv}; off += {n} * {p.size}")
            self.ind -= 1
            self.emit("else:")
            self.emit(f"    {tgt} = _np_zeros(0, {self.const(p.dtype, '_DT')})")
            self.mod, self.rem = min(p.size, 4), 0
            return
        self.prim(p, tgt)

    def count(self, f: "_m.FieldSpec") -> str:
        """Element count of an array field: fixed size, or a uint32 read (checked against the bound)."""
        if f.array == "fixed":
            return str(f.size)
        n = self.var("n")
        self.prim(_m.PRIMITIVES["uint32"], n)
        if f.bound is not None:
            self.flush()
            self.emit(f"if {n} > {f.bound}: raise _DE('{f.name}: %d elements exceed the bound {f.bound}' % {n})")
        return n


def _enc_strs(values: list, parts: list, off: int, bound: int | None, path: str) -> int:
    pack = _U32.pack
    for i, s in enumerate(values):
        b = s.encode()
        if bound is not None and len(b) > bound:
            _m.ck_str(s, bound, f"{path}[{i}]")
        p = -off & 3
        if p:
            parts.append(_ZEROS[p])
            off += p
        parts.append(pack(len(b) + 1))
        parts.append(b)
        parts.append(b"\x00")
        off += 5 + len(b)
    return off


def _dec_str(buf: memoryview, off: int, n: int, L: int) -> tuple[str, int]:
    end = off + n
    if end > L:
        raise _m.MessageDecodeError(f"string of {n} bytes at offset {off} runs past the end ({L} bytes)")
    if n <= 1:  # serializers differ on whether "" is length 0 or 1 (a lone NUL)
        return "", end
    if buf[end - 1] != 0:
        raise _m.MessageDecodeError(f"string at offset {off} is not NUL-terminated")
    return buf[off:end - 1].decode(), end


def _dec_strs(buf: memoryview, off: int, count: int, L: int) -> tuple[list, int]:
    if count * 4 > L - off:
        raise _m.MessageDecodeError(f"{count} strings cannot fit in {L - off} bytes")
    out = []
    unpack = _U32.unpack_from
    for _ in range(count):
        off += -off & 3
        (n,) = unpack(buf, off)
        s, off = _dec_str(buf, off + 4, n, L)
        out.append(s)
    return out, off


# Message classes define no __new__; calling object's directly saves a Python frame per nested message.
_new = object.__new__


def _decode_error(cls: type, data: Any, exc: Exception, start: int = 0) -> _m.MessageDecodeError:
    try:
        what = f"{len(data) - start} bytes"
    except TypeError:
        what = f"a {type(data).__name__}"
    return _m.MessageDecodeError(f"{cls._type}: cannot decode {what}: {exc}")


_BASE_GLOBALS = {
    "_ZEROS": _ZEROS, "_nd": np.ndarray, "_fb": np.frombuffer, "_np_zeros": np.zeros,
    "_F32": _m.FLOAT32_MAX, "_DE": _m.MessageDecodeError, "_new": _new,
    "_enc_strs": _enc_strs, "_dec_str": _dec_str, "_dec_strs": _dec_strs, "_Z4": _Z4, "_PADS": _PADS,
    "_DERR": (_m.MessageDecodeError, *_DECODE_ERRORS), "_decode_error": _decode_error,
    "ck_int": _m.ck_int, "ck_float": _m.ck_float, "ck_bool": _m.ck_bool, "ck_str": _m.ck_str,
    "ck_array": _m.ck_array, "ck_str_list": _m.ck_str_list, "ck_msg": _m.ck_msg,
    "ck_msg_list": _m.ck_msg_list, "_soft_array": _m._soft_array, "_unknown": _m._unknown_kwargs,
}


def _compile(name: str, args: str, body: list[str], glb: dict, ret: str) -> Any:
    src = f"def {name}({args}):\n" + "\n".join(body + ["    " + ret]) + "\n"
    ns: dict[str, Any] = {}
    exec(compile(src, f"<cdr {name}>", "exec"), glb, ns)
    fn = ns[name]
    fn.__source__ = src  # for debugging: print(cls._enc_top.__source__)
    return fn


def _init_source(cls: type, glb: dict) -> list[str]:
    lines = []
    for f in cls._field_specs:
        key = repr(f.name)
        path = repr(f"{cls._type}.{f.name}")
        p = f.prim
        if f.is_message:
            c = f"_C_{f.name}"
            glb[c] = cls._nested[f.name]
            if f.array == "fixed":
                dflt = f"[{c}() for _ in range({f.size})]"
            elif f.array:
                dflt = "[]"
            else:
                dflt = f"{c}()"
            given = f"kw.pop({key})"
        elif f.base == "string":
            if f.array:
                d = f.default if f.default is not None else ([""] * f.size if f.array == "fixed" else [])
                glb[f"_D_{f.name}"] = d
                dflt = f"list(_D_{f.name})"
            else:
                dflt = repr(f.default if f.default is not None else "")
            given = f"kw.pop({key})"
        elif f.array:
            if f.default is not None:
                d = np.array(f.default, dtype=p.dtype)
            else:
                d = np.zeros(f.size if f.array == "fixed" else 0, dtype=p.dtype)
            glb[f"_D_{f.name}"] = d
            glb[f"_FS_{f.name}"] = f
            dflt = f"_D_{f.name}.copy()"
            given = f"_soft_array(kw.pop({key}), _FS_{f.name}, {path})"
        else:
            zero = {"int": 0, "float": 0.0, "bool": False}[p.kind]
            dflt = repr(f.default if f.default is not None else zero)
            given = f"kw.pop({key})"
        lines.append(f"    self.{f.name} = {given} if {key} in kw else {dflt}")
    lines.append("    if kw: _unknown(type(self), kw)")
    return lines


def compile_class(cls: type) -> None:
    """Attach ``__init__``, ``_enc_top``/``_enc_any`` and ``_dec_top``/``_dec_any`` to a generated class.

    ``_enc_*(msg, parts, off, path) -> off`` append the encoding to ``parts``;
    ``_dec_*(buf, off, L) -> (msg, off)`` read from the decoder's buffer (a bytearray
    whose CDR body starts at ``ORIGIN``; ``L = len(buf)``). ``_top`` variants know the
    offset starts at the body (so padding is static); ``_any`` variants are used for
    elements of arrays. ``_deserialize(data) -> msg`` is the whole decoder (header
    check, body inlined, trailing-bytes check), called by ``Message.deserialize``.
    """
    glb = dict(_BASE_GLOBALS)
    init = _compile("__init__", "self, **kw", _init_source(cls, glb), glb, "pass")
    init.__doc__ = f"Build a {cls._type}; keywords set fields ({', '.join(cls._fields) or 'none'}), others keep defaults."
    cls.__init__ = init
    for known, suffix in ((True, "top"), (False, "any")):
        eg = _EncGen(glb, known)
        eg.fields(cls, "m", "")
        eg.flush()
        setattr(cls, f"_enc_{suffix}", staticmethod(_compile(f"enc_{suffix}", "m, parts, off, P", eg.lines or ["    pass"], glb, "return off")))
        dg = _DecGen(glb, known)
        dg.emit(f"m = _new({dg.const(cls, '_C')})")
        dg.fields(cls, "m")
        dg.flush()
        setattr(cls, f"_dec_{suffix}", staticmethod(_compile(f"dec_{suffix}", "buf, off, L", dg.lines, glb, "return m, off")))
    try:
        pg = _PackGen(glb)
        pg.fields(cls, "m", "")
    except _Unsupported:
        cls._pack_frame = None
    else:
        cache: dict = {}
        items = tuple(pg.items)
        pk, build = pg.const(cache, "_PK"), pg.const(functools.partial(_pack_format, items, cache), "_PB")
        lines = pg.lines + [f"    key_ = (len(head), {''.join(k + ', ' for k in pg.key)})",
                            f"    st_ = {pk}.get(key_) or {build}(key_)"]
        args = ", ".join(["head", "b'\\x00\\x01\\x00\\x00'"] + pg.args)
        cls._pack_frame = staticmethod(_compile("pack_frame", "m, P, head", lines, glb, f"return st_.pack({args})"))
    dg = _DecGen(glb, True, views=True)
    dg.emit(f"m = _new({dg.const(cls, '_C')})")
    dg.fields(cls, "m")
    dg.flush()
    top = dg.view_lines() + dg.lines
    c = f"_C__{len(glb)}"
    glb[c] = cls
    # `start`: the message begins at data[start:] (a transport frame), saving a slice copy;
    # k pad bytes in front put the body at a multiple of 8 in the private copy.
    body = ["    try:",
            "        if start:",
            "            k = (4 - start) & 7; buf = _PADS[k] + data; off = k + start + 4",
            "        else:",
            "            buf = _Z4 + data; off = 8",
            "        L = len(buf)",
            "        if L - off < 0: raise _DE('%d bytes is shorter than the 4-byte encapsulation header' % (L - off + 4))",
            "        if buf[off - 4] != 0 or buf[off - 3] != 1: raise _DE('encapsulation header %s is not CDR little-endian (0001)' % bytes(buf[off - 4:off - 2]).hex())"]
    body += ["    " + line for line in top]
    body += ["        if L - off > 3: raise _DE('%d unexpected bytes after the message (decoded %d of %d)' % (L - off, off - 4, L - 4))",
             "    except _DERR as exc:",
             f"        raise _decode_error({c}, data, exc, start) from None"]
    cls._deserialize = staticmethod(_compile("deserialize", "data, start=0", body, glb, "return m"))


def decode(cls: type, data: bytes | bytearray | memoryview):
    """Decode CDR bytes (with encapsulation header) as ``cls``; see ``Message.deserialize``."""
    return cls._deserialize(data)
