"""Acclaim ASF skeletons and AMC motions (the CMU format), read into a :class:`Motion`.

Semantics (as CMU's own viewer applies them):

- lengths (bone ``length``, root ``position`` and translation channels) are in ASF
  units; ``:units length L`` means a value divided by ``L`` is inches, so one unit is
  ``0.0254 / L`` metres (0.056444 m for CMU's ``length 0.45``);
- ``axis a b c XYZ`` defines the bone's axis frame ``C`` relative to the world: the
  rotations are applied in the order written (X first), ``C = Rz(c) Ry(b) Rx(a)``;
- the AMC values of a bone, in its ``dof`` order, are applied in that order too
  (``rx ry rz``: ``M = Rz Ry Rx``) about the axes of ``C``, so the bone's rotation
  relative to its parent's rest frame is ``C M C⁻¹``; the root uses its ``order`` and
  ``orientation`` the same way, and its ``position`` is added to its translation;
- the bone starts at its parent's far end; ``direction × length`` (world axes) is its far end.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from . import quat
from .skeleton import Motion, MotionFormatError, Skeleton, quoted

INCH = 0.0254
_AXES = {"x": 0, "y": 1, "z": 2}


def _lines(path) -> list[str]:
    """The file's lines, CRLF or LF alike (bytes decoded as Latin-1, which never fails)."""
    text = Path(path).read_bytes().decode("latin-1")
    return [line.rstrip("\r") for line in text.split("\n")]


def _floats(path, lineno, tokens, n=None, what="numbers"):
    if n is not None and len(tokens) != n:
        raise MotionFormatError(path, lineno, f"expected {n} {what}, got {len(tokens)}: {quoted(' '.join(tokens))}")
    out = []
    for tok in tokens:
        try:
            v = float(tok)
        except ValueError:
            raise MotionFormatError(path, lineno, f"expected a number in {what}, got {quoted(tok)}") from None
        if not np.isfinite(v):
            raise MotionFormatError(path, lineno, f"expected a finite number in {what}, got {quoted(tok)}")
        out.append(v)
    return out


def _rotation(angles_rad: np.ndarray, axes: str) -> np.ndarray:
    """Rotations applying ``angles[..., k]`` about ``axes[k]`` in the order written (first one first)."""
    if not axes:
        return quat.identity(angles_rad.shape[:-1])
    return quat.from_euler(angles_rad[..., ::-1], axes[::-1])


class AsfSkeleton:
    """A parsed ASF file (units, root and bones as written); ``to_skeleton()`` gives the metric :class:`Skeleton`."""

    def __init__(self, path, length_unit, angle_scale, root_order, root_axis, root_position, root_orientation,
                 bones, children):
        self.path = str(path)
        self.length_unit = length_unit  # metres per ASF unit
        self.angle_scale = angle_scale  # radians per ASF angle unit
        self.root_order = root_order  # e.g. ["tx","ty","tz","rx","ry","rz"]
        self.root_axis = root_axis
        self.root_position = root_position
        self.root_orientation = root_orientation
        self.bones = bones  # name -> dict(direction, length, axis, axis_order, dof, line)
        self.children = children  # name -> [child names]
        order = ["root"]
        stack = list(reversed(children.get("root", [])))
        parent = {c: "root" for c in children.get("root", [])}
        while stack:
            b = stack.pop()
            order.append(b)
            for c in reversed(children.get(b, [])):
                parent[c] = b
                stack.append(c)
        self.joint_order = order
        self.parent = parent

    def dof(self, name: str) -> list[str]:
        return self.root_order if name == "root" else self.bones[name]["dof"]

    def to_skeleton(self) -> Skeleton:
        names = self.joint_order
        idx = {n: i for i, n in enumerate(names)}
        parents = [-1] + [idx[self.parent[n]] for n in names[1:]]
        tips = np.zeros((len(names), 3))
        axes = quat.identity((len(names),))
        orders = []
        for i, n in enumerate(names):
            if n == "root":
                axes[i] = _rotation(np.asarray(self.root_orientation) * self.angle_scale, self.root_axis)
                orders.append("".join(c[1] for c in self.root_order if c.startswith("r")))
                continue
            b = self.bones[n]
            d = np.asarray(b["direction"])
            norm = np.linalg.norm(d)
            tips[i] = (d / norm if norm > 0 else d) * b["length"] * self.length_unit
            axes[i] = _rotation(np.asarray(b["axis"]) * self.angle_scale, b["axis_order"])
            orders.append("".join(c[1] for c in b["dof"]))
        offsets = np.zeros((len(names), 3))
        for i in range(1, len(names)):
            offsets[i] = tips[parents[i]]  # the root has no length: its children start at it
        return Skeleton(names, parents, offsets, kind="asf", tips=tips, rest_axes=axes, rotation_orders=orders)


