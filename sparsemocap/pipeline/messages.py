"""Conversions between the pipeline's arrays and the graph's messages (no maths here)."""

from __future__ import annotations

import numpy as np

from sparsemocap.msgs import get_message_class

__all__ = ["Imu", "Observation", "DecodedPaths", "SkeletonPose", "SensorWindow", "Header", "Time", "String",
           "stamp_of", "header", "pose_messages", "pose_arrays", "imu_message", "imu_arrays"]

Imu = get_message_class("sensor_msgs/Imu")
Observation = get_message_class("sparsemocap_msgs/Observation")
DecodedPaths = get_message_class("sparsemocap_msgs/DecodedPaths")
SkeletonPose = get_message_class("sparsemocap_msgs/SkeletonPose")
SensorWindow = get_message_class("sparsemocap_msgs/SensorWindow")
Header = get_message_class("std_msgs/Header")
Time = get_message_class("builtin_interfaces/Time")
String = get_message_class("std_msgs/String")
Vector3 = get_message_class("geometry_msgs/Vector3")

_NO_ORIENTATION = [-1.0] + [0.0] * 8


def stamp_of(msg) -> int:
    """Header stamp of ``msg``, ns."""
    return int(msg.header.stamp.to_ns())


def header(stamp_ns: int, frame_id: str = "") -> object:
    return Header(stamp=Time.from_ns(int(stamp_ns)), frame_id=frame_id)


def imu_message(stamp_ns: int, site: str, accel, gyro):
    """sensor_msgs/Imu of one calibrated sample (accel m/s², gyro rad/s), orientation marked not estimated."""
    a, g = np.asarray(accel, float), np.asarray(gyro, float)
    return Imu(header=header(stamp_ns, site), orientation_covariance=_NO_ORIENTATION,
               angular_velocity=Vector3(x=float(g[0]), y=float(g[1]), z=float(g[2])),
               linear_acceleration=Vector3(x=float(a[0]), y=float(a[1]), z=float(a[2])))


def imu_arrays(msg) -> tuple[np.ndarray, np.ndarray]:
    """(accel (3,) m/s², gyro (3,) rad/s) of a sensor_msgs/Imu; NaN for a field the message says is not measured.

    A covariance whose first element is −1 marks its field as absent (the
    ``sensor_msgs/Imu`` convention): the calibrator sends that for the gyro of a
    remote without a working MotionPlus. Its zeros must not pass for a still
    wrist, so they come out as NaN, which every consumer refuses as not finite.
    """
    a, g = msg.linear_acceleration, msg.angular_velocity
    accel, gyro = np.array([a.x, a.y, a.z]), np.array([g.x, g.y, g.z])
    if msg.linear_acceleration_covariance[0] == -1.0:
        accel[:] = np.nan
    if msg.angular_velocity_covariance[0] == -1.0:
        gyro[:] = np.nan
    return accel, gyro


def pose_messages(stamps_ns, rotations, root, positions, *, method: str, skeleton: str = "", clip: int = -1,
                  category: str = "", stopped: bool = False) -> list:
    """One SkeletonPose per frame (rotations (k, J, 4), root (k, 3) m, positions (k, J, 3) m)."""
    out = []
    for k in range(len(rotations)):
        out.append(SkeletonPose(header=header(int(stamps_ns[k]), "world"), skeleton=skeleton, method=method,
                                root_translation=np.asarray(root[k], float),
                                rotations=np.asarray(rotations[k], float).ravel(),
                                positions=np.asarray(positions[k], float).ravel(),
                                clip=int(clip), category=category, stopped=bool(stopped)))
    return out


def pose_arrays(msg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rotations (J, 4), root (3,) m, positions (J, 3) m) of a SkeletonPose."""
    rot = np.asarray(msg.rotations, float).reshape(-1, 4)
    return rot, np.asarray(msg.root_translation, float), np.asarray(msg.positions, float).reshape(-1, 3)
