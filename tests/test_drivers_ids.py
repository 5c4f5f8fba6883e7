"""Glove ids read as what they are (``dg5-vhand-0001-right``), stay the same for the same glove
and differ between gloves: the driver's serial, the port spec's hand, the daemon's id."""

from __future__ import annotations

import pytest
from helpers_drivers import read_frames

from gloved.daemon import ports, wire
from gloved.drivers.fake import FakeGlove
from gloved.drivers.vhand import VHandFake, vhand_serial


def _gid(info) -> str:
    return wire.glove_id(info.glove_type, info.serial, info.hand)


def test_port_spec_names_the_hand_of_a_glove_that_does_not_say() -> None:
    p = ports.parse_port("vhand/right:/dev/ttyUSB0")
    assert (p.protocol, p.hand, p.url) == ("dg5-vhand", "right", "/dev/ttyUSB0")
    p = ports.parse_port("lucid/left:socket://127.0.0.1:9000")
    assert (p.protocol, p.hand, p.url) == ("lucidgloves", "left", "socket://127.0.0.1:9000")
    assert ports.parse_port("vhand:/dev/ttyUSB0").hand == "unknown"
    with pytest.raises(ValueError, match="did you mean 'vhand'"):
        ports.parse_port("vhnad/right:/dev/ttyUSB0")


def test_the_demo_glove_id_is_readable_stable_and_unique() -> None:
    assert vhand_serial(1) == "0001" and vhand_serial(0xBEEF) == "beef"
    with (
        FakeGlove(VHandFake(glove_id=1, hand="right"), rate_hz=100) as one,
        FakeGlove(VHandFake(glove_id=2, hand="right"), rate_hz=100) as two,
    ):
        ids = []
        for fake in (one, one, two):  # the same glove twice, then another
            port = ports.parse_port(f"vhand/right:{fake.path}")
            with ports.open_port(port, 2.0) as glove:
                info = glove.start()
                assert read_frames(glove, 3)
                ids.append(_gid(info))
    assert ids == ["dg5-vhand-0001-right", "dg5-vhand-0001-right", "dg5-vhand-0002-right"]
