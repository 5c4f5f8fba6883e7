"""Autodetection: the enumeration seam is faked (PortInfo lists), the decisions, sniffing and
probing run for real against fake gloves on ptys."""

from __future__ import annotations

import builtins
import contextlib

import pytest

from gloved.drivers import detect, usbids
from gloved.drivers.detect import DetectConfig, PortInfo, PortSpec
from gloved.drivers.fake import FakeGlove
from gloved.drivers.lucidgloves import LucidFake
from gloved.drivers.transport import open_serial
from gloved.drivers.vhand import VHandFake

CP2102 = (0x10C4, 0xEA60)
CH340 = (0x1A86, 0x7523)
FTDI = (0x0403, 0x6001)
FAST = dict(sniff_s=0.8, probe_timeout_s=0.6)


def lucid(hand="left"):
    return FakeGlove(LucidFake(hand=hand, force_feedback=False), rate_hz=100)


def by_url(result):
    found = {f.url: f for f in result.found}
    rejected = {r.url: r for r in result.rejected}
    return found, rejected


def test_two_lucidgloves_left_and_right_on_generic_bridges():
    with lucid("left") as left, lucid("right") as right:
        ports = [
            PortInfo(left.path, *CP2102, serial_number="A1", description="lucidgloves-left"),
            PortInfo(right.path, *CH340, serial_number="B2", product="lucidgloves-right"),
        ]
        found, rejected = by_url(detect.detect(DetectConfig(**FAST), ports=ports, hids=[]))
        assert not rejected
        assert (found[left.path].protocol, found[left.path].hand, found[left.path].serial) == (
            "lucidgloves",
            "left",
            "A1",
        )
        assert (found[right.path].hand, found[right.path].serial) == ("right", "B2")
        assert "sniffed" in found[left.path].reason
        assert found[left.path].details["usb_id"] == "10c4:ea60"
        # passive: nothing was written to either glove
        assert left.counters["host_bytes"] == right.counters["host_bytes"] == 0


def test_silent_bridge_is_not_probed_unless_allowed():
    with FakeGlove(VHandFake(glove_id=7), rate_hz=100) as vhand:
        ports = [PortInfo(vhand.path, *FTDI, serial_number="F1", description="FT232R")]
        result = detect.detect(DetectConfig(**FAST), ports=ports, hids=[])
        assert not result.found
        [rej] = result.rejected
        assert "not probed" in rej.reason and "allow_probe" in rej.reason
        assert vhand.counters["host_bytes"] == 0  # never a probe byte
        result = detect.detect(DetectConfig(allow_probe=True, **FAST), ports=ports, hids=[])
        [f] = result.found
        assert (f.protocol, f.glove_type, f.serial) == ("dg5-vhand", "dg5-vhand", "0007")
        assert "probe" in f.reason


def test_streaming_vhand_is_sniffed_without_probing():
    with FakeGlove(VHandFake(glove_id=3), rate_hz=200) as vhand:
        t = open_serial(vhand.path)
        t.write(bytes.fromhex("240a03013223"))  # someone started it earlier
        assert vhand.wait_frames(3, 2.0)
        sent_before = vhand.counters["host_bytes"]
        t.close()  # the glove keeps streaming
        ports = [PortInfo(vhand.path, *CP2102)]
        [f] = detect.detect(DetectConfig(**FAST), ports=ports, hids=[]).found
        assert f.protocol == "dg5-vhand" and f.serial == "0003"
        assert vhand.counters["host_bytes"] == sent_before


def test_unknown_and_missing_usb_ids_are_rejected_unopened():
    with lucid() as glove:
        ports = [
            PortInfo(glove.path, 0x1234, 0x5678, description="mystery"),
            PortInfo("/dev/ttyS0"),
        ]
        found, rejected = by_url(detect.detect(DetectConfig(**FAST), ports=ports, hids=[]))
        assert not found
        assert "unknown USB id 1234:5678" in rejected[glove.path].reason
        assert "no USB id" in rejected["/dev/ttyS0"].reason
        assert not glove.connected and glove.frames_sent == 0  # never opened


