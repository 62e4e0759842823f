"""Invalid ``wiimote_driver`` parameters stop start-up with a ParameterError (exit 78) naming the parameter and its range."""

from __future__ import annotations

import pytest
from driver_helpers import opener, still
from test_nodes_e2e import graph  # noqa: F401  (the private-daemon fixture)

from sparsemocap.graph.args import parse_ros_args
from sparsemocap.graph.params import ParameterError
from sparsemocap.sensors.driver import WiimoteDriver
from sparsemocap.sensors.hid import Faults, VirtualWiimote

BAD = [
    ("backoff_initial_s:=0.0", r"parameter 'backoff_initial_s' must be a float > 0\. Got 0\.0"),
    ("backoff_max_s:=0.1", r"parameter 'backoff_max_s' must be a float >= backoff_initial_s \(0\.2\)\. Got 0\.1"),
    ("status_period_s:=0.0", r"parameter 'status_period_s' must be a float > 0\. Got 0\.0"),
    ("battery_period_s:=-1.0", r"parameter 'battery_period_s' must be a float >= 0"),
    ("leds:=16", r"parameter 'leds' must be an int in the range \[0, 15\].*Got 16"),
    ("faults:={disconnect_at: abc}", r"parameter 'faults': The 'disconnect_at' fault .* must be a device time in seconds >= 0.*Got 'abc'"),
    ("faults:={drop_prob: 2}", r"parameter 'faults': The 'drop_prob' fault .* must be a probability in the range \[0, 1\]\. Got 2"),
    ("faults:={tr: 1}", r"parameter 'faults': The 'tr' fault .* must be a bool"),
]


@pytest.mark.parametrize("param,match", BAD, ids=[b[0] for b in BAD])
def test_bad_parameter_is_a_parameter_error(graph, param, match):  # noqa: F811
    address, _run = graph
    from nodes.wiimote_driver import WiimoteDriverNode

    opts = parse_ros_args(["--ros-args", "-p", "trial:=still", "-p", param, "--graph", address])
    with pytest.raises(ParameterError, match=match):
        WiimoteDriverNode(opts)


def test_bad_parameter_exits_78_without_a_traceback(graph):  # noqa: F811
    _address, run = graph
    for param in ("leds:=16", "faults:='{drop_prob: 2}'"):
        p = run("wiimote_driver", "-p", "trial:=still", "-p", param)
        out, _ = p.communicate(timeout=60)
        assert p.returncode == 78, out
        assert "Traceback" not in out and param.split(":=")[0] in out


@pytest.mark.parametrize("kw,match", [
    (dict(leds=16), r"'leds' parameter of WiimoteDriver must be an int in the range \[0, 15\]"),
    (dict(backoff_initial_s=0.0), r"'backoff_initial_s' parameter of WiimoteDriver must be a float > 0"),
    (dict(status_period_s=-1.0), r"'status_period_s' parameter of WiimoteDriver must be a float >= 0"),
    (dict(read_retries=-1), r"'read_retries' parameter of WiimoteDriver must be an int >= 0"),
    (dict(backoff_initial_s=1.0, backoff_max_s=0.5), r"'backoff_max_s' parameter of WiimoteDriver must be >= "),
])
def test_driver_arguments_are_checked(kw, match):
    with pytest.raises(ValueError, match=match):
        WiimoteDriver(opener(VirtualWiimote(still(0.5), paced=False)), **kw)


@pytest.mark.parametrize("faults,match", [
    ({"drop_prob": -0.1}, "'drop_prob' fault"), ({"garbage_prob": 1.5}, "'garbage_prob' fault"),
    ({"read_error_prob": "x"}, "'read_error_prob' fault"), ({"reconnect_after": -1}, "'reconnect_after' fault"),
    ({"disconnect_at": -2}, "'disconnect_at' fault"), ({"read_error_addresses": ["a"]}, "'read_error_addresses' fault"),
    ({"bad_motionplus_cal": "yes"}, "'bad_motionplus_cal' fault"),
])
def test_fault_switches_are_checked(faults, match):
    with pytest.raises(ValueError, match=match):
        Faults.from_dict(faults)
    assert Faults.from_dict({"drop_prob": 1, "disconnect_at": 2, "read_error_addresses": [0x16]}).drop_prob == 1.0
