"""``wiimote_driver`` republishes ``device_calibration`` (latched) on every change, and the status
follows the MotionPlus presence: unplugged mid-stream, then re-initialised with another block."""

from __future__ import annotations

import time

import pytest
from driver_helpers import make_driver, still, stream_all
from test_nodes_e2e import graph  # noqa: F401  (the private-daemon fixture)

from sparsemocap.graph.args import parse_ros_args
from sparsemocap.graph.node import Node
from sparsemocap.graph.qos import QoSProfile, qos_profile_latched
from sparsemocap.msgs import get_message_class
from sparsemocap.sensors.hid import VirtualWiimote
from sparsemocap.sensors.wiimote import WiimoteModel

DeviceCalibration = get_message_class("sparsemocap_msgs/msg/DeviceCalibration")
WiimoteStatus = get_message_class("sparsemocap_msgs/msg/WiimoteStatus")
ZEROS15 = " 00" * 15
DEACTIVATE = bytes.fromhex("16 04 A4 00 F0 01 55" + ZEROS15)
ACTIVATE = bytes.fromhex("16 04 A6 00 FE 01 04" + ZEROS15)


def _replug_with(dev, block: bytes) -> None:
    """Another MotionPlus (another block) plugged in and activated: the remote sends a status report."""
    dev._mp_cal = block
    dev.write(ACTIVATE)


def test_driver_flags_every_calibration_change_and_presence():
    dev = VirtualWiimote(still(3.0), seed=1, paced=False, loop=True)
    d = make_driver(dev)
    assert not d.take_calibration_change()  # nothing before a connection
    assert d.connect() and d.take_calibration_change() and not d.take_calibration_change()
    first = d.calibration.motionplus_bytes
    d.poll(20)
    dev.write(DEACTIVATE)
    stream_all(d, until=lambda: not d.status.motionplus_active, timeout_s=5)
    assert not d.status.motionplus_present and d.status.motionplus_kind == ""
    assert d.take_calibration_change()
    other = WiimoteModel(dev.model.params, 77).calibration.motionplus.to_bytes()
    _replug_with(dev, other)
    stream_all(d, until=lambda: d.status.motionplus_active, timeout_s=5)
    assert d.status.motionplus_present and d.take_calibration_change()
    assert d.calibration.motionplus_bytes == other != first


def test_node_republishes_device_calibration_on_replug(graph, monkeypatch):  # noqa: F811
    address, _run = graph
    monkeypatch.setenv("SPARSEMOCAP_GRAPH", address)
    from nodes.wiimote_driver import WiimoteDriverNode

    opts = parse_ros_args(["--ros-args", "-r", "__ns:=/rw", "-p", "site:=right_wrist", "-p", "trial:=still",
                           "-p", "rest_s:=30.0", "--graph", address])
    drv = WiimoteDriverNode(opts)
    probe = Node("probe", options=parse_ros_args(["--ros-args", "--graph", address]))
    cals, status = [], []
    probe.create_subscription(DeviceCalibration, "/rw/device_calibration", cals.append, qos_profile_latched)
    probe.create_subscription(WiimoteStatus, "/rw/status", status.append, QoSProfile(depth=200))

    def spin_until(cond, what, timeout=10.0):
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                pytest.fail(f"{what} not seen within {timeout} s; calibrations {len(cals)}, statuses {len(status)}")
            drv.spin_once(0.005)
            probe.spin_once(0.005)

    try:
        spin_until(lambda: cals and cals[-1].motionplus_present, "the first device_calibration")
        first = bytes(cals[-1].motionplus_block)
        dev = drv.device
        dev.write(DEACTIVATE)  # unplugged
        spin_until(lambda: len(cals) >= 2, "device_calibration after the unplug")
        assert not cals[-1].motionplus_present
        spin_until(lambda: status and not status[-1].motionplus_present, "status: motionplus_present false")
        assert not status[-1].motionplus_active and status[-1].connected
        other = WiimoteModel(dev.model.params, 77).calibration.motionplus.to_bytes()
        _replug_with(dev, other)
        spin_until(lambda: len(cals) >= 3, "device_calibration after the re-initialisation")
        assert cals[-1].motionplus_present and bytes(cals[-1].motionplus_block) == other != first
        spin_until(lambda: status and status[-1].motionplus_present and status[-1].motionplus_active,
                   "status: motionplus present and active again")
    finally:
        probe.destroy_node()
        drv.destroy_node()
