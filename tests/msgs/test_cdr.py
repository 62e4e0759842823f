"""CDR encoding: exact bytes from the spec, agreement with an independent decoder
(mcap_ros2), round trips and fuzzing of the decoder."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from sparsemocap.graph.messages import PRIMITIVES, MessageDecodeError, MessageFieldError, MessageRegistry
from sparsemocap.msgs import get_message_class, list_message_types

HDR = b"\x00\x01\x00\x00"

# A type that exercises every code path: all primitives, fixed/unbounded/bounded
# arrays of primitives, strings and messages, an empty nested message, alignment
# after strings and after empty sequences.
ALL_MSG = """
bool a_bool
byte a_byte
char a_char
int8 a_int8
uint8 a_uint8
int16 a_int16
uint16 a_uint16
int32 a_int32
uint32 a_uint32
int64 a_int64
uint64 a_uint64
float32 a_float32
float64 a_float64
string a_string
uint8 after_string
float64 aligned_after_string
float64[] empty_then_byte
uint8 the_byte
int16[] shorts
float64[2] two
bool[3] three_flags
string[] names
string[2] pair
string<=4 short
float32[<=3] bounded
Point[] points
Point[2] two_points
std_msgs/Empty nothing
int64 last
"""
POINT_MSG = "float64 x\nfloat64 y\nuint8 tag\n"


@pytest.fixture(scope="module")
def all_types(tmp_path_factory):
    root = tmp_path_factory.mktemp("msgs")
    (root / "test_pkg").mkdir()
    (root / "std_msgs").mkdir()
    (root / "test_pkg" / "All.msg").write_text(ALL_MSG)
    (root / "test_pkg" / "Point.msg").write_text(POINT_MSG)
    (root / "std_msgs" / "Empty.msg").write_text("")
    reg = MessageRegistry([root])
    return reg.get("test_pkg/All"), reg.get("test_pkg/Point")


_DECODERS: dict = {}


def their_decode(cls, blob):
    if cls not in _DECODERS:
        _DECODERS[cls] = (generate_dynamic(cls._type, cls._schema_text)[cls._type],
                          serialize_dynamic(cls._type, cls._schema_text)[cls._type])
    return _DECODERS[cls][0](blob)


def their_encode(cls, obj):
    their_decode(cls, cls().serialize())
    return _DECODERS[cls][1](obj)


def foreign_plain(obj, cls):
    """Our class's fields read from mcap_ros2's decoded object, as plain Python."""
    out = {}
    for spec in cls._field_specs:
        v = getattr(obj, spec.name)
        if spec.is_message:
            sub = cls._nested[spec.name]
            out[spec.name] = [foreign_plain(x, sub) for x in v] if spec.array else foreign_plain(v, sub)
        elif spec.array:
            out[spec.name] = list(v)  # mcap_ros2 gives bytes for uint8 arrays
        else:
            out[spec.name] = v
    return out


def assert_plain_equal(ours, theirs, path=""):
    if isinstance(ours, dict):
        assert set(ours) == set(theirs), path
        for k in ours:
            assert_plain_equal(ours[k], theirs[k], f"{path}.{k}")
    elif isinstance(ours, list):
        assert len(ours) == len(theirs), path
        for i, (a, b) in enumerate(zip(ours, theirs)):
            assert_plain_equal(a, b, f"{path}[{i}]")
    elif isinstance(ours, float):
        assert (ours != ours and theirs != theirs) or ours == theirs, path
    else:
        assert ours == theirs, path


# ------------------------------------------------------------------ exact bytes

def test_string_message_bytes():
    String = get_message_class("std_msgs/String")
    assert String(data="hi").serialize() == HDR + struct.pack("<I", 3) + b"hi\x00"
    assert String().serialize() == HDR + struct.pack("<I", 1) + b"\x00"


def test_empty_message_is_one_zero_byte():
    assert get_message_class("std_msgs/Empty")().serialize() == HDR + b"\x00"


def test_imu_layout_pads_to_8_after_the_frame_id():
    Imu = get_message_class("sensor_msgs/Imu")
    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = -2, 7, "abcde"
    m.orientation.w = 0.5
    m.orientation_covariance[:] = np.arange(9)
    m.angular_velocity.z = 3.0
    m.linear_acceleration.y = 9.81
    m.linear_acceleration_covariance[8] = -1.0
    # header: sec, nanosec, len=6, 'abcde\0' -> 18 bytes; doubles start at 24.
    expected = (HDR + struct.pack("<iiI", -2, 7, 6) + b"abcde\x00" + b"\x00" * 6
                + struct.pack("<4d", 0, 0, 0, 0.5) + struct.pack("<9d", *range(9))
                + struct.pack("<3d", 0, 0, 3.0) + struct.pack("<9d", *[0] * 9)
                + struct.pack("<3d", 0, 9.81, 0) + struct.pack("<9d", *[0] * 8, -1.0))
    assert m.serialize() == expected
    assert Imu.deserialize(expected) == m


def test_sequence_layout_and_no_padding_for_empty_double_sequence():
    Obs = get_message_class("sparsemocap_msgs/Observation")
    m = Obs(cluster=-1, cluster_scores=[], features=[2.0], sites=["ab", "c"], still=True)
    expected = (HDR + struct.pack("<iiI", 0, 0, 1) + b"\x00"    # header, frame_id ""  -> 13
                + b"\x00" * 3 + struct.pack("<i", -1)             # cluster at 16 -> 20
                + struct.pack("<I", 0)                            # empty cluster_scores: no padding -> 24
                + struct.pack("<I", 1) + b"\x00" * 4 + struct.pack("<d", 2.0)  # count at 24, double 8-aligned at 32
                + struct.pack("<I", 2) + struct.pack("<I", 3) + b"ab\x00" + b"\x00"  # sites at 40
                + struct.pack("<I", 2) + b"c\x00" + b"\x00" * 2                    # second string 4-aligned
                + struct.pack("<I", 0) + b"\x01"                                    # limb_variation, still
                + b"\x00" * 3 + struct.pack("<I", 0))                               # empty sensed_dheading, 4-aligned
    assert m.serialize() == expected
    assert Obs.deserialize(expected) == m


# ------------------------------------------------------------------ strategies

def value_strategy(spec, cls):
    p = PRIMITIVES.get(spec.base)
    if spec.is_message:
        elem = message_strategy(cls._nested[spec.name])
    elif spec.base == "string":
        # bounds count UTF-8 bytes, so bounded strings draw ASCII
        elem = (st.text(max_size=8) if spec.string_bound is None
                else st.text(st.characters(max_codepoint=127), max_size=spec.string_bound))
    elif p.kind == "bool":
        elem = st.booleans()
    elif p.name == "char":  # ROS 2 makes char unsigned; mcap_ros2 reads it as int8, so stay in 0..127
        elem = st.integers(0, 127)
    elif p.kind == "int":
        elem = st.integers(p.lo, p.hi)
    elif p.name == "float32":
        elem = st.floats(width=32, allow_nan=False)
    else:
        elem = st.floats(allow_nan=True)
    if not spec.array:
        return elem
    lo, hi = (spec.size, spec.size) if spec.array == "fixed" else (0, spec.bound if spec.bound is not None else 5)
    lists = st.lists(elem, min_size=lo, max_size=hi)
    if spec.is_message or spec.base == "string":
        return lists
    return lists.map(lambda xs: np.array(xs, dtype=p.dtype) if xs else np.zeros(0, p.dtype))


def message_strategy(cls):
    return st.fixed_dictionaries({s.name: value_strategy(s, cls) for s in cls._field_specs}).map(lambda kw: cls(**kw))


OUR_TYPES = [get_message_class(n) for n in list_message_types()]
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("cls", OUR_TYPES, ids=lambda c: c._type)
@FAST
@given(data=st.data())
def test_third_party_decoder_reads_our_bytes(cls, data):
    m = data.draw(message_strategy(cls))
    blob = m.serialize()
    theirs = their_decode(cls, blob)
    assert_plain_equal(m.to_dict(), foreign_plain(theirs, cls))
    assert cls.deserialize(blob) == m
    assert cls.from_dict(m.to_dict()) == m


@FAST
@given(data=st.data())
def test_all_types_agree_with_third_party_both_ways(all_types, data):
    All, _ = all_types
    m = data.draw(message_strategy(All))
    blob = m.serialize()
    theirs = their_decode(All, blob)
    assert_plain_equal(m.to_dict(), foreign_plain(theirs, All))
    # and the reverse: bytes written by mcap_ros2's encoder decode to the same message
    again = their_encode(All, theirs)
    assert All.deserialize(again) == m
    assert All.from_dict(m.to_dict()) == m


# ------------------------------------------------------------------ fuzzing

FUZZ_TYPES = [get_message_class(n) for n in ("sensor_msgs/Imu", "sparsemocap_msgs/Observation",
                                              "sparsemocap_msgs/SkeletonPose", "sparsemocap_msgs/WiimoteStatus",
                                              "std_msgs/Empty")]


@pytest.mark.parametrize("cls", FUZZ_TYPES, ids=lambda c: c._type)
@settings(max_examples=150, deadline=None)
@given(blob=st.binary(max_size=400))
def test_random_bytes_raise_only_decode_errors(cls, blob):
    try:
        cls.deserialize(HDR + blob)
    except MessageDecodeError:
        pass


@settings(max_examples=100, deadline=None)
@given(data=st.data())
def test_truncated_and_mutated_messages_raise_only_decode_errors(all_types, data):
    All, _ = all_types
    blob = bytearray(data.draw(message_strategy(All)).serialize())
    cut = data.draw(st.integers(0, len(blob)))
    for i in data.draw(st.lists(st.integers(0, len(blob) - 1), max_size=4)):
        blob[i] = data.draw(st.integers(0, 255))
    try:
        All.deserialize(bytes(blob[:cut]))
    except MessageDecodeError:
        pass


def test_decode_errors_are_specific():
    Imu = get_message_class("sensor_msgs/Imu")
    good = Imu().serialize()
    with pytest.raises(MessageDecodeError, match="sensor_msgs/msg/Imu: cannot decode 2 bytes"):
        Imu.deserialize(good[:2])
    with pytest.raises(MessageDecodeError, match="not CDR little-endian"):
        Imu.deserialize(b"\x00\x00" + good[2:])
    with pytest.raises(MessageDecodeError):
        Imu.deserialize(good[:-1])
    with pytest.raises(MessageDecodeError, match="unexpected bytes after the message"):
        Imu.deserialize(good + b"\x00" * 8)
    Obs = get_message_class("sparsemocap_msgs/Observation")
    huge = bytearray(Obs().serialize())
    huge[24:28] = struct.pack("<I", 0xFFFFFFFF)  # cluster_scores count: 4 billion doubles
    with pytest.raises(MessageDecodeError, match="cannot fit"):
        Obs.deserialize(bytes(huge))
    with pytest.raises(MessageDecodeError):
        Imu.deserialize("not bytes")


def test_decoded_arrays_are_writable_copies():
    Imu = get_message_class("sensor_msgs/Imu")
    m = Imu.deserialize(Imu().serialize())
    m.orientation_covariance[0] = 1.0  # must not raise (read-only view of the buffer)
    assert m.orientation_covariance[0] == 1.0


def test_decoded_arrays_are_aligned_and_independent_of_the_input_buffer():
    Pose = get_message_class("sparsemocap_msgs/SkeletonPose")
    src = Pose(skeleton="cmu", rotations=np.arange(8.0), positions=np.arange(6.0), root_translation=[1.0, 2.0, 3.0])
    buf = bytearray(src.serialize())
    m = Pose.deserialize(buf)
    buf[:] = bytes(len(buf))  # the caller reuses its buffer
    assert m.rotations.tolist() == list(range(8)) and m.root_translation.tolist() == [1.0, 2.0, 3.0]
    for a in (m.rotations, m.positions, m.root_translation):
        assert a.flags.aligned and a.flags.writeable and a.dtype == np.float64
    m.positions[:] = -1.0  # fields do not overlap each other
    assert m.rotations.tolist() == list(range(8))


@pytest.mark.parametrize("start", range(9))
def test_decoding_in_place_at_any_offset_of_a_frame(start):
    # the transport hands the decoder a frame and the payload's offset in it (no slice copy)
    Pose = get_message_class("sparsemocap_msgs/SkeletonPose")
    src = Pose(skeleton="cmu", method="hmm", rotations=np.linspace(0, 1, 124), clip=7, category="walk")
    frame = b"/topic\x00" + b"\xab" * start + src.serialize()
    got = Pose._deserialize(frame, 7 + start)
    assert got == src and got.rotations.flags.aligned
    with pytest.raises(MessageDecodeError, match="cannot decode 3 bytes"):
        Pose._deserialize(frame[:7 + start + 3], 7 + start)


# Every field kind the one-struct encoder handles (no arrays of strings or messages), so
# that both encoders see all primitives, alignments after strings and empty sequences.
FLAT_MSG = "\n".join(line for line in ALL_MSG.splitlines()
                     if not line.startswith(("string[", "Point[")))


@pytest.fixture(scope="module")
def flat_type(tmp_path_factory):
    root = tmp_path_factory.mktemp("flat")
    (root / "test_pkg").mkdir()
    (root / "std_msgs").mkdir()
    (root / "test_pkg" / "Flat.msg").write_text(FLAT_MSG)
    (root / "std_msgs" / "Empty.msg").write_text("")
    return MessageRegistry([root]).get("test_pkg/Flat")


@FAST
@given(data=st.data())
def test_one_struct_encoder_writes_what_the_third_party_reads(flat_type, data):
    Flat = flat_type
    assert Flat._pack_frame is not None and "names" not in Flat._fields
    m = data.draw(message_strategy(Flat))
    blob = m.serialize()
    parts = [HDR]
    Flat._enc_top(m, parts, 0, Flat._type)  # the general encoder, one struct per run
    assert blob == b"".join(parts)
    assert_plain_equal(m.to_dict(), foreign_plain(their_decode(Flat, blob), Flat))
    assert Flat._pack_frame(m, Flat._type, b"/t\x00head") == b"/t\x00head" + blob  # with a transport envelope


def test_one_struct_encoder_refuses_bad_values_like_the_general_one(flat_type):
    m = flat_type()
    m.a_int16 = 40000
    with pytest.raises(MessageFieldError, match=r"test_pkg/msg/Flat.a_int16: expected int16 in \[-32768, 32767\]"):
        m.serialize()
    m.a_int16, m.a_bool = 0, 1
    with pytest.raises(MessageFieldError, match="a_bool: expected bool, got 1"):
        m.serialize()