def read_asf(path, length_unit: float | None = None) -> AsfSkeleton:
    """Parse an ASF skeleton file.

    Parameters
    ----------
    path : path-like
    length_unit : float, optional
        Metres per ASF length unit; default ``0.0254 / L`` from ``:units length L``
        (inches if ``:units`` gives no length).

    Raises
    ------
    MotionFormatError
        Naming file and line, for missing sections, bad numbers, unknown bones.
    """
    lines = _lines(path)
    section = None
    units = {}
    root = {}
    bones: dict[str, dict] = {}
    children: dict[str, list[str]] = {}
    bone = None
    seen = set()
    in_hier = False
    for lineno, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        tokens = line.split()
        if tokens[0].startswith(":"):
            if bone is not None:
                raise MotionFormatError(path, lineno, f"expected 'end' closing bone {quoted(bone.get('name'))} before {tokens[0]}")
            section = tokens[0].lower()
            seen.add(section)
            continue
        key = tokens[0].lower()
        if section == ":units":
            if len(tokens) != 2:
                raise MotionFormatError(path, lineno, f"expected '<quantity> <value>' in :units, got {quoted(line)}")
            units[key] = (tokens[1], lineno)
        elif section == ":root":
            if key in ("order", "axis"):
                root[key] = (tokens[1:], lineno)
            elif key in ("position", "orientation"):
                root[key] = _floats(path, lineno, tokens[1:], 3, f"root {key} values")
        elif section == ":bonedata":
            if key == "begin":
                if bone is not None:
                    raise MotionFormatError(path, lineno, "expected 'end' before the next 'begin'")
                bone = {"line": lineno, "dof": []}
            elif key == "end":
                if bone is None:
                    raise MotionFormatError(path, lineno, "'end' without 'begin'")
                for field in ("name", "direction", "length", "axis"):
                    if field not in bone:
                        raise MotionFormatError(path, bone["line"], f"bone {quoted(bone.get('name', '?'))} has no {quoted(field)} line")
                if bone["name"] in bones or bone["name"] == "root":
                    raise MotionFormatError(path, bone["line"], f"bone {quoted(bone['name'])} defined twice")
                bones[bone["name"]] = bone
                bone = None
            elif bone is None:
                raise MotionFormatError(path, lineno, f"expected 'begin' in :bonedata, got {quoted(line)}")
            elif key == "name":
                if len(tokens) != 2:
                    raise MotionFormatError(path, lineno, f"expected 'name <bone>', got {quoted(line)}")
                bone["name"] = tokens[1]
            elif key == "direction":
                bone["direction"] = _floats(path, lineno, tokens[1:], 3, "direction values")
            elif key == "length":
                bone["length"] = _floats(path, lineno, tokens[1:], 1, "length value")[0]
            elif key == "axis":
                if len(tokens) != 5 or sorted(tokens[4].lower()) != ["x", "y", "z"]:
                    raise MotionFormatError(path, lineno, f"expected 'axis <a> <b> <c> <order like XYZ>', got {quoted(line)}")
                bone["axis"] = _floats(path, lineno, tokens[1:4], 3, "axis angles")
                bone["axis_order"] = tokens[4].lower()
            elif key == "dof":
                dof = [t.lower() for t in tokens[1:]]
                bad = [t for t in dof if t not in ("rx", "ry", "rz")]
                if bad:
                    raise MotionFormatError(path, lineno, f"expected rotation dof (rx ry rz), got {quoted(' '.join(bad))} (translation/length dof are not supported)")
                bone["dof"] = dof
        elif section == ":hierarchy":
            if key == "begin":
                in_hier = True
            elif key == "end":
                in_hier = False
            elif not in_hier:
                raise MotionFormatError(path, lineno, f"expected 'begin' in :hierarchy, got {quoted(line)}")
            else:
                for name in tokens:
                    if name != "root" and name not in bones:
                        raise MotionFormatError(path, lineno, f"unknown bone {quoted(name)} in :hierarchy; bones defined: {', '.join(bones) or 'none'}")
                if tokens[0] in children:
                    raise MotionFormatError(path, lineno, f"bone {quoted(tokens[0])} listed twice as a parent")
                children[tokens[0]] = tokens[1:]
    if bone is not None:
        raise MotionFormatError(path, len(lines), f"file ends inside bone {quoted(bone.get('name', '?'))} (expected 'end')")
    for sec in (":root", ":bonedata", ":hierarchy"):
        if sec not in seen:
            raise MotionFormatError(path, None, f"missing {sec} section (an ASF file needs :root, :bonedata and :hierarchy)")
    # every bone must be reached exactly once from the root
    reached: dict[str, int] = {}
    stack = ["root"]
    while stack:
        b = stack.pop()
        for c in children.get(b, []):
            if c in reached or c == "root":
                raise MotionFormatError(path, None, f"bone {quoted(c)} has more than one parent in :hierarchy (or forms a cycle)")
            reached[c] = 1
            stack.append(c)
    missing = [b for b in bones if b not in reached]
    if missing:
        raise MotionFormatError(path, None, f"bones not connected to the root in :hierarchy: {', '.join(missing)}")

    if length_unit is None:
        if "length" in units:
            v = _floats(path, units["length"][1], [units["length"][0]], 1, ":units length")[0]
            if v <= 0:
                raise MotionFormatError(path, units["length"][1], f"expected a positive :units length, got {v}")
            length_unit = INCH / v
        else:
            length_unit = INCH
    angle = units.get("angle", ("deg", None))
    if angle[0].lower() not in ("deg", "rad"):
        raise MotionFormatError(path, angle[1], f"expected ':units angle deg' or 'rad', got {quoted(angle[0])}")
    angle_scale = np.pi / 180.0 if angle[0].lower() == "deg" else 1.0
    order_tokens, order_line = root.get("order", (["tx", "ty", "tz", "rx", "ry", "rz"], None))
    root_order = [t.lower() for t in order_tokens]
    if sorted(root_order) != sorted(set(root_order)) or set(root_order) - {"tx", "ty", "tz", "rx", "ry", "rz"}:
        raise MotionFormatError(path, order_line, f"expected root order of distinct TX TY TZ RX RY RZ, got {quoted(' '.join(order_tokens))}")
    axis_tokens, axis_line = root.get("axis", (["XYZ"], None))
    if len(axis_tokens) != 1 or sorted(axis_tokens[0].lower()) != ["x", "y", "z"]:
        raise MotionFormatError(path, axis_line, f"expected root 'axis' like XYZ, got {quoted(' '.join(axis_tokens))}")
    return AsfSkeleton(path, length_unit, angle_scale, root_order, axis_tokens[0].lower(),
                       root.get("position", [0.0, 0.0, 0.0]), root.get("orientation", [0.0, 0.0, 0.0]),
                       bones, children)


