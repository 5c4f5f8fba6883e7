"""5DT drivers: decode throughput per protocol, and pty-write -> Frame latency (serial ones).

    python bench/bench_drivers_5dt.py        # prints Markdown rows | benchmark | figure | target |

Throughput: a pre-encoded stream (frames with a little garbage between them) fed to the
lexer in 4 KiB chunks, frames returned per second of CPU (single thread). Latency: the real
driver reading a FakeGlove on a pty; for each frame, ``Frame.t_read_ns`` minus the fake's
``Sent.t_ns`` (monotonic, just after the frame's last byte was written), leaving out the
first ``SKIP`` frames (lock-in). The machine is shared: p99 reflects its load.
"""

from __future__ import annotations

import random
import sys
import time

import numpy as np

from gloved.drivers.fake import FakeGlove
from gloved.drivers.fivedt_lexers import (
    FiveDTSerialLexer,
    FiveDTUltraSerialLexer,
    UltraVariant,
    encode_serial_frame,
    encode_ultra_packet,
)
from gloved.drivers.fivedt_serial import (
    FiveDTSerialFake,
    FiveDTSerialGlove,
    FiveDTUltraSerialFake,
    FiveDTUltraSerialGlove,
)
from gloved.drivers.fivedt_usb import decode_5dt_usb_report, encode_5dt_usb_report

N_FRAMES = 20_000
#: frames left out of the latency figures: the lexers' lock-in (variant, frame length), where
#: a frame may wait ~1 ms of line silence to settle where it ends
SKIP = 10


#: garbage bytes go in every GARBAGE_EVERY frames
GARBAGE_EVERY = 50


def _throughput(stream: bytes, decode, n_frames: int, lost_per_burst: int = 0) -> float:
    """Frames a second through ``decode`` in 4096-byte reads; ``lost_per_burst``: frames the
    lexer drops by design beside each garbage burst (the 8-bit 5DT frame on either side of
    skipped bytes, drivers/fivedt_lexers.py: an impostor sits next to its garbage)."""
    t0 = time.perf_counter()
    got = 0
    for k in range(0, len(stream), 4096):
        got += len(decode(stream[k : k + 4096]))
    dt = time.perf_counter() - t0
    expected = n_frames - lost_per_burst * (n_frames // GARBAGE_EVERY)
    assert got >= expected - 2, (got, expected, n_frames)
    return n_frames / dt


def bench_decode() -> list[tuple[str, str, str]]:
    rng = random.Random(0)
    rows = []
    for packing, checksum in (("12bit", "between"), ("16bit", "all")):
        v = UltraVariant(packing, checksum)
        stream = b"".join(
            encode_ultra_packet([rng.randint(0, 4095) for _ in range(16)], 0x10, 1, v)
            + (b"\x00\x01" if i % GARBAGE_EVERY == 0 else b"")
            for i in range(N_FRAMES)
        )
        pinned = FiveDTUltraSerialLexer(packing, checksum)
        for mode, lexer in (("auto", FiveDTUltraSerialLexer()), ("pinned", pinned)):
            fps = _throughput(stream, lexer.decode, N_FRAMES)
            rows.append(
                (
                    f"5dt-ultra-serial decode, {packing}/{checksum}, {mode} variant",
                    f"{fps:,.0f} frames/s",
                    ">= 10,000 frames/s (2 kHz x5)",
                )
            )
    for tail in (None, 0x55):
        stream = b"".join(
            encode_serial_frame([rng.randint(0, 255) for _ in range(7)], tail)
            + (b"\x00\x01" if i % GARBAGE_EVERY == 0 else b"")
            for i in range(N_FRAMES)
        )
        lexer = FiveDTSerialLexer()
        fps = _throughput(stream, lexer.decode, N_FRAMES, lost_per_burst=2)
        rows.append(
            (
                f"5dt-serial (Data Glove 5) decode, {9 if tail is None else 10}-byte frames",
                f"{fps:,.0f} frames/s",
                ">= 10,000 frames/s (2 kHz x5)",
            )
        )
    reports = [
        encode_5dt_usb_report([rng.randint(0, 4095) for _ in range(16)]) for _ in range(N_FRAMES)
    ]
    t0 = time.perf_counter()
    for r in reports:
        decode_5dt_usb_report(r)
    fps = N_FRAMES / (time.perf_counter() - t0)
    rows.append(("5dt-usb report decode", f"{fps:,.0f} frames/s", ">= 10,000 frames/s"))
    return rows


def _latency(proto, driver_cls, rate_hz: float, n: int, **opts) -> tuple[float, float]:
    with FakeGlove(proto, rate_hz=rate_hz) as fake, driver_cls(fake.path, **opts) as glove:
        glove.start()
        frames = []
        while len(frames) < n:
            f = glove.read(1.0)
            if f is None:
                raise RuntimeError("fake glove stopped streaming")
            frames.append(f)
        time.sleep(0.05)
        sent = fake.sent_frames()
    by_raw = [s.raw for s in sent]
    start = by_raw.index(frames[0].raw)
    pairs = list(zip(frames, sent[start:], strict=False))[SKIP:]  # after the variant lock-in
    lat = np.array([(f.t_read_ns - s.t_ns) / 1e6 for f, s in pairs])
    return float(np.percentile(lat, 50)), float(np.percentile(lat, 99))


def bench_latency() -> list[tuple[str, str, str]]:
    rows = []
    cases = [
        ("5dt-ultra-serial", lambda: FiveDTUltraSerialFake(), FiveDTUltraSerialGlove, {}),
        ("5dt-serial 9-byte", lambda: FiveDTSerialFake(), FiveDTSerialGlove, {}),
        ("5dt-serial 10-byte", lambda: FiveDTSerialFake(frame_len=10), FiveDTSerialGlove, {}),
    ]
    for name, make, cls, opts in cases:
        for rate in (100, 2000):
            n = 300 if rate == 100 else 2000
            p50, p99 = _latency(make(), cls, rate, n, **opts)
            rows.append(
                (
                    f"{name} pty-write -> Frame latency at {rate} Hz, p50 / p99",
                    f"{p50:.3f} / {p99:.3f} ms",
                    "< 1 ms p99",
                )
            )
    return rows


def main() -> int:
    print("| benchmark | figure | target |")
    print("|---|---|---|")
    for row in bench_decode() + bench_latency():
        print(f"| {row[0]} | {row[1]} | {row[2]} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
