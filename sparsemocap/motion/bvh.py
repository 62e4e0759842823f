"""BVH (Biovision hierarchy) read and write.

Reading: any channel order per joint (a joint's rotation is the product of its
rotation channels in the order listed, ``Zrotation Xrotation Yrotation`` meaning
``Rz·Rx·Ry``); position channels only on the root, where they replace the root's
``OFFSET`` components they name. ``End Site`` blocks become joints named
``<parent>_end`` (no rotation). Lengths are converted to metres by ``unit`` (metres
per file unit); by default it is detected: a rest skeleton taller than 10 file units
is taken to be in centimetres (the CMU conversions, and our own files), otherwise in
metres. Angles are degrees. A reference pose in frame 0 (as in the shared CMU BVH
conversions) is kept as a frame here; :func:`sparsemocap.motion.load_trial`, the
loader of trials everywhere else, drops it (:func:`sparsemocap.motion.data.has_reference_pose`).

Writing (:func:`write_bvh`): centimetres, degrees, root ``OFFSET 0 0 0`` with
``Xposition Yposition Zposition`` plus rotation channels; each joint keeps its own
rotation order if it has three axes (BVH-derived skeletons), else ``Zrotation
Xrotation Yrotation``; leaf joints get an ``End Site`` at their ``tip_offset``;
numbers with 10 significant digits. Reading our own file back gives the same FK
within 1e-6 m.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import quat
from .skeleton import Motion, MotionFormatError, Skeleton, quoted

_CHANNELS = {"xposition": "px", "yposition": "py", "zposition": "pz",
             "xrotation": "rx", "yrotation": "ry", "zrotation": "rz"}
_CHANNEL_NAME = {"px": "Xposition", "py": "Yposition", "pz": "Zposition",
                 "rx": "Xrotation", "ry": "Yrotation", "rz": "Zrotation"}
CM = 0.01


def _number(path, lineno, tok, what):
    try:
        v = float(tok)
    except ValueError:
        raise MotionFormatError(path, lineno, f"expected a number for {what}, got {quoted(tok)}") from None
    if not np.isfinite(v):
        raise MotionFormatError(path, lineno, f"expected a finite number for {what}, got {quoted(tok)}")
    return v


def read_bvh(path, unit: float | None = None, name: str | None = None) -> Motion:
    """Read a BVH file into a :class:`Motion` (metres, Y up as in the file).

    Parameters
    ----------
    path : path-like
    unit : float, optional
        Metres per file length unit; default detected (see module docstring).
    name : str, optional
        Default: the file's stem.

    Raises
    ------
    MotionFormatError
        Naming file and line: missing ``HIERARCHY``/``MOTION``/``Frames``/``Frame
        Time``, bad numbers, wrong value count in a frame, too few frames.
    """
    text = Path(path).read_bytes().decode("latin-1")
    lines = [ln.rstrip("\r") for ln in text.split("\n")]
    # tokens of the hierarchy part, each with its line number
    toks: list[tuple[str, int]] = []
    motion_line = None
    for lineno, line in enumerate(lines, 1):
        parts = line.split()
        if parts and parts[0].upper() == "MOTION":
            motion_line = lineno
            if len(parts) != 1:
                raise MotionFormatError(path, lineno, f"expected 'MOTION' alone on its line, got {quoted(line.strip())}")
            break
        toks.extend((p, lineno) for p in parts)
    if not toks or toks[0][0].upper() != "HIERARCHY":
        raise MotionFormatError(path, toks[0][1] if toks else 1, f"missing header: expected 'HIERARCHY' first, got {quoted(toks[0][0] if toks else 'an empty file')}")
    end_line = toks[-1][1] if toks else 1
    pos = 1

    def take(what):
        nonlocal pos
        if pos >= len(toks):
            raise MotionFormatError(path, end_line, f"file ends in the hierarchy: expected {what}")
        pos += 1
        return toks[pos - 1]

    def expect(word, what=None):
        tok, ln = take(what or repr(word))
        if tok.upper() != word.upper():
            raise MotionFormatError(path, ln, f"expected {what or repr(word)}, got {quoted(tok)}")
        return ln

    names: list[str] = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    channels: list[list[str]] = []
    end_site: list[bool] = []

    def read_offset():
        expect("OFFSET")
        vals = []
        for _ in range(3):
            t, l = take("3 OFFSET values")
            vals.append(_number(path, l, t, "OFFSET"))
        return vals

    tok, ln = take("'ROOT'")
    if tok.upper() != "ROOT":
        raise MotionFormatError(path, ln, f"expected 'ROOT', got {quoted(tok)}")
    jname, _ = take("the root's name")
    expect("{")
    names.append(jname)
    parents.append(-1)
    offsets.append(read_offset())
    channels.append([])
    end_site.append(False)
    stack: list[int] = [0]  # open joints
    while True:
        tok, ln = take("'JOINT', 'End Site', 'CHANNELS' or '}'")
        key = tok.upper()
        cur = stack[-1]
        if key == "CHANNELS":
            if channels[cur] or end_site[cur]:
                raise MotionFormatError(path, ln, f"joint {quoted(names[cur])} has a second CHANNELS line" if not end_site[cur] else "End Site has no channels")
            ntok, nln = take("the channel count")
            try:
                n = int(ntok)
            except ValueError:
                raise MotionFormatError(path, nln, f"expected a channel count, got {quoted(ntok)}") from None
            if not 0 <= n <= 6:
                raise MotionFormatError(path, nln, f"expected 0 to 6 channels, got {n}")
            chans = []
            for _ in range(n):
                ctok, cln = take(f"{n} channel names")
                c = _CHANNELS.get(ctok.lower())
                if c is None:
                    raise MotionFormatError(path, cln, f"expected a channel name (Xposition ... Zrotation), got {quoted(ctok)}")
                if c in chans:
                    raise MotionFormatError(path, cln, f"channel {ctok} listed twice for joint {quoted(names[cur])}")
                if c.startswith("p") and cur != 0:
                    raise MotionFormatError(path, cln, f"position channels are supported only on the ROOT, got {ctok} on {quoted(names[cur])}")
                chans.append(c)
            channels[cur] = chans
        elif key in ("JOINT", "END"):
            if end_site[cur]:
                raise MotionFormatError(path, ln, "End Site cannot have children")
            if key == "JOINT":
                jname, _ = take("a joint name")
            else:
                expect("Site", "'Site' after 'End'")
                jname = f"{names[cur]}_end"
                while jname in names:
                    jname += "_"
            expect("{")
            if jname in names:
                raise MotionFormatError(path, ln, f"joint name {quoted(jname)} used twice")
            names.append(jname)
            parents.append(cur)
            offsets.append(read_offset())
            channels.append([])
            end_site.append(key == "END")
            stack.append(len(names) - 1)
        elif key == "}":
            stack.pop()
            if not stack:
                break
        elif key == "ROOT":
            raise MotionFormatError(path, ln, "only one ROOT is supported")
        else:
            raise MotionFormatError(path, ln, f"expected 'JOINT', 'End Site', 'CHANNELS' or '}}', got {quoted(tok)}")
    if pos != len(toks):
        raise MotionFormatError(path, toks[pos][1], f"expected 'MOTION' after the hierarchy, got {quoted(toks[pos][0])}")
    if motion_line is None:
        raise MotionFormatError(path, len(lines), "missing 'MOTION' section after the hierarchy")

    # MOTION: Frames, Frame Time, then one line per frame
    rest = [(i + 1, lines[i].split()) for i in range(motion_line, len(lines))]
    rest = [(ln, p) for ln, p in rest if p]

    def header(k, label):
        if k >= len(rest):
            raise MotionFormatError(path, len(lines), f"file ends: expected '{label} <value>'")
        ln, p = rest[k]
        joined = " ".join(p)
        if not joined.lower().startswith(label.lower()):
            raise MotionFormatError(path, ln, f"expected '{label} <value>', got {quoted(joined)}")
        value = joined[len(label):].strip().lstrip(":").strip()
        return ln, value

    ln, v = header(0, "Frames:")
    try:
        n_frames = int(v)
    except ValueError:
        raise MotionFormatError(path, ln, f"expected an integer frame count after 'Frames:', got {quoted(v)}") from None
    if n_frames < 1:
        raise MotionFormatError(path, ln, f"expected at least one frame, got Frames: {n_frames}")
    ln, v = header(1, "Frame Time:")
    frame_time = _number(path, ln, v, "Frame Time")
    if frame_time <= 0:
        raise MotionFormatError(path, ln, f"expected a positive Frame Time, got {frame_time}")
    n_ch = sum(len(c) for c in channels)
    data_lines = rest[2:]
    if len(data_lines) < n_frames:
        raise MotionFormatError(path, len(lines), f"truncated: 'Frames: {n_frames}' but only {len(data_lines)} frame lines")
    if len(data_lines) > n_frames:
        raise MotionFormatError(path, data_lines[n_frames][0], f"more frame lines than 'Frames: {n_frames}'")
    data = np.empty((n_frames, n_ch))
    for f, (ln, p) in enumerate(data_lines):
        if len(p) != n_ch:
            raise MotionFormatError(path, ln, f"frame {f} has {len(p)} values, expected {n_ch} (the sum of the CHANNELS counts)")
        try:
            data[f] = [float(t) for t in p]
        except ValueError:
            bad = next(t for t in p if not _is_float(t))
            raise MotionFormatError(path, ln, f"expected a number in frame {f}, got {quoted(bad)}") from None
        if not np.all(np.isfinite(data[f])):
            raise MotionFormatError(path, ln, f"expected finite numbers in frame {f}")

    offsets_a = np.asarray(offsets, dtype=float)
    n_j = len(names)
    # rest-pose extent, in file units, for unit detection
    if unit is None:
        rest_pos = np.zeros((n_j, 3))
        for j in range(1, n_j):
            rest_pos[j] = rest_pos[parents[j]] + offsets_a[j]
        height = float(np.ptp(rest_pos[:, 1])) if n_j > 1 else 0.0
        unit = CM if height > 10.0 else 1.0
    rot = quat.identity((n_frames, n_j))
    translation = np.tile(offsets_a[0], (n_frames, 1))
    c = 0
    orders = []
    for j, chans in enumerate(channels):
        vals = data[:, c:c + len(chans)]
        c += len(chans)
        rcols = [k for k, ch in enumerate(chans) if ch.startswith("r")]
        order = "".join(chans[k][1] for k in rcols)
        orders.append(order)
        for k, ch in enumerate(chans):
            if ch.startswith("p"):
                translation[:, "xyz".index(ch[1])] = vals[:, k]
        if order:
            rot[:, j] = quat.from_euler(np.deg2rad(vals[:, rcols]), order)
    offsets_a = offsets_a.copy()
    offsets_a[0] = 0.0  # folded into the translation
    # "kind" names the joint-naming family: a BVH written from an ASF motion keeps ASF names
    kind = "asf" if {"root", "lradius", "rradius", "ltibia", "rtibia"} <= set(names) else "bvh"
    skel = Skeleton(names, parents, offsets_a * unit, kind=kind, rotation_orders=orders, end_site=end_site)
    fps = 1.0 / frame_time
    if abs(round(fps, 3) - fps) <= 1e-4 * fps:  # 0.00833333 s means 120 fps
        fps = round(fps, 3)
    return Motion(skel, translation * unit, rot, fps, name=Path(path).stem if name is None else name,
                  source=str(path), meta={"format": "bvh", "length_unit_m": unit, "frame_time": frame_time,
                                          "file_units": "centimetres" if unit == CM else f"{unit:g} m per unit"})


def _is_float(t):
    try:
        float(t)
        return True
    except ValueError:
        return False


def _fmt(v) -> str:
    s = f"{v:.10g}"
    return "0" if s == "-0" else s


def write_bvh(motion: Motion, path) -> Path:
    """Write ``motion`` as a BVH file (centimetres, degrees; see the module docstring).

    Returns the path written.
    """
    sk = motion.skeleton
    scale = 1.0 / CM
    path = Path(path)
    out = ["HIERARCHY"]
    orders = []
    for j in range(sk.n_joints):
        o = sk.rotation_orders[j] if sk.kind == "bvh" else ""
        orders.append(o if sorted(o) == ["x", "y", "z"] else "zxy")
    kids = [sk.children(j) for j in range(sk.n_joints)]
    written = []  # joint indices with channels, in file order

    def emit(j, depth):
        ind = "  " * depth
        if sk.end_site[j] and not kids[j]:
            out.append(f"{ind}End Site")
            out.append(f"{ind}{{")
            out.append(f"{ind}  OFFSET {' '.join(_fmt(v * scale) for v in sk.offsets[j])}")
            out.append(f"{ind}}}")
            return
        head = "ROOT" if j == 0 else "JOINT"
        out.append(f"{ind}{head} {sk.joint_names[j]}")
        out.append(f"{ind}{{")
        off = np.zeros(3) if j == 0 else sk.offsets[j]
        out.append(f"{ind}  OFFSET {' '.join(_fmt(v * scale) for v in off)}")
        rch = [_CHANNEL_NAME["r" + a] for a in orders[j]]
        ch = ([_CHANNEL_NAME[p] for p in ("px", "py", "pz")] if j == 0 else []) + rch
        out.append(f"{ind}  CHANNELS {len(ch)} {' '.join(ch)}")
        written.append(j)
        for c in kids[j]:
            emit(c, depth + 1)
        if not kids[j]:
            out.append(f"{ind}  End Site")
            out.append(f"{ind}  {{")
            out.append(f"{ind}    OFFSET {' '.join(_fmt(v * scale) for v in sk.tips[j])}")
            out.append(f"{ind}  }}")
        out.append(f"{ind}}}")

    emit(0, 0)  # recursion: skeletons are shallow
    cols = [(motion.root_translation + sk.offsets[0]) * scale]
    for j in written:
        cols.append(np.rad2deg(quat.to_euler(motion.rotations[:, j], orders[j])))
    table = np.concatenate(cols, axis=1)
    out.append("MOTION")
    out.append(f"Frames: {motion.n_frames}")
    out.append(f"Frame Time: {_fmt(1.0 / motion.fps)}")
    for row in table:
        out.append(" ".join(_fmt(v) for v in row))
    path.write_text("\n".join(out) + "\n")
    return path