_FRAME = re.compile(r"^\d+$")


def _fast_amc(lines, movable, width):
    """Vectorised reading of a well-formed AMC (every frame lists the same bones in the same
    order), as CMU writes them; None if anything is unusual, and the careful line-by-line
    reader then finds and reports the problem."""
    header = set()
    k = 0
    for k, raw in enumerate(lines):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(":"):
            header.add(line.split()[0].upper())
            continue
        break
    if not header <= {":FULLY-SPECIFIED", ":DEGREES", ":RADIANS"} or ":FULLY-SPECIFIED" not in header \
            or not header & {":DEGREES", ":RADIANS"}:
        return None
    body = [ln.strip() for ln in lines[k:]]
    body = [ln for ln in body if ln and not ln.startswith("#")]
    per = len(movable) + 1
    if not body or len(body) % per:
        return None
    n = len(body) // per
    if not all(_FRAME.match(x) for x in body[0::per]):
        return None
    nums = [int(x) for x in body[0::per]]
    if nums != list(range(nums[0], nums[0] + n)):
        return None
    order = [b.split(None, 1)[0] for b in body[1:per]]
    if sorted(order) != sorted(movable):
        return None
    cols = {}
    for i, bone in enumerate(order):
        split = [x.split(None, 1) for x in body[1 + i::per]]
        if any(p[0] != bone for p in split):
            return None
        try:
            toks = " ".join(p[1] if len(p) > 1 else "" for p in split).split()
            vals = np.fromiter(map(float, toks), dtype=float, count=len(toks))
        except ValueError:
            return None
        if vals.size != n * width[bone] or not np.all(np.isfinite(vals)):
            return None
        cols[bone] = vals.reshape(n, width[bone])
    return np.concatenate([cols[b] for b in movable], axis=1), header


