"""Ports: parsing ``--port`` specs, opening them through the driver registry, autodetection.

A port spec is ``[PROTOCOL[/HAND]:]PATH_OR_URL``: ``vhand:/dev/ttyUSB0``,
``vhand/right:/dev/ttyUSB0`` (a glove whose protocol does not say which hand it is),
``lucidgloves:/dev/rfcomm0``, ``dg5-vhand:socket://10.0.0.5:9000``, or a bare path when
``--protocol`` / ``[gloves] protocol`` names the protocol or autodetection can tell it.
"""

from __future__ import annotations

import dataclasses
import difflib
import logging
import os
import re
import time
from typing import TYPE_CHECKING, Any

from gloved.drivers import registry
from gloved.drivers.base import PortSpec

if TYPE_CHECKING:
    from gloved.drivers.base import Glove

log = logging.getLogger("gloved.ports")

#: ``word[/hand]:rest`` where rest is not ``//``: a protocol prefix (or a typo of one)
_HINT = re.compile(r"^([A-Za-z0-9][A-Za-z0-9_.+-]*)(?:/(left|right))?:(?!//)(.*)$", re.S)
#: ``scheme://...``: a pyserial URL
_URL = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]*)://")
#: a prefix of hex digits, dots and dashes is a bus/address (a hidapi path such as
#: ``0001:0004:00`` or ``1-2:1.0``), never a misspelt protocol
_ADDRESS = re.compile(r"^[0-9A-Fa-f.-]+$")
#: pyserial's own URL handlers, if pyserial cannot be asked
_PYSERIAL_SCHEMES = ("alt", "cp2110", "hwgrep", "loop", "rfc2217", "socket", "spy")


def known_protocols() -> list[str]:
    """Every name a port spec's prefix and ``--protocol`` accept (protocols and aliases)."""
    return sorted(set(registry.BACKENDS) | set(registry.aliases()))


def url_schemes() -> list[str]:
    """The URL schemes pyserial's ``serial_for_url`` opens (``socket``, ``rfc2217``, ...)."""
    try:
        import importlib.util
        import pkgutil

        import serial
        import serial.urlhandler
    except ImportError:
        return list(_PYSERIAL_SCHEMES)
    found = {
        m.name.removeprefix("protocol_")
        for m in pkgutil.iter_modules(serial.urlhandler.__path__)
        if m.name.startswith("protocol_")
    }
    for package in getattr(serial, "protocol_handler_packages", ()):
        if package == "serial.urlhandler":
            continue
        try:
            spec = importlib.util.find_spec(package)
        except (ImportError, ValueError):
            continue
        if spec is not None and spec.submodule_search_locations:
            found |= {
                m.name.removeprefix("protocol_")
                for m in pkgutil.iter_modules(spec.submodule_search_locations)
                if m.name.startswith("protocol_")
            }
    return sorted(found or _PYSERIAL_SCHEMES)


def _closest(word: str, names: list[str]) -> str:
    match = difflib.get_close_matches(word.lower(), names, n=1, cutoff=0.5)
    return f" (did you mean {match[0]!r}?)" if match else ""


def canonical_protocol(name: str, where: str = "--protocol") -> str:
    """The registry key for ``name`` (the specs' aliases allowed); ValueError naming the known
    ones and the closest."""
    try:
        return registry.canonical(name)
    except ValueError:
        known = known_protocols()
        raise ValueError(
            f"{where}: unknown glove protocol {name!r}{_closest(name, known)}; "
            f"fix: use one of {', '.join(known)}"
        ) from None


