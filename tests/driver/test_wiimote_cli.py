"""``sparsemocap wiimote scan`` and the hidapi backend without a paired remote."""

from __future__ import annotations

import argparse

import pytest

from sparsemocap.sensors import hid, wiimote_cli
from sparsemocap.sensors.driver import WiimoteDriver, open_hidapi


def _scan(capsys):
    p = argparse.ArgumentParser()
    wiimote_cli.register(p.add_subparsers())
    args = p.parse_args(["wiimote", "scan"])
    rc = args.func(args)
    return rc, capsys.readouterr()


def test_scan_lists_remotes(monkeypatch, capsys):
    monkeypatch.setattr(hid, "hid_enumerate", lambda: [
        {"path": b"/dev/hidraw3", "serial_number": "00:19:1d:aa:bb:cc", "product_id": 0x0330},
        {"path": b"/dev/hidraw5", "serial_number": "00:19:1d:11:22:33", "product_id": 0x0306}])
    rc, out = _scan(capsys)
    lines = out.out.splitlines()
    assert rc == 0 and len(lines) == 2
    assert "/dev/hidraw3" in lines[0] and "00:19:1d:aa:bb:cc" in lines[0] and "-TR" in lines[0]
    assert "/dev/hidraw5" in lines[1] and "RVL-CNT-01 " in lines[1]


def test_scan_says_when_none_is_found(monkeypatch, capsys):
    monkeypatch.setattr(hid, "hid_enumerate", lambda: [])
    rc, out = _scan(capsys)
    assert rc == 1 and out.out == "" and "no paired Wii Remote found" in out.err


def test_hidapi_backend_without_a_remote_keeps_retrying(monkeypatch):
    monkeypatch.setattr(hid, "hid_enumerate", lambda: [])
    pytest.importorskip("hid")
    with pytest.raises(OSError, match="no paired Wii Remote matches number 2"):
        open_hidapi("", 1)
    with pytest.raises(OSError, match="'00:19:1d:aa:bb:cc'.*paired: none"):
        open_hidapi("00:19:1d:aa:bb:cc")
    now = [0.0]
    d = WiimoteDriver(lambda: open_hidapi("", 0), clock=lambda: now[0])
    for _ in range(10):
        assert d.poll() == []
        now[0] += 1.0
    assert not d.status.connected and "no paired Wii Remote" in d.status.last_error


def test_a_device_path_that_cannot_be_opened_is_named(monkeypatch):
    """hidapi says only "open failed": the error names the path and the usual causes."""
    monkeypatch.setattr(hid, "hid_enumerate", lambda: [])
    pytest.importorskip("hid")
    with pytest.raises(OSError, match=r"cannot open /dev/hidraw99: .*no such device, or no read/write permission"):
        open_hidapi("/dev/hidraw99")
