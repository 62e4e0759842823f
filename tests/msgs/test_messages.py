"""Message classes from .msg files: names, defaults, checks, dict form, parsing."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from sparsemocap.graph.messages import (
    MessageDefinitionError, MessageFieldError, MessageRegistry, parse_msg)
from sparsemocap.msgs import get_message_class, list_message_types

Imu = get_message_class("sensor_msgs/msg/Imu")
Header = get_message_class("std_msgs/Header")
Time = get_message_class("builtin_interfaces/Time")
Quaternion = get_message_class("geometry_msgs/Quaternion")
Vector3 = get_message_class("geometry_msgs/Vector3")
WiimoteRaw = get_message_class("sparsemocap_msgs/WiimoteRaw")
Observation = get_message_class("sparsemocap_msgs/Observation")
SkeletonPose = get_message_class("sparsemocap_msgs/SkeletonPose")
WiimoteStatus = get_message_class("sparsemocap_msgs/WiimoteStatus")

REQUIRED = [
    "builtin_interfaces/msg/Time", "builtin_interfaces/msg/Duration", "std_msgs/msg/Header", "std_msgs/msg/Bool",
    "std_msgs/msg/String", "std_msgs/msg/Empty", "std_msgs/msg/Float64", "geometry_msgs/msg/Vector3",
    "geometry_msgs/msg/Quaternion", "geometry_msgs/msg/Point", "sensor_msgs/msg/Imu",
    "sparsemocap_msgs/msg/WiimoteRaw", "sparsemocap_msgs/msg/ButtonEvent", "sparsemocap_msgs/msg/WiimoteStatus",
    "sparsemocap_msgs/msg/CalibrationStatus", "sparsemocap_msgs/msg/Observation",
    "sparsemocap_msgs/msg/DecodedPaths", "sparsemocap_msgs/msg/SkeletonPose",
]


def test_every_required_type_is_defined():
    assert set(REQUIRED) <= set(list_message_types())


def test_short_and_long_names_give_the_same_class():
    assert get_message_class("sensor_msgs/Imu") is Imu
    assert Imu._type == "sensor_msgs/msg/Imu"


def test_unknown_type_names_the_known_types():
    with pytest.raises(LookupError, match=r"unknown message type 'sensor_msgs/Imuu'.*sensor_msgs/msg/Imu"):
        get_message_class("sensor_msgs/Imuu")
    with pytest.raises(LookupError, match="known types"):
        get_message_class("not a type")


def test_imu_fields_match_ros2_order():
    assert list(Imu._fields) == [
        "header", "orientation", "orientation_covariance", "angular_velocity", "angular_velocity_covariance",
        "linear_acceleration", "linear_acceleration_covariance"]
    assert Imu._fields["orientation_covariance"] == "float64[9]"
    assert Imu._fields["header"] == "std_msgs/Header"
    assert Observation._fields["sites"] == "string[]"


def test_defaults():
    m = Imu()
    assert m.header.stamp.sec == 0 and m.header.stamp.nanosec == 0 and m.header.frame_id == ""
    assert (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w) == (0.0, 0.0, 0.0, 1.0)
    assert m.orientation_covariance.dtype == np.float64 and m.orientation_covariance.shape == (9,)
    assert not m.orientation_covariance.any()
    r = WiimoteRaw()
    assert r.accel_counts.dtype == np.uint16 and r.accel_counts.shape == (3,)
    assert r.gyro_slow.dtype == np.bool_ and r.gyro_slow.shape == (3,)
    o = Observation()
    assert o.features.shape == (0,) and o.sites == [] and o.still is False
    # defaults are fresh objects, not shared between instances
    a, b = Imu(), Imu()
    a.orientation_covariance[0] = 1.0
    a.header.frame_id = "x"
    assert b.orientation_covariance[0] == 0.0 and b.header.frame_id == ""


def test_keywords_and_list_conversion():
    m = SkeletonPose(skeleton="cmu", rotations=[1, 0, 0, 0], root_translation=(1.0, 2.0, 3.0))
    assert m.rotations.dtype == np.float64 and m.rotations.tolist() == [1.0, 0.0, 0.0, 0.0]
    assert m.root_translation.tolist() == [1.0, 2.0, 3.0]


def test_unknown_keyword_is_named():
    with pytest.raises(TypeError, match=r"sensor_msgs/msg/Imu: unknown field 'orientaton'"):
        Imu(orientaton=Quaternion())


def test_constants_are_class_attributes():
    assert WiimoteRaw.BUTTON_A == 8 and WiimoteRaw.BUTTON_PLUS == 0x1000
    assert "BUTTON_A" not in WiimoteRaw._fields


@pytest.mark.parametrize("build, message", [
    (lambda: Imu(orientation_covariance=np.zeros(8)),
     "sensor_msgs/msg/Imu.orientation_covariance: expected 9 float64 values, got 8"),
    (lambda: Imu(header=Header(stamp=Time(sec=2**31))),
     "sensor_msgs/msg/Imu.header.stamp.sec: expected int32 in [-2147483648, 2147483647], got 2147483648"),
    (lambda: Imu(header=Header(stamp=Time(nanosec=-1))),
     "sensor_msgs/msg/Imu.header.stamp.nanosec: expected uint32 in [0, 4294967295], got -1"),
    (lambda: Imu(header=Header(frame_id=3)),
     "sensor_msgs/msg/Imu.header.frame_id: expected string, got 3 (int)"),
    (lambda: Imu(orientation=Vector3()),
     "sensor_msgs/msg/Imu.orientation: expected geometry_msgs/msg/Quaternion, got"),
    (lambda: Imu(linear_acceleration=Vector3(y="9.81")),
     "sensor_msgs/msg/Imu.linear_acceleration.y: expected float64 (a number), got '9.81' (str)"),
    (lambda: WiimoteRaw(accel_counts=[0, 70000, 1]),
     "sparsemocap_msgs/msg/WiimoteRaw.accel_counts: expected uint16 values in [0, 65535], got 70000"),
    (lambda: WiimoteRaw(accel_counts=[0.5, 1, 2]),
     "sparsemocap_msgs/msg/WiimoteRaw.accel_counts: expected 3 uint16 values (integers), got an array of float64"),
    (lambda: WiimoteRaw(sequence=1.0),
     "sparsemocap_msgs/msg/WiimoteRaw.sequence: expected uint32 (an integer), got 1.0 (float)"),
    (lambda: WiimoteRaw(motionplus_valid=1),
     "sparsemocap_msgs/msg/WiimoteRaw.motionplus_valid: expected bool, got 1 (int)"),
    (lambda: WiimoteStatus(battery=1e39),
     "sparsemocap_msgs/msg/WiimoteStatus.battery: expected float32"),
    (lambda: Observation(sites=["a", 2]),
     r"sparsemocap_msgs/msg/Observation.sites[1]: expected string, got 2 (int)"),
    (lambda: Observation(features=np.zeros((2, 2))),
     "sparsemocap_msgs/msg/Observation.features: expected a sequence of float64 (a 1-D array), got an array of shape (2, 2)"),
])
def test_bad_values_are_refused_by_field(build, message):
    msg = build()
    with pytest.raises(MessageFieldError) as info:
        msg.serialize()
    assert str(info.value).startswith(message)
    assert isinstance(info.value, ValueError)


def test_values_that_fit_are_accepted():
    m = Imu(linear_acceleration=Vector3(x=np.float32(1.5), y=2, z=float("nan")))
    m.header.stamp.sec = np.int64(5)
    Imu.deserialize(m.serialize())  # numpy scalars and ints in float fields are fine; NaN is a float
    WiimoteRaw(accel_counts=np.array([1023, 0, 5], dtype=np.int64)).serialize()
    WiimoteStatus(battery=float("inf")).serialize()


def test_equality_by_value():
    a = SkeletonPose(rotations=[1.0, float("nan")], skeleton="s")
    b = SkeletonPose(rotations=[1.0, float("nan")], skeleton="s")
    assert a == b
    b.rotations[0] = 2.0
    assert a != b
    assert Imu() != Header()
    assert Quaternion() == Quaternion(w=1.0)


def test_to_dict_is_plain_python_and_round_trips():
    m = Observation(cluster=3, features=[0.5, -1.0], sites=["left_wrist"], still=True)
    m.header.stamp.sec = 7
    d = m.to_dict()
    assert d == {"header": {"stamp": {"sec": 7, "nanosec": 0}, "frame_id": ""}, "cluster": 3,
                 "cluster_scores": [], "features": [0.5, -1.0], "sites": ["left_wrist"],
                 "limb_variation": [], "still": True, "sensed_dheading": []}
    assert type(d["features"]) is list
    assert Observation.from_dict(d) == m


def test_from_dict_coerces_and_names_errors():
    v = Vector3.from_dict({"x": 1, "y": 2.5})
    assert v.x == 1.0 and type(v.x) is float and v.z == 0.0
    with pytest.raises(MessageFieldError, match=r"sensor_msgs/msg/Imu\.header: unknown field 'stampp'"):
        Imu.from_dict({"header": {"stampp": {}}})
    with pytest.raises(MessageFieldError, match=r"sensor_msgs/msg/Imu\.orientation_covariance: expected 9 float64 values, got 2"):
        Imu.from_dict({"orientation_covariance": [1, 2]})
    with pytest.raises(MessageFieldError, match=r"std_msgs/msg/Bool\.data: expected bool"):
        get_message_class("std_msgs/Bool").from_dict({"data": "yes"})


def test_schema_text_layout_and_hash():
    text = Imu._schema_text
    blocks = text.split("\n" + "=" * 80 + "\n")
    assert blocks[0].rstrip("\n") == Imu._spec.text.rstrip("\n")
    names = [b.splitlines()[0] for b in blocks[1:]]
    assert sorted(names) == sorted(["MSG: std_msgs/Header", "MSG: builtin_interfaces/Time",
                                    "MSG: geometry_msgs/Quaternion", "MSG: geometry_msgs/Vector3"])
    assert len(Imu._type_hash) == 16 and Imu._type_hash != Header._type_hash
    # The hash is a function of the schema text alone: a registry built from the text agrees.
    again = MessageRegistry.from_schema("sensor_msgs/msg/Imu", text).get("sensor_msgs/Imu")
    assert again._type_hash == Imu._type_hash and again._schema_text == text


def test_time_helpers():
    t = Time.from_ns(-1)
    assert (t.sec, t.nanosec) == (-1, 999_999_999) and t.to_ns() == -1
    assert math.isclose(Time(sec=2, nanosec=500_000_000).to_sec(), 2.5)


def test_pickle_round_trip():
    m = SkeletonPose(skeleton="cmu", positions=[1.0, 2.0, 3.0])
    assert pickle.loads(pickle.dumps(m)) == m


# --------------------------------------------------------------- .msg parsing

def test_parser_reads_types_arrays_defaults_constants():
    text = """# comment line
