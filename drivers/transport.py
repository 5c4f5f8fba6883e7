"""Serial transport opened by URL, with deadline reads and errors translated to :class:`GloveLost`.

Anything pyserial's ``serial_for_url`` opens works: a device path (``/dev/ttyUSB0``,
``/dev/pts/7``), ``loop://``, ``socket://host:port``, ``hwgrep://10c4:ea60``, ``rfc2217://...``.

API (what drivers and the daemon use)::

    t = open_serial(url, baudrate=115200, dtr=True, exclusive=True)   # -> SerialTransport
    t.read(deadline_ns) -> bytes      # whatever is waiting, else waits until the deadline
                                      # (time.monotonic_ns()); b"" when it passed with nothing
    t.read_exactly(n, deadline_ns) -> bytes   # up to n bytes, fewer only at the deadline
    t.write(data)                     # all of it, then flush
    t.drain(quiet_s=0.01, max_s=3.0) -> int   # discard input until quiet twice in a row
    t.in_waiting -> int
    t.close()                         # idempotent
    wait_arduino_reset(t, settle_s=1.5, max_s=3.0) -> bytes   # DTR-reset quirk, see below

Every ``serial.SerialException`` / ``OSError`` (unplug: EIO on a tty, EOF on a pty whose master
closed, a vanished port) becomes :class:`~gloved.drivers.errors.GloveLost` (``raise ... from err``)
naming the URL. A bad argument (baud rate, URL scheme) is a ``ValueError``.

On POSIX device paths the read path uses ``select`` + ``os.read`` on the file descriptor directly
(one syscall pair per read, no termios reconfiguration for per-call timeouts); other URL handlers
go through pyserial's own ``read`` with a short fixed timeout.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import time
from collections.abc import Callable

import serial

from .errors import GloveLost

#: the timeout used with pyserial's generic read path (loop://, socket://, ...)
_GENERIC_POLL_S = 0.005


class SerialTransport:
    """An open serial port (or URL). Not thread-safe except ``close()`` vs ``read()``."""

    #: a write that cannot complete in this time raises GloveLost
    write_timeout_s: float = 2.0

    def __init__(self, port: serial.SerialBase, url: str) -> None:
        self.url = url
        self._port = port
        fd = getattr(port, "fd", None)
        self._fd: int | None = fd if isinstance(fd, int) else None
        self._closed = False
        if self._fd is None:
            port.timeout = _GENERIC_POLL_S

    # -- reading ---------------------------------------------------------------------------
    @property
    def in_waiting(self) -> int:
        try:
            return int(self._port.in_waiting)
        except (serial.SerialException, OSError, ValueError) as err:
            raise GloveLost(f"{self.url}: port went away ({err})") from err

    def read(self, deadline_ns: int, max_bytes: int = 4096) -> bytes:
        """Bytes waiting now, or the first ones to arrive before ``deadline_ns`` (monotonic).

        ``max_bytes`` 4096 is what a Linux tty's line discipline buffers (N_TTY_BUF_SIZE); asking
        for more only makes each read allocate a bigger buffer. Returns b"" when the deadline
        passed with nothing to read. Never blocks past it by more
        than the scheduler's slack. Raises GloveLost on an I/O error or end of file.
        """
        if self._closed:
            raise GloveLost(f"{self.url}: transport is closed")
        fd = self._fd
        if fd is None:
            return self._read_generic(deadline_ns, max_bytes)
        # the fd path, inline (it runs once per frame)
        while True:
            remaining = max(0.0, (deadline_ns - time.monotonic_ns()) / 1e9)
            try:
                ready, _, _ = select.select([fd], [], [], remaining)
                if not ready:
                    return b""
                data = os.read(fd, max_bytes)
            except InterruptedError:
                continue
            except BlockingIOError:
                if remaining <= 0:
                    return b""
                continue
            except (OSError, ValueError) as err:
                # EIO: the pty master closed / the USB device vanished; EBADF: closed under us
                raise GloveLost(f"{self.url}: read failed, device gone? ({err})") from err
            if not data:
                raise GloveLost(f"{self.url}: end of file (device disconnected)")
            return data

    def _read_generic(self, deadline_ns: int, max_bytes: int) -> bytes:
        port = self._port
        while True:
            try:
                first = port.read(1)
                if first:
                    n = min(max_bytes - 1, port.in_waiting)
                    return first + (port.read(n) if n > 0 else b"")
            except (serial.SerialException, OSError, ValueError, TypeError) as err:
                raise GloveLost(f"{self.url}: read failed ({err})") from err
            if time.monotonic_ns() >= deadline_ns:
                return b""

    def read_exactly(self, n: int, deadline_ns: int) -> bytes:
        """Up to ``n`` bytes; fewer only when the deadline passed first."""
        out = bytearray()
        while len(out) < n:
            chunk = self.read(deadline_ns, n - len(out))
            if not chunk:
                break
            out += chunk
        return bytes(out)

    def drain(self, quiet_s: float = 0.01, max_s: float = 3.0) -> int:
        """Discard input until two reads ``quiet_s`` apart find nothing (at most ``max_s``).

        Returns the number of bytes discarded (BioKom's stop-and-drain before GET_ID).
        """
        end = time.monotonic_ns() + int(max_s * 1e9)
        dropped = 0
        quiet = 0
        while quiet < 2 and time.monotonic_ns() < end:
            chunk = self.read(min(end, time.monotonic_ns() + int(quiet_s * 1e9)))
            if chunk:
                dropped += len(chunk)
                quiet = 0
            else:
                quiet += 1
        return dropped

    # -- writing ---------------------------------------------------------------------------
    def write(self, data: bytes) -> None:
        if self._closed:
            raise GloveLost(f"{self.url}: transport is closed")
        try:
            if self._fd is not None:
                view = memoryview(data)
                give_up = time.monotonic() + self.write_timeout_s
                while view:
                    try:
                        n = os.write(self._fd, view)
                    except BlockingIOError:
                        if time.monotonic() > give_up:
                            raise GloveLost(
                                f"{self.url}: write timed out after {self.write_timeout_s:g} s "
                                "(device not reading)"
                            ) from None
                        select.select([], [self._fd], [], 0.05)
                        continue
                    view = view[n:]
            else:
                self._port.write(data)
                self._port.flush()
        except (serial.SerialException, OSError, ValueError) as err:
            raise GloveLost(f"{self.url}: write failed ({err})") from err

    # -- lifetime --------------------------------------------------------------------------
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(serial.SerialException, OSError):
            self._port.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def fileno(self) -> int | None:
        return self._fd

    def __enter__(self) -> SerialTransport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"SerialTransport({self.url!r}{', closed' if self._closed else ''})"


def open_serial(
    url: str,
    baudrate: int = 115200,
    *,
    dtr: bool | None = True,
    exclusive: bool = True,
) -> SerialTransport:
    """Open ``url`` (device path or pyserial URL) 8N1, raw, no flow control.

    ``dtr``: True asserts DTR (resets Arduino-style boards, as OpenGloves' driver does), False
    clears it, None leaves pyserial's default. ``exclusive`` takes an advisory lock on device
    paths so two gloved instances never share a port (ignored for URLs that cannot lock).
    Raises GloveLost when the port cannot be opened (missing, busy, no permission: the message
    says which), ValueError for a bad baud rate or unknown URL scheme.
    """
    if not isinstance(baudrate, int) or baudrate <= 0:
        raise ValueError(f"baudrate must be a positive int, got {baudrate!r}")
    kwargs: dict[str, object] = {"baudrate": baudrate, "timeout": 0, "write_timeout": 2.0}
    if "://" not in url and exclusive:
        kwargs["exclusive"] = True
    try:
        port = serial.serial_for_url(url, do_not_open=True, **kwargs)
        if dtr is not None:
            port.dtr = dtr
        port.open()
    except ValueError:
        raise
    except serial.SerialException as err:
        cause = err.__cause__ or err.__context__
        hint = ""
        if isinstance(cause, OSError) and cause.errno in (errno.EACCES, errno.EPERM):
            hint = " (permission denied: is the user in the gloved group / udev rule installed?)"
        elif isinstance(cause, BlockingIOError) or "lock" in str(err).lower():
            hint = " (port busy: another program holds it)"
        raise GloveLost(f"{url}: cannot open port: {err}{hint}") from err
    except OSError as err:
        raise GloveLost(f"{url}: cannot open port: {err}") from err
    return SerialTransport(port, url)


def wait_arduino_reset(
    transport: SerialTransport,
    settle_s: float = 1.5,
    max_s: float = 3.0,
    on_newline: Callable[[], None] | None = None,
) -> bytes:
    """Wait out the reset an Arduino-style board does when DTR is asserted; drop a partial line.

    Reads (and discards) for ``settle_s``; if the glove is already streaming before that (no
    reset: native USB boards, ptys), returns early as soon as a full line has been seen. Drops
    everything up to and including the first ``\\n`` (the line that was cut by the open or by
    the bootloader's noise) and returns the bytes *after* it, which start on a line boundary,
    for the caller's lexer. Waits at most ``max_s`` for that first ``\\n``. ``on_newline`` is
    called once per ``\\n`` received (LucidGloves: answer each line so force-feedback firmware,
    which waits up to 1 s for the host's reply, keeps its pace).
    (0.8-3 s is typical of bootloaders, unconfirmed for these boards.)
    """
    start = time.monotonic_ns()
    settle_at = start + int(settle_s * 1e9)
    give_up = start + int(max_s * 1e9)
    buf = bytearray()
    newlines = 0
    while True:
        now = time.monotonic_ns()
        if now >= give_up:
            break
        chunk = transport.read(min(give_up, max(now + 1_000_000, settle_at)))
        buf += chunk
        if on_newline is not None:
            for _ in range(chunk.count(b"\n")):
                on_newline()
        newlines = buf.count(b"\n")
        # two newlines: at least one complete line arrived, the board is out of reset
        if newlines >= 2 or (time.monotonic_ns() >= settle_at and newlines >= 1):
            break
    cut = buf.find(b"\n")
    return bytes(buf[cut + 1 :]) if cut >= 0 else b""