def parse_port(spec: str, default_protocol: str = "", where: str = "--port") -> PortSpec:
    """``[PROTOCOL:]PATH_OR_URL`` → :class:`PortSpec`; ValueError naming ``where`` and the fix.

    A ``word:`` prefix must be a known protocol or alias: a misspelt one (``vhnad:/dev/ttyUSB0``)
    is refused with the closest name, never taken as a path. Not prefixes: an absolute or
    ``./`` path, an existing file's name, a pyserial URL (``socket://``, ``rfc2217://``,
    ``loop://``; an unknown scheme is refused too) and a hidapi bus address (``0001:0004:00``).
    Without a protocol the port is identified by the detector (sniff, then probe: the user
    named the port, so probing is allowed) each time it is opened. ``/left`` or ``/right``
    after the protocol names the hand of a glove that does not report it (the DG5 VHand).
    """
    spec = spec.strip()
    m = _HINT.match(spec)
    protocol = ""
    hand = "unknown"
    url = spec
    if m and not _ADDRESS.match(m.group(1)) and not os.path.exists(spec):
        word = m.group(1)
        known = known_protocols()
        if word.lower() not in known:
            raise ValueError(
                f"{where} {spec!r}: unknown glove protocol {word!r}{_closest(word, known)}; "
                f"fix: use one of {', '.join(known)} (e.g. vhand:/dev/ttyUSB0), or write a "
                f"path that contains ':' as ./PATH or /PATH"
            )
        protocol, url = word, m.group(3)
        hand = m.group(2) or "unknown"
    protocol = protocol or default_protocol
    if not url:
        raise ValueError(f"{where} {spec!r}: no path or URL; fix: e.g. vhand:/dev/ttyUSB0")
    u = _URL.match(url)
    if u:
        schemes = url_schemes()
        scheme = u.group(1)
        if scheme.lower() not in schemes:
            raise ValueError(
                f"{where} {spec!r}: unknown URL scheme '{scheme}://'"
                f"{_closest(scheme, schemes)}; fix: pyserial opens "
                f"{', '.join(s + '://' for s in schemes)}; a protocol prefix takes one colon "
                f"(vhand:/dev/ttyUSB0)"
            )
    return PortSpec(
        url=url,
        protocol=canonical_protocol(protocol, where) if protocol else "",
        configured=True,
        hand=hand,
    )


def open_port(port: PortSpec, stall_timeout_s: float) -> Glove:
    """Open ``port`` with its protocol's driver (not started); the hand is passed when known."""
    target = port.handle if port.handle is not None else port.url
    opts: dict[str, Any] = {"stall_timeout_s": stall_timeout_s}
    if port.hand in ("left", "right"):
        try:
            return registry.open_glove(target, port.protocol, hand=port.hand, **opts)
        except ValueError as err:
            if "bad driver options" not in str(err):
                raise
    return registry.open_glove(target, port.protocol, **opts)


def _detect() -> Any:
    from gloved.drivers import detect

    return detect


def identify(port: PortSpec, *, sniff_s: float = 2.5) -> PortSpec:
    """The port with its protocol filled in by the detector; ValueError saying what was heard."""
    detect = _detect()
    result = detect.identify(port.url, detect.DetectConfig(sniff_s=sniff_s), allow_probe=True)
    if isinstance(result, detect.Rejected):
        raise ValueError(f"{port.url}: no glove recognised: {result.reason}")
    hand = result.hand if result.hand in ("left", "right") else port.hand
    return dataclasses.replace(port, protocol=result.protocol, hand=hand)


#: a rejected port is examined again after this long (a glove may have been switched on since)
REJECT_MEMORY_S = 10.0


class Scanner:
    """Autodetection with memory: a rejected port is not reopened for ``REJECT_MEMORY_S``
    unless its device changes (unplug/replug gives a new device identity).

    ``scan(exclude)`` runs :func:`gloved.drivers.detect.detect` on every enumerated port not in
    ``exclude`` (ports readers own) and not rejected recently with the same device identity.
    ``sniff_s`` is how long a generic bridge is listened to before any probe (the detector's
    default is 2.5 s; the daemon uses a shorter window so a plugged glove streams within 2 s).
    """

    def __init__(self, allow_probe: bool = False, sniff_s: float = 1.0) -> None:
        self.allow_probe = allow_probe
        self.sniff_s = sniff_s
        self._rejected: dict[str, tuple[tuple[int, int] | None, float]] = {}
        self.last_rejected: list[tuple[str, str]] = []

    def __call__(self, exclude: set[str]) -> list[PortSpec]:
        detect = _detect()
        skip = set(exclude)
        now = time.monotonic()
        for url, (ident, when) in list(self._rejected.items()):
            if ident is not None and _identity(url) == ident and now - when < REJECT_MEMORY_S:
                skip.add(url)
            else:
                del self._rejected[url]
        result = detect.detect(
            detect.DetectConfig(
                exclude=sorted(skip), sniff_s=self.sniff_s, allow_probe=self.allow_probe
            )
        )
        self.last_rejected = [(r.url, r.reason) for r in result.rejected]
        for r in result.rejected:
            if r.url not in self._rejected:
                log.debug("not a glove: %s (%s)", r.url, r.reason)
            self._rejected[r.url] = (_identity(r.url), time.monotonic())
        found = []
        for f in result.found:
            if f.url in exclude:
                continue
            found.append(
                PortSpec(
                    url=f.url,
                    protocol=f.protocol,
                    configured=False,
                    hand=f.hand or "unknown",
                    handle=f.details.get("hid_path") if f.details else None,
                )
            )
        return found


def _identity(url: str) -> tuple[int, int] | None:
    try:
        st = os.stat(url)
    except OSError:
        return None
    return st.st_rdev, st.st_ino