int8 A=-3
string GREETING="hello # not a comment"
float64 x 1.5      # trailing comment
int32[] seq
uint8[4] fixed [1, 2, 3, 4]
string<=5 short
float32[<=3] bounded
Other nested
other_pkg/Thing[] things
"""
    spec = parse_msg(text, "pkg/Foo", "Foo.msg")
    assert spec.constants == {"A": -3, "GREETING": "hello # not a comment"}
    f = {s.name: s for s in spec.fields}
    assert f["x"].default == 1.5 and f["x"].array is None
    assert (f["seq"].array, f["seq"].size) == ("seq", None)
    assert (f["fixed"].array, f["fixed"].size, f["fixed"].default) == ("fixed", 4, [1, 2, 3, 4])
    assert f["short"].string_bound == 5
    assert (f["bounded"].array, f["bounded"].bound) == ("seq", 3)
    assert f["nested"].base == "pkg/msg/Other"
    assert f["things"].base == "other_pkg/msg/Thing"
    assert spec.dependencies == ["pkg/msg/Other", "other_pkg/msg/Thing"]


@pytest.mark.parametrize("text, message", [
    ("int32 x\nfloat64 x\n", "Foo.msg:2: duplicate field 'x'"),
    ("int32 X\n", "Foo.msg:1: field name must be lower case"),
    ("uint8 A=300\n", "Foo.msg:1: expected a uint8 value, got '300'"),
    ("int32[0] a\n", "Foo.msg:1: fixed array 'a' must have at least one element"),
    ("float64[2] a [1]\n", "Foo.msg:1: default of 'a' needs 2 values, got 1"),
    ("justonetoken\n", "Foo.msg:1: expected 'TYPE NAME [DEFAULT]'"),
    ("wstring w\n", "Foo.msg:1: wstring is not supported"),
])
def test_parser_errors_name_file_and_line(text, message):
    with pytest.raises(MessageDefinitionError) as info:
        parse_msg(text, "pkg/Foo", "Foo.msg")
    assert str(info.value).startswith(message)


def test_registry_from_directory_with_missing_dependency(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "A.msg").write_text("B b\n")
    reg = MessageRegistry([tmp_path])
    with pytest.raises(MessageDefinitionError, match="field 'b' has unknown type pkg/B"):
        reg.get("pkg/A")


def test_registry_defaults_from_msg(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "D.msg").write_text('int16 a -7\nstring s "hi"\nbool[2] flags [true, false]\nstring[] names ["x", "y"]\n')
    D = MessageRegistry([tmp_path]).get("pkg/D")
    d = D()
    assert d.a == -7 and d.s == "hi" and d.flags.tolist() == [True, False] and d.names == ["x", "y"]