def test_configured_ports_override_the_scan():
    with lucid() as glove, FakeGlove(VHandFake(glove_id=9), rate_hz=100) as vhand:
        config = DetectConfig(
            ports=[PortSpec(glove.path, protocol="lucidgloves", hand="right"), vhand.path],
            scan=False,
            **FAST,
        )
        found, rejected = by_url(
            detect.detect(config, ports=[PortInfo("/dev/ttyUSB7", *CP2102)], hids=[])
        )
        assert set(found) == {glove.path, vhand.path} and not rejected
        assert found[glove.path].reason == "configured" and found[glove.path].hand == "right"
        # a configured port without protocol may be probed: the user named it
        assert found[vhand.path].serial == "0009"
        bad = detect.detect(DetectConfig(ports=[PortSpec("loop://", protocol="nope")], scan=False))
        assert "unknown driver protocol" in bad.rejected[0].reason


def test_configured_url_that_does_not_exist_is_rejected_with_reason():
    result = detect.detect(DetectConfig(ports=["/dev/ttyNOPE"], scan=False, **FAST))
    assert result.rejected[0].url == "/dev/ttyNOPE"
    assert "cannot open" in result.rejected[0].reason


def test_excluded_ports_are_left_alone():
    with lucid() as glove:
        config = DetectConfig(exclude=[glove.path], **FAST)
        result = detect.detect(config, ports=[PortInfo(glove.path, *CP2102)], hids=[])
        assert not result.found and not result.rejected and not glove.connected


def test_hid_5dt_left_and_right_from_the_table():
    hids = [
        PortInfo(
            "1-1:1.0", 0x5D70, 0x11, serial_number="5DT-L", interface="hid", hid_path=b"1-1:1.0"
        ),
        PortInfo(
            "1-2:1.0", 0x5D70, 0x10, serial_number="5DT-R", interface="hid", hid_path=b"1-2:1.0"
        ),
        PortInfo("1-3:1.0", 0x046D, 0xC31C, interface="hid"),  # a keyboard: not even mentioned
    ]
    result = detect.detect(DetectConfig(), ports=[], hids=hids)
    hands = {f.serial: (f.protocol, f.glove_type, f.hand) for f in result.found}
    assert hands == {
        "5DT-L": ("5dt-usb", "5dt-ultra", "left"),
        "5DT-R": ("5dt-usb", "5dt-ultra", "right"),
    }
    assert result.found[0].details["hid_path"] == b"1-1:1.0" and not result.rejected


def test_missing_hidapi_gives_no_hid_devices(monkeypatch):
    real_import = builtins.__import__

    def no_hid(name, *args, **kwargs):
        if name == "hid":
            raise ImportError("libhidapi missing")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_hid)
    assert detect.list_hid_devices() == []


def test_real_enumeration_runs():
    # whatever this machine has: it must not raise
    assert isinstance(detect.list_serial_ports(), list)
    with contextlib.suppress(Exception):
        detect.list_hid_devices()


@pytest.mark.parametrize(
    "text,hand",
    [
        ("lucidgloves-left", "left"),
        ("DG5 Ultra RIGHT", "right"),
        ("rightmost", "unknown"),
    ],
)
def test_hand_from_text(text, hand):
    assert detect.hand_from_text(text) == hand


def test_usb_table_has_one_row_per_id():
    ids = [(r.vid, r.pid) for r in usbids.USB_IDS]
    assert len(ids) == len(set(ids))
    assert usbids.lookup(0x1A86, 0x7523).kind == "bridge"  # the CH340 OpenGloves lists wrongly
    assert usbids.lookup(0x5D70, 0x11).hand == "left"
    assert usbids.lookup(None, None) is None