def read_amc(path, asf: AsfSkeleton, fps: float = 120.0, name: str | None = None) -> Motion:
    """Read an AMC motion of skeleton ``asf`` (see :func:`read_asf`).

    Every frame must list every bone that has degrees of freedom (and the root) once,
    with as many values as its ``dof``; frame numbers must count up by one.

    Raises
    ------
    MotionFormatError
        Naming file and line: missing ``:FULLY-SPECIFIED``/``:DEGREES`` header,
        unknown bone, wrong value count, bad number, truncated frame.
    """
    lines = _lines(path)
    movable = [n for n in asf.joint_order if n == "root" or asf.bones[n]["dof"]]
    width = {n: len(asf.dof(n)) for n in movable}
    col = {}
    c = 0
    for n in movable:
        col[n] = c
        c += width[n]
    total = c
    header = set()
    rows: list[list[float]] = []
    row: list[float] | None = None
    listed: set[str] = set()
    frame_no = None
    frame_line = 0

    def close_frame(at_line):
        if row is not None and len(listed) != len(movable):
            missing = [n for n in movable if n not in listed]
            raise MotionFormatError(path, at_line, f"frame {frame_no} (line {frame_line}) is truncated: expected lines for {', '.join(missing)}")

    data = _fast_amc(lines, movable, width)
    for lineno, raw in enumerate(lines if data is None else (), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(":"):
            if row is not None:
                raise MotionFormatError(path, lineno, f"expected bone data or a frame number, got header {quoted(line)} after the first frame")
            key = line.split()[0].upper()
            if key not in (":FULLY-SPECIFIED", ":DEGREES", ":RADIANS"):
                raise MotionFormatError(path, lineno, f"unknown AMC header {quoted(line)} (expected :FULLY-SPECIFIED, :DEGREES or :RADIANS)")
            header.add(key)
            continue
        if _FRAME.match(line):
            if row is None and not (":FULLY-SPECIFIED" in header and header & {":DEGREES", ":RADIANS"}):
                raise MotionFormatError(path, lineno, "missing header: expected ':FULLY-SPECIFIED' and ':DEGREES' (or ':RADIANS') lines before the first frame")
            close_frame(lineno)
            n = int(line)
            if frame_no is not None and n != frame_no + 1:
                raise MotionFormatError(path, lineno, f"expected frame number {frame_no + 1}, got {n}")
            frame_no, frame_line = n, lineno
            row = [0.0] * total
            rows.append(row)
            listed = set()
            continue
        tokens = line.split()
        if row is None:
            raise MotionFormatError(path, lineno, f"expected a frame number before bone data, got {quoted(line)}")
        bone = tokens[0]
        if bone not in width:
            known = ", ".join(movable)
            raise MotionFormatError(path, lineno, f"unknown bone {quoted(bone)} in frame {frame_no} (bones with dof in {Path(asf.path).name}: {known})")
        if bone in listed:
            raise MotionFormatError(path, lineno, f"bone {quoted(bone)} listed twice in frame {frame_no}")
        vals = _floats(path, lineno, tokens[1:], width[bone], f"values for {quoted(bone)} (dof {' '.join(asf.dof(bone))})")
        row[col[bone]:col[bone] + width[bone]] = vals
        listed.add(bone)
    if data is None:
        if row is None:
            raise MotionFormatError(path, len(lines), "no frames (expected a frame number line such as '1')")
        close_frame(len(lines))
        data = np.asarray(rows, dtype=float)
    else:
        header = data[1]
        data = data[0]
    angle = np.pi / 180.0 if ":DEGREES" in header else 1.0
    skel = asf.to_skeleton()
    n_frames = data.shape[0]
    rot = quat.identity((n_frames, skel.n_joints))
    translation = np.tile(np.asarray(asf.root_position, dtype=float), (n_frames, 1))
    for j, bname in enumerate(skel.joint_names):
        if bname not in col:
            continue
        dof = asf.dof(bname)
        vals = data[:, col[bname]:col[bname] + len(dof)]
        rcols = [k for k, d in enumerate(dof) if d.startswith("r")]
        for k, d in enumerate(dof):
            if d.startswith("t"):
                translation[:, _AXES[d[1]]] += vals[:, k]
        m = _rotation(vals[:, rcols] * angle, "".join(dof[k][1] for k in rcols))
        cq = skel.rest_axes[j]
        rot[:, j] = quat.mul(quat.mul(cq, m), quat.conj(cq))
    name = Path(path).stem if name is None else name
    return Motion(skel, translation * asf.length_unit, rot, fps, name=name, source=str(path),
                  meta={"format": "amc", "asf": asf.path, "length_unit_m": asf.length_unit,
                        "file_units": f"ASF units ({asf.length_unit:.6f} m each), {'degrees' if angle != 1.0 else 'radians'}"})
