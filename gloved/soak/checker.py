"""The soak checker: judges a soak run from what the fakes sent and what the subscriber received.

Pure functions over arrays, no processes: :func:`check` takes a :class:`SoakRun` (sent logs,
received poses, the fault log, daemon process samples) and returns a :class:`Report` whose
``failures`` say exactly what went wrong. ``docs/soak.md`` defines the terms; in short:

- A glove's **sent frames** are the valid frames its fake wrote (the fake writes only while a
  host holds the port open, so nothing is "sent" into an unplugged or closed port). Corrupted
  copies (``truncated``, ``bad_checksum``) and garbage are not frames and must never be published.
- Each received pose is **matched** to a sent frame by its identity: ``device_seq`` and ``raw``
  where the protocol carries a frame counter (VHand's clock), ``raw`` alone otherwise; matching
  is ordered (each pose matches the first unmatched identical frame after the previous match)
  and causal (the frame was written before the daemon read it, by ``t_mono_ns``).
- A sent frame is **required** (it was sent while connected) unless it was written inside an
  *excused window*: before the glove's first received pose (start-up), from ``lost_margin_s``
  before a disconnecting fault on that glove (unplug, stall longer than the stall timeout,
  muted commands) until the first frame received after the fault ended (both plus
  ``settle_s``), or after the run's stop mark. Every required frame must be published exactly
  once, in order; frames in excused windows may be lost (that is what a disconnect is), but
  never duplicated or reordered.
- Between two consecutive received poses ``a``, ``b`` of one glove, with ``g = seq_b - seq_a - 1``
  poses published but not received and ``n`` frames sent in between (``r`` of them required):
  ``n - g < 0`` means the daemon published more than the glove sent (**extra**); ``g < r`` means
  required frames were never published (**lost**); ``g > 0`` outside a reception outage (a
  subscriber restart or a router outage) means poses vanished on the way (**transit_loss**).

Array shapes are given per field; times are ``CLOCK_MONOTONIC`` nanoseconds unless named ``_wall``.
"""

from __future__ import annotations

import bisect
import collections
import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

#: kinds of fault the soak injects, with what they do to the glove link
FAULT_EFFECTS: dict[str, str] = {
    "garbage": "none",
    "truncated": "none",
    "bad_checksum": "none",
    "byte_loss": "none",
    "digit_sub": "none",
    "letter_sub": "none",
    "impostor": "none",
    "stall_short": "none",
    "stall_long": "disconnect",
    "unplug": "disconnect",
    "mute": "disconnect",
    "subscriber_kill": "reception",
    "router_restart": "reception",
    "sighup": "none",
    "bad_query": "none",
}
FAULT_KINDS = tuple(FAULT_EFFECTS)

#: corrupted copies whose content differs from the frame they were made of
VALUE_CORRUPTIONS = ("byte_loss", "digit_sub", "letter_sub", "impostor")
#: corruptions: a copy of the next frame written just before it (gloved.drivers.fake)
CORRUPTIONS = ("truncated", "bad_checksum", *VALUE_CORRUPTIONS)
#: protocols with no checksum (LucidGloves' text lines): a corrupted copy that still parses as a
#: line cannot be told from the glove's own, so one pose per such copy is tolerated
UNCHECKED_PROTOCOLS = ("lucidgloves",)
#: protocols whose checksum is 8 bits only (5DT Data Glove 5): the driver drops the frame on
#: either side of skipped bytes (noise that passes the sum sits next to them) and publishes the
#: frames after them only once three in a row came back to back, so the frame before a fault
#: and the three after it may be lost (the two after the first when the next fault breaks
#: their run)
WEAK_CHECKSUM_PROTOCOLS = ("5dt-serial",)
#: frames after a fault that a weak-checksum driver may drop (see above)
WEAK_CHECKSUM_AFTER = 3

#: what the checker requires of the glove link's faults (docs/soak.md, "Fault kinds")
FAULT_REQUIREMENTS: dict[str, str] = {
    "garbage": "no pose from the garbage; every frame published (5dt-serial: but the frame "
    "before it and the three after it)",
    "truncated": "no pose from the cut copy; the frame after it published",
    "bad_checksum": "no pose from the copy; the frame after it published",
    "byte_loss": "checksummed protocols: no pose from the copy; lucidgloves: at most one pose "
    "per copy, and the full scale unchanged (the poses after it match the frames sent)",
    "digit_sub": "as byte_loss (a value changed)",
    "letter_sub": "as byte_loss (a key changed)",
    "impostor": "checksummed protocols: no pose from another glove's packet or from noise that "
    "verifies, and no new glove id; lucidgloves: at most one pose per copy, full scale unchanged",
}

#: failure codes and what they mean (the report prints these)
FAILURE_CODES: dict[str, str] = {
    "decode_error": "a pose payload that does not follow the wire contract",
    "duplicate": "a frame published twice",
    "out_of_order": "poses out of order (seq or frame order went backwards)",
    "corrupt_published": "a corrupted frame (bad checksum / truncated copy) was published",
    "unmatched": "a published pose matches no frame the glove sent (corrupt or misattributed)",
    "lost": "a valid frame sent while connected was never published",
    "extra": "more poses were published than the glove sent frames",
    "transit_loss": "poses published but not received outside a reception outage",
    "no_frames": "a glove never streamed",
    "glove_ids": "a fake glove appeared under no or several glove ids",
    "reconnect_slow": "a replugged glove took longer than the limit to stream again",
    "daemon_exit": "the daemon exited during the run, or not cleanly on SIGTERM",
    "rss_growth": "resident memory grew faster than the limit after warm-up",
    "fd_growth": "open file descriptors grew over the run",
    "thread_growth": "threads grew over the run",
    "fault_missing": "a fault kind that had to be injected was not",
    "fault_error": "a fault could not be injected as intended",
    "bad_query_accepted": "a malformed request to a queryable did not get an error reply",
}


@dataclasses.dataclass
class SentLog:
    """The valid frames one fake glove sent, in order.

    t_ns:       (n,) int64, monotonic time just after the frame's last byte was written.
    raw:        (n, 5) float64, the encoded finger values, thumb..little.
    device_seq: (n,) int64, the counter the frame carries on the wire, -1 when none.
    corrupt_of: (n,) uint8, 0, or the SENT kind index of a corrupted copy of this frame that was
                written just before it (it carries the same values and counter).
    """

    name: str
    protocol: str
    t_ns: np.ndarray
    raw: np.ndarray
    device_seq: np.ndarray
    corrupt_of: np.ndarray
    n_corrupt: int = 0
    n_garbage: int = 0
    #: (n,) bool, the frame right before garbage or a corrupted copy and the
    #: :data:`WEAK_CHECKSUM_AFTER` frames after it (None: no such record)
    near_fault: np.ndarray | None = None
    #: identity -> frame indices, built once per key kind by :meth:`index`
    _index: dict[bool, dict[bytes, list[int]]] = dataclasses.field(
        default_factory=dict, repr=False, compare=False
    )

    @property
    def n(self) -> int:
        return int(self.t_ns.shape[0])

    def index(self, use_device_seq: bool) -> dict[bytes, list[int]]:
        """Frame identity -> ascending frame indices (see :func:`match`)."""
        if use_device_seq not in self._index:
            index: dict[bytes, list[int]] = {}
            for i, key in enumerate(_keys(self.device_seq, self.raw, use_device_seq)):
                index.setdefault(key, []).append(i)
            self._index[use_device_seq] = index
        return self._index[use_device_seq]

    @classmethod
    def from_records(
        cls, name: str, protocol: str, records: np.ndarray, device_seq_modulo: int | None
    ) -> SentLog:
        """From :data:`gloved.soak.fake.SENT_DTYPE` records in log order."""
        from gloved.soak.fake import SENT_KINDS

        kind = records["kind"]
        frame_k, garbage_k = SENT_KINDS.index("frame"), SENT_KINDS.index("garbage")
        corrupt_ks = [SENT_KINDS.index(k) for k in CORRUPTIONS]
        is_frame = kind == frame_k
        is_corrupt = np.isin(kind, corrupt_ks)
        frames = records[is_frame]
        corrupt_of = np.zeros(frames.shape[0], np.uint8)
        # a corrupted copy is of the next frame written after it
        frame_pos = np.cumsum(is_frame) - is_frame  # index of the next frame at each record
        for pos, k in zip(frame_pos[is_corrupt], kind[is_corrupt], strict=True):
            if pos < corrupt_of.shape[0]:
                corrupt_of[pos] = k
        near_fault = np.zeros(frames.shape[0], bool)
        for pos in frame_pos[is_corrupt | (kind == garbage_k)].tolist():
            near_fault[max(0, pos - 1) : pos + WEAK_CHECKSUM_AFTER] = True
        counter = frames["counter"].astype(np.int64)
        device_seq = counter % device_seq_modulo if device_seq_modulo else np.full_like(counter, -1)
        return cls(
            name=name,
            protocol=protocol,
            t_ns=frames["t_ns"].astype(np.int64),
            raw=frames["raw"].astype(np.float64),
            device_seq=device_seq,
            corrupt_of=corrupt_of,
            n_corrupt=int(is_corrupt.sum()),
            n_garbage=int((kind == garbage_k).sum()),
            near_fault=near_fault,
        )


@dataclasses.dataclass
class Received:
    """The poses of one glove id, in arrival order over all subscriber runs.

    run: (m,) int, subscriber run index; seq, t_mono_ns (daemon read), recv_mono_ns,
    device_seq (-1 absent): (m,) int64; raw: (m, 5) float64; stream: (m,) int, index of the
    glove id in ``ids`` (a fake seen under several glove ids has its streams merged by read time).
    """

    glove: str
    run: np.ndarray
    seq: np.ndarray
    t_mono_ns: np.ndarray
    recv_mono_ns: np.ndarray
    device_seq: np.ndarray
    raw: np.ndarray
    stream: np.ndarray | None = None
    ids: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        return int(self.seq.shape[0])


@dataclasses.dataclass
class Fault:
    """One injected fault. ``target`` is a fake glove's name, or None for the whole system."""

    kind: str
    target: str | None
    t_start_ns: int
    t_end_ns: int
    ok: bool = True
    detail: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def effect(self) -> str:
        return FAULT_EFFECTS.get(self.kind, "none")


@dataclasses.dataclass
class ProcSample:
    t_ns: int
    rss_kb: int
    threads: int
    fds: int


@dataclasses.dataclass
class Limits:
    max_reconnect_s: float = 2.0
    max_rss_growth_mb_per_h: float = 1.0
    #: RSS growth is judged only with at least this much run after warm-up
    min_rss_span_s: float = 600.0
    warmup_s: float = 120.0
    #: warm-up also lasts until each of these kinds has happened this often (or as often as
    #: the run has it at all): Zenoh's native memory grows over its first reconnects, then not
    warmup_counts: dict[str, int] = dataclasses.field(default_factory=dict)
    #: frames written this long before a disconnecting fault may be lost with it
    lost_margin_s: float = 0.5
    #: frames written this long after the first frame received after a (re)connect may be lost
    #: too: a driver may discard what arrives while it opens the port (LucidGloves' DTR reset)
    settle_s: float = 0.25
    #: a pose may be matched to a frame written at most this long before the daemon read it
    max_age_s: float = 5.0
    #: slack when comparing the fake's write time with the daemon's read time: the fake stamps
    #: a burst of frames after its whole write returned, and a busy machine can pre-empt it in
    #: between (70 ms seen at load 5 on 2 cores)
    slack_ns: int = 1_000_000_000
    #: poses dropped on the way (Zenoh congestion control DROP, see the wire contract) with no
    #: outage to explain them, as a fraction of those published, before it counts as a failure
    max_transit_loss: float = 0.005
    #: fault kinds that must each have been injected at least once
    required_faults: tuple[str, ...] = ()


@dataclasses.dataclass
class SoakRun:
    sent: dict[str, SentLog]
    received: dict[str, Received]
    faults: list[Fault]
    proc: list[ProcSample]
    #: when streaming was first expected, and the stop mark (monotonic ns)
    t_begin_ns: int
    t_stop_ns: int
    #: (run index, t_start_ns, t_end_ns) of every subscriber process
    subscriber_runs: list[tuple[int, int, int]] = dataclasses.field(default_factory=list)
    decode_errors: list[dict[str, Any]] = dataclasses.field(default_factory=list)
    #: daemon exit: None = still running at the stop mark; else (returncode, t_ns)
    daemon_exit_early: tuple[int, int] | None = None
    daemon_exit_code: int | None = 0
    options: dict[str, Any] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class Failure:
    code: str
    glove: str | None
    count: int
    message: str


@dataclasses.dataclass
class GloveFigures:
    fake: str
    glove: str | None
    protocol: str
    sent: int = 0
    sent_required: int = 0
    sent_excused: int = 0
    corrupt_sent: int = 0
    garbage_bursts: int = 0
    published: int = 0
    received: int = 0
    transit_loss: int = 0
    lost: int = 0
    lost_excused: int = 0
    #: poses of a corrupted line tolerated on a protocol without checksum (one per copy)
    corrupt_tolerated: int = 0
    reconnect_s: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Report:
    passed: bool
    failures: list[Failure]
    gloves: list[GloveFigures]
    latency_ms: dict[str, dict[str, float]]
    reconnect_s: dict[str, float]
    process: dict[str, Any]
    faults: dict[str, int]
    duration_s: float
    options: dict[str, Any]
    #: every fault: seconds into the run, kind, target, ok, parameters and outcome
    fault_log: list[dict[str, Any]] = dataclasses.field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# --- matching ---------------------------------------------------------------------------------
OK, UNMATCHED, CORRUPT, DUPLICATE = 0, 1, 2, 3


def _keys(device_seq: np.ndarray, raw: np.ndarray, use_device_seq: bool) -> list[bytes]:
    """One hashable identity per frame: (device_seq, raw) rounded to 1e-3 glove units."""
    cols = np.round(raw.astype(np.float64), 3) + 0.0  # + 0.0 turns -0.0 into 0.0
    if use_device_seq:
        cols = np.column_stack([device_seq.astype(np.float64), cols])
    cols = np.ascontiguousarray(cols)
    return cols.view(f"S{cols.shape[1] * 8}").ravel().tolist()


def uses_device_seq(sent: SentLog, recv: Received) -> bool:
    """True when poses are matched by the glove's own frame counter (else by value alone)."""
    return bool(sent.n and sent.device_seq[0] >= 0 and recv.n and recv.device_seq[0] >= 0)


def identical_run_starts(raw: np.ndarray) -> np.ndarray:
    """(n,) for each sent frame the index of the first frame of its run of identical values."""
    n = raw.shape[0]
    if n == 0:
        return np.zeros(0, np.int64)
    new_run = np.ones(n, bool)
    new_run[1:] = np.any(raw[1:] != raw[:-1], axis=1)
    return np.maximum.accumulate(np.where(new_run, np.arange(n), 0))


def match(sent: SentLog, recv: Received, limits: Limits) -> tuple[np.ndarray, np.ndarray]:
    """Match each received pose to a sent frame.

    Returns ``m`` (k,) int64, the sent index or -1, and ``why`` (k,) uint8: OK, UNMATCHED (no such
    frame was sent), CORRUPT (it is a corrupted copy's content published as a frame) or DUPLICATE
    (that frame was already matched: published twice or out of order).

    On a protocol matched by value alone with no checksum (:data:`UNCHECKED_PROTOCOLS`), a
    value-changing copy (:data:`VALUE_CORRUPTIONS`) written just before frame ``f`` may be
    published as a pose of its own, right before ``f``'s, and its values may equal ``f``'s or
    a later frame's (a byte lost from the joystick or a button key leaves the five curls as
    they were). When the pose at such a frame is the copy's (see :func:`_is_copy_pose`), it is
    marked CORRUPT (then tolerated, one per copy, by :func:`tolerated_poses`) instead of taking
    a later identical frame, which would put every later pose one frame ahead of its own.
    """
    use_dev = uses_device_seq(sent, recv)
    index = sent.index(use_dev)
    m = np.full(recv.n, -1, np.int64)
    why = np.zeros(recv.n, np.uint8)
    t_sent = sent.t_ns.tolist()
    t_read = recv.t_mono_ns.tolist()
    max_age = int(limits.max_age_s * 1e9)
    seq = recv.seq.tolist()
    stream = recv.stream.tolist() if recv.stream is not None else [0] * recv.n
    keys = _keys(recv.device_seq, recv.raw, use_dev)
    copies: list[int] = []  # frames a value-changing copy was written just before, ascending
    if sent.protocol in UNCHECKED_PROTOCOLS and not use_dev:
        from gloved.soak.fake import SENT_KINDS

        kinds = [SENT_KINDS.index(k) for k in VALUE_CORRUPTIONS]
        copies = np.flatnonzero(np.isin(sent.corrupt_of, kinds)).tolist()
    is_copy = set(copies)
    sent_keys = _keys(sent.device_seq, sent.raw, use_dev) if copies else []
    done: set[int] = set()  # copies already accounted for (their pose found, or none)

    def causal(i: int, c: int) -> bool:
        return t_read[i] - max_age <= t_sent[c] <= t_read[i] + limits.slack_ns

    last = -1
    skip = 0  # poses of this stream published but not received since the last match
    for i, key in enumerate(keys):
        if i and stream[i] == stream[i - 1]:
            skip += max(0, seq[i] - seq[i - 1] - 1)
        elif i:
            skip = 0
        if copies:
            # the frame this pose should carry; each pose published but not received took a
            # frame, or a copy's line (so try as many frames back as copies were passed)
            e = last + skip + 1
            lo, hi = bisect.bisect_right(copies, last), bisect.bisect_right(copies, e)
            passed = sum(1 for c in copies[lo:hi] if c not in done and c < e)
            hit = None
            for ee in range(e, e - min(skip, passed) - 1, -1):
                if ee >= sent.n or not causal(i, ee):
                    continue
                if ee in done or ee not in is_copy:
                    if sent_keys[ee] == key:
                        hit = ee
                        break
                    continue
                done.add(ee)
                if _is_copy_pose(keys, seq, stream, i, sent_keys, ee):
                    why[i] = CORRUPT  # the copy's line; frame ee comes next
                    last, skip, hit = ee - 1, 0, -1
                    break
                hit = ee  # the copy made no pose (the driver rejected its line)
                break
            if hit is not None:
                if hit >= 0:
                    m[i] = last = hit
                    skip = 0
                continue
        cands = index.get(key)
        if not cands:
            why[i] = UNMATCHED
            continue
        # each pose published but not received took a later frame: skip that many, so identical
        # frames (a held pose) are not matched too early after a gap
        j = bisect.bisect_right(cands, last + skip)
        if j < len(cands):
            c = cands[j]
            if causal(i, c):
                m[i] = last = c
                skip = 0
                continue
        # no unmatched identical frame written before this read: was it one already matched?
        if j > 0 and causal(i, cands[j - 1]):
            prev = cands[j - 1]
            why[i] = CORRUPT if sent.corrupt_of[prev] else DUPLICATE
        else:
            why[i] = UNMATCHED
    return m, why


def _is_copy_pose(
    keys: Sequence[bytes],
    seq: Sequence[int],
    stream: Sequence[int],
    i: int,
    sent_keys: Sequence[bytes],
    f: int,
) -> bool:
    """Is pose ``i``, due to carry frame ``f`` (which had a corrupted copy written just before
    it), the copy's pose rather than ``f``'s? Yes when its values differ from ``f``'s; when they
    are the same (a copy whose lost byte was outside the curls, or a held pose), yes when the
    poses with those values from ``i`` on (counting by ``seq``, so with those published but not
    received) outnumber the frames with them from ``f`` on. Poses in between with other values
    that are not the next frame's are another copy's (copies come back to back) and are not
    counted; the look stops at the next frame's values, or once more poses were seen than the
    run and those copies could hold."""
    if keys[i] != sent_keys[f]:
        return True
    frames = 1
    while f + frames < len(sent_keys) and sent_keys[f + frames] == sent_keys[f]:
        frames += 1
    following = sent_keys[f + frames] if f + frames < len(sent_keys) else None
    k, others = i, 0
    while k + 1 < len(keys) and stream[k + 1] == stream[i] and k - i <= frames + others:
        k += 1
        if keys[k] == keys[i]:
            if seq[k] - seq[i] + 1 - others > frames:
                return True
        elif keys[k] == following:
            break
        else:
            others += 1  # another copy's pose, its values changed
    return False


def tolerated_poses(sent: SentLog, recv: Received, why: np.ndarray, limits: Limits) -> np.ndarray:
    """(k,) bool: poses that carry a corrupted copy's content on a protocol without checksum
    (:data:`UNCHECKED_PROTOCOLS`): unmatched or corrupt poses read within ``max_age_s`` after a
    value-changing copy (:data:`VALUE_CORRUPTIONS`) was written, at most one per copy."""
    out = np.zeros(recv.n, bool)
    if sent.protocol not in UNCHECKED_PROTOCOLS:
        return out
    from gloved.soak.fake import SENT_KINDS

    kinds = [SENT_KINDS.index(k) for k in VALUE_CORRUPTIONS]
    copies = np.sort(sent.t_ns[np.isin(sent.corrupt_of, kinds)]).tolist()
    max_age = int(limits.max_age_s * 1e9)
    k = 0
    for i in np.flatnonzero((why == UNMATCHED) | (why == CORRUPT)).tolist():
        t = int(recv.t_mono_ns[i])
        while k < len(copies) and copies[k] < t - max_age:
            k += 1  # too old to explain this pose (or any later one)
        if k < len(copies) and copies[k] <= t + limits.slack_ns:
            out[i] = True
            k += 1
    return out


# --- windows ----------------------------------------------------------------------------------
def excused_mask(
    sent: SentLog, m_sorted_t: np.ndarray, faults: Sequence[Fault], t_stop_ns: int, limits: Limits
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """(n,) bool: frames in an excused window; and the windows as (t0, t1) ns.

    ``m_sorted_t``: (k,) sorted write times of the frames that were received (matched).
    """
    t = sent.t_ns
    windows: list[tuple[int, int]] = []
    settle = int(limits.settle_s * 1e9)
    first = int(m_sorted_t[0]) if m_sorted_t.shape[0] else t_stop_ns
    windows.append((np.iinfo(np.int64).min, first + settle - 1))
    margin = int(limits.lost_margin_s * 1e9)
    for f in faults:
        if f.effect != "disconnect" or f.target not in (None, sent.name):
            continue
        k = int(np.searchsorted(m_sorted_t, f.t_end_ns, side="left"))
        resume = int(m_sorted_t[k]) + settle - 1 if k < m_sorted_t.shape[0] else t_stop_ns
        windows.append((f.t_start_ns - margin, resume))
    windows.append((t_stop_ns + 1, np.iinfo(np.int64).max))
    mask = np.zeros(t.shape[0], bool)
    for t0, t1 in windows:
        mask |= (t >= t0) & (t <= t1)
    return mask, windows


def _outage(recv: Received, a: int, b: int, faults: Sequence[Fault]) -> bool:
    """Could poses between received ``a`` and ``b`` have been lost on the way legitimately?"""
    if recv.run[a] != recv.run[b]:
        return True
    t0, t1 = int(recv.recv_mono_ns[a]) - 1_000_000_000, int(recv.recv_mono_ns[b])
    return any(f.effect == "reception" and t0 <= f.t_start_ns <= t1 for f in faults)


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if x.size else math.nan


# --- the whole check --------------------------------------------------------------------------
def assign_gloves(run: SoakRun, limits: Limits) -> dict[str, list[str]]:
    """fake name -> glove ids whose poses match that fake's frames (by the first 200 poses)."""
    out: dict[str, list[str]] = {name: [] for name in run.sent}
    for glove, recv in run.received.items():
        head = _slice(recv, slice(0, 200))
        best, best_n = None, 0
        for name, sent in run.sent.items():
            m, _ = match(sent, head, limits)
            n = int((m >= 0).sum())
            if n > best_n:
                best, best_n = name, n
        if best is not None:
            out[best].append(glove)
    return out


def _slice(recv: Received, sl: slice | np.ndarray) -> Received:
    return Received(
        recv.glove,
        recv.run[sl],
        recv.seq[sl],
        recv.t_mono_ns[sl],
        recv.recv_mono_ns[sl],
        recv.device_seq[sl],
        recv.raw[sl],
        None if recv.stream is None else recv.stream[sl],
        recv.ids,
    )


def merge(streams: Sequence[Received]) -> Received:
    """One fake's poses published under several glove ids, as one stream ordered by read time."""
    if len(streams) == 1:
        r = streams[0]
        return dataclasses.replace(r, stream=np.zeros(r.n, np.int64), ids=(r.glove,))
    cat = {
        f: np.concatenate([getattr(r, f) for r in streams])
        for f in ("run", "seq", "t_mono_ns", "recv_mono_ns", "device_seq", "raw")
    }
    stream = np.concatenate([np.full(r.n, k, np.int64) for k, r in enumerate(streams)])
    order = np.argsort(cat["t_mono_ns"], kind="stable")
    return Received(
        "+".join(r.glove for r in streams),
        run=cat["run"][order],
        seq=cat["seq"][order],
        t_mono_ns=cat["t_mono_ns"][order],
        recv_mono_ns=cat["recv_mono_ns"][order],
        device_seq=cat["device_seq"][order],
        raw=cat["raw"][order],
        stream=stream[order],
        ids=tuple(r.glove for r in streams),
    )


def check_glove(
    sent: SentLog, recv: Received, run: SoakRun, limits: Limits, fig: GloveFigures
) -> tuple[list[Failure], np.ndarray, np.ndarray]:
    """Failures for one glove; fills ``fig``. Returns also (read→recv, write→recv) latencies ns."""
    failures: list[Failure] = []
    g = recv.glove

    def fail(code: str, count: int, message: str) -> None:
        if count > 0:
            failures.append(Failure(code, g, int(count), message))

    m, why = match(sent, recv, limits)
    tolerated = tolerated_poses(sent, recv, why, limits)
    fig.corrupt_tolerated = int(tolerated.sum())
    why = np.where(tolerated, OK, why).astype(np.uint8)  # neither unmatched nor corrupt
    n_unmatched = int((why == UNMATCHED).sum())
    n_corrupt = int((why == CORRUPT).sum())
    n_dup = int((why == DUPLICATE).sum())

    def examples(code: int) -> str:
        return ", ".join(
            f"seq {int(recv.seq[i])} raw {[round(float(x), 3) for x in recv.raw[i]]}"
            + (f" device_seq {int(recv.device_seq[i])}" if recv.device_seq[i] >= 0 else "")
            for i in np.flatnonzero(why == code)[:3]
        )

    fail(
        "unmatched",
        n_unmatched,
        f"{n_unmatched} poses match no frame the fake sent ({examples(UNMATCHED)})",
    )
    fail(
        "corrupt_published",
        n_corrupt,
        f"{n_corrupt} poses carry a corrupted frame's content after its valid twin "
        f"({examples(CORRUPT)})",
    )
    fail(
        "duplicate",
        n_dup,
        f"{n_dup} poses repeat a frame already published ({examples(DUPLICATE)})",
    )

    # seq: strictly increasing per glove id (it continues across reconnects and restarts)
    stream = recv.stream if recv.stream is not None else np.zeros(recv.n, np.int64)
    n_seq_dup = n_seq_back = 0
    published = 0
    for k in np.unique(stream):
        seq_k = recv.seq[stream == k]
        dseq = np.diff(seq_k)
        n_seq_dup += int((dseq == 0).sum())
        n_seq_back += int((dseq < 0).sum())
        in_run = seq_k[recv.t_mono_ns[stream == k] <= run.t_stop_ns]
        if in_run.size:
            published += int(in_run.max() - in_run.min() + 1)
    fail("duplicate", n_seq_dup, f"{n_seq_dup} poses repeat the previous seq")
    fail("out_of_order", n_seq_back, f"{n_seq_back} times seq went backwards")

    ok = m >= 0
    mi = np.flatnonzero(ok)
    mm = m[ok]
    n_back = int((np.diff(mm) <= 0).sum())
    fail("out_of_order", n_back, f"{n_back} poses carry an earlier frame than the pose before")

    excused, _windows = excused_mask(
        sent, np.sort(sent.t_ns[mm]), run.faults, run.t_stop_ns, limits
    )
    if sent.protocol in WEAK_CHECKSUM_PROTOCOLS and sent.near_fault is not None:
        excused = excused | sent.near_fault
    required = ~excused
    req_cum = np.concatenate([[0], np.cumsum(required)])
    # where poses are matched by value alone, a run of identical frames (a held grasp) is
    # ambiguous: which of its frames went unpublished is unknowable. The matching takes the
    # earliest identical frame for each pose, so frames a reconnect discarded at the start of a
    # hold show up as missing at its end; they count as excused when the run has that many
    # excused frames matched to poses (the poses could as well have been those frames'
    # neighbours, leaving them unpublished), and as lost otherwise.
    run_start = movable_cum = None
    moved: dict[int, int] = {}  # run start -> excused frames already used to explain a loss
    if not uses_device_seq(sent, recv):
        run_start = identical_run_starts(sent.raw)
        matched = np.zeros(sent.n, bool)
        matched[mm] = True
        movable_cum = np.concatenate([[0], np.cumsum(excused & matched)])
    # the figures count what was written up to the stop mark (and read before it)
    in_run = sent.t_ns <= run.t_stop_ns
    fig.sent = int(in_run.sum())
    fig.sent_required = int((required & in_run).sum())
    fig.sent_excused = int((excused & in_run).sum())
    fig.corrupt_sent = sent.n_corrupt
    fig.garbage_bursts = sent.n_garbage
    fig.received = int((recv.t_mono_ns <= run.t_stop_ns).sum())

    lost = extra = transit = 0
    lost_excused = 0
    # received poses per stream up to each index, to count the unmatched ones between two matches
    same_cum = {int(k): np.concatenate([[0], np.cumsum(stream == k)]) for k in np.unique(stream)}
    # value-changing copies written before each frame (only where their poses are tolerated)
    copy_cum = np.zeros(sent.n + 1, np.int64)
    if sent.protocol in UNCHECKED_PROTOCOLS:
        from gloved.soak.fake import SENT_KINDS

        kinds = [SENT_KINDS.index(k) for k in VALUE_CORRUPTIONS]
        copy_cum[1:] = np.cumsum(np.isin(sent.corrupt_of, kinds))
    tol_cum = {
        int(k): np.concatenate([[0], np.cumsum((stream == k) & tolerated)])
        for k in np.unique(stream)
    }
    for a, b in zip(mi[:-1].tolist(), mi[1:].tolist(), strict=True):
        ma, mb = int(m[a]), int(m[b])
        if mb <= ma:
            continue  # counted as out_of_order above
        n = mb - ma - 1
        r = int(req_cum[mb] - req_cum[ma + 1])
        if stream[a] != stream[b]:
            continue  # a new glove id: what was published in between is unknown
        published_between = int(recv.seq[b] - recv.seq[a] - 1)
        cum = same_cum[int(stream[a])]
        received_between = int(cum[b] - cum[a + 1])  # unmatched poses, already failures
        gap = published_between - received_between  # published, not received
        # poses of tolerated corrupted lines were published from no frame; so may have been
        # poses published but not received, one per value-changing copy written after frame
        # ma and before frame mb whose pose was not among those received
        tolerated_between = int(tol_cum[int(stream[a])][b] - tol_cum[int(stream[a])][a + 1])
        unseen_copies = int(copy_cum[mb + 1] - copy_cum[ma + 1]) - tolerated_between
        from_frames = published_between - tolerated_between - min(gap, max(0, unseen_copies))
        if from_frames > n:
            extra += from_frames - n
        if gap < r:
            missing = r - gap
            if (
                run_start is not None
                and movable_cum is not None
                and n
                and run_start[mb - 1] == run_start[ma]
            ):
                s0 = int(run_start[ma])
                movable = min(missing, int(movable_cum[mb] - movable_cum[s0]) - moved.get(s0, 0))
                moved[s0] = moved.get(s0, 0) + movable
                missing -= movable
                lost_excused += movable
            lost += missing
        lost_excused += max(0, n - max(gap, r))
        if gap > 0 and not _outage(recv, a, b, run.faults):
            transit += gap
    if mi.size:
        # the tail: required frames after the last received one were lost
        tail = int(req_cum[-1] - req_cum[int(m[mi[-1]]) + 1])
        lost += tail
    fail("lost", lost, f"{lost} valid frames sent while connected were never published")
    fail("extra", extra, f"{extra} more poses were published than frames sent between receipts")
    fig.published = published
    fig.transit_loss = transit
    budget = limits.max_transit_loss * published
    if transit > budget:
        fail(
            "transit_loss",
            transit,
            f"{transit} poses ({100 * transit / max(published, 1):.2f} %) published but not "
            f"received with no outage to explain it (budget {100 * limits.max_transit_loss:g} %)",
        )
    fig.lost = lost
    fig.lost_excused = lost_excused

    # reconnect time after each replug / end of a disconnecting fault
    for f in run.faults:
        if f.kind != "unplug" or f.target != sent.name or not f.ok:
            continue
        k = int(np.searchsorted(recv.t_mono_ns, f.t_end_ns, side="left"))
        if k < recv.n:
            fig.reconnect_s.append((int(recv.t_mono_ns[k]) - f.t_end_ns) / 1e9)
    slow = [x for x in fig.reconnect_s if x > limits.max_reconnect_s]
    fail(
        "reconnect_slow",
        len(slow),
        f"{len(slow)} replugs took longer than {limits.max_reconnect_s:g} s to stream again "
        f"(worst {max(slow, default=0):.2f} s)",
    )

    lat_read = (recv.recv_mono_ns - recv.t_mono_ns).astype(np.int64)
    lat_write = (recv.recv_mono_ns[ok] - sent.t_ns[mm]).astype(np.int64)
    return failures, lat_read, lat_write


def theil_sen(x: np.ndarray, y: np.ndarray, max_points: int = 400) -> float:
    """Median of the pairwise slopes (y_j - y_i) / (x_j - x_i), x (n,), y (n,).

    A steady leak moves every pair, so it shows in full; a one-off step (the allocator's
    high-water mark rising once, after a 1 MiB request) moves only the pairs that straddle it,
    which the median ignores unless they are the majority — unlike a least-squares line, which a
    single step early in the window tilts. Uses at most ``max_points`` evenly spaced samples.
    """
    if x.shape[0] > max_points:
        pick = np.linspace(0, x.shape[0] - 1, max_points).round().astype(int)
        x, y = x[pick], y[pick]
    i, j = np.triu_indices(x.shape[0], k=1)
    dx = x[j] - x[i]
    ok = dx > 0
    return float(np.median((y[j] - y[i])[ok] / dx[ok])) if ok.any() else 0.0


def check_process(run: SoakRun, limits: Limits) -> tuple[list[Failure], dict[str, Any]]:
    """Daemon RSS, fds and threads over the run, and how it ended."""
    failures: list[Failure] = []
    info: dict[str, Any] = {}
    if run.daemon_exit_early is not None:
        code, t_exit = run.daemon_exit_early
        failures.append(
            Failure(
                "daemon_exit",
                None,
                1,
                f"the daemon exited with code {code} "
                f"{(t_exit - run.t_begin_ns) / 1e9:.1f} s into the run",
            )
        )
    elif run.daemon_exit_code not in (0, None):
        failures.append(
            Failure(
                "daemon_exit",
                None,
                1,
                f"the daemon exited with code {run.daemon_exit_code} on SIGTERM",
            )
        )
    info["daemon_exit_code"] = run.daemon_exit_code
    s = run.proc
    if not s:
        return failures, info
    t = np.array([p.t_ns for p in s], np.int64)
    rss = np.array([p.rss_kb for p in s], np.float64)
    thr = np.array([p.threads for p in s])
    fds = np.array([p.fds for p in s])
    # warm-up: the first warmup_s, and at least until every kind of fault of the run has
    # happened once (a first huge query or reconnect raises the allocator's high-water mark
    # once), and the kinds of limits.warmup_counts that often
    warm_end = t[0] + int(limits.warmup_s * 1e9)
    total = collections.Counter(f.kind for f in run.faults)
    need = {k: min(n, max(1, limits.warmup_counts.get(k, 1))) for k, n in total.items()}
    seen: collections.Counter[str] = collections.Counter()
    for f in sorted(run.faults, key=lambda f: f.t_start_ns):
        seen[f.kind] += 1
        if all(seen[k] >= n for k, n in need.items()):
            warm_end = max(warm_end, f.t_end_ns + 5_000_000_000)
            break
    info["warmup_end_s"] = float((warm_end - t[0]) / 1e9)
    warm = t >= warm_end
    info.update(
        rss_start_mb=float(rss[0] / 1024),
        rss_end_mb=float(rss[-1] / 1024),
        rss_max_mb=float(rss.max() / 1024),
        threads_start=int(thr[0]),
        threads_end=int(thr[-1]),
        threads_max=int(thr.max()),
        fds_start=int(fds[0]),
        fds_end=int(fds[-1]),
        fds_max=int(fds.max()),
        samples=len(s),
    )
    span_s = float((t[warm][-1] - t[warm][0]) / 1e9) if warm.sum() >= 2 else 0.0
    info["rss_warm_span_s"] = span_s
    if warm.sum() >= 3:
        tw = (t[warm] - t[warm][0]) / 3.6e12  # hours
        lsq_kb_h = float(np.polyfit(tw, rss[warm], 1)[0])
        robust_kb_h = theil_sen(tw, rss[warm])
        info["rss_after_warmup_mb"] = float(rss[warm][0] / 1024)
        info["rss_growth_mb_per_h"] = robust_kb_h / 1024
        info["rss_growth_lsq_mb_per_h"] = lsq_kb_h / 1024
        info["rss_end_minus_warmup_mb"] = float((rss[-1] - rss[warm][0]) / 1024)
        judged = bool(span_s >= limits.min_rss_span_s)
        info["rss_growth_judged"] = judged
        if judged and robust_kb_h / 1024 > limits.max_rss_growth_mb_per_h:
            failures.append(
                Failure(
                    "rss_growth",
                    None,
                    1,
                    f"RSS grew {robust_kb_h / 1024:.2f} MB/h after warm-up (Theil-Sen slope; "
                    f"least squares {lsq_kb_h / 1024:.2f} MB/h; limit "
                    f"{limits.max_rss_growth_mb_per_h:g} MB/h)",
                )
            )
        # fds and threads: growth means the end is above anything seen in the first 3/4 after
        # warm-up (pools that fill once, like Zenoh's runtime threads, plateau; a leak does not)
        fw, tw_ = fds[warm], thr[warm]
        half = max(1, 3 * fw.shape[0] // 4)
        head_fd, tail_fd = int(fw[:half].max()), int(fw[-3:].min())
        head_th, tail_th = int(tw_[:half].max()), int(tw_[-3:].min())
        info.update(fds_after_warmup=int(fw[0]), threads_after_warmup=int(tw_[0]))
        if tail_fd > head_fd:
            failures.append(
                Failure(
                    "fd_growth",
                    None,
                    tail_fd - head_fd,
                    f"open fds grew from {head_fd} to {tail_fd}",
                )
            )
        if tail_th > head_th:
            failures.append(
                Failure(
                    "thread_growth",
                    None,
                    tail_th - head_th,
                    f"threads grew from {head_th} to {tail_th}",
                )
            )
    return failures, info


def check(run: SoakRun, limits: Limits | None = None) -> Report:
    """Judge a whole soak run (see the module docstring)."""
    limits = limits or Limits()
    failures: list[Failure] = []
    gloves: list[GloveFigures] = []
    lat_read: list[np.ndarray] = []
    lat_write: list[np.ndarray] = []
    if run.decode_errors:
        reasons = sorted({str(e.get("reason", "?")) for e in run.decode_errors})[:3]
        failures.append(
            Failure(
                "decode_error",
                None,
                len(run.decode_errors),
                f"{len(run.decode_errors)} undecodable poses: {reasons}",
            )
        )
    owners = assign_gloves(run, limits)
    for name, sent in run.sent.items():
        ids = owners[name]
        fig = GloveFigures(fake=name, glove="+".join(ids) or None, protocol=sent.protocol)
        gloves.append(fig)
        if len(ids) != 1:
            failures.append(
                Failure(
                    "glove_ids",
                    name,
                    max(1, len(ids)),
                    f"fake {name} ({sent.protocol}) was seen under {len(ids)} glove ids {ids}; "
                    "it must keep one id across reconnects, or subscribers lose it",
                )
            )
            if not ids:
                failures.append(
                    Failure("no_frames", name, 1, f"no pose of fake {name} was ever received")
                )
                continue
        recv = merge([run.received[i] for i in ids])
        f_list, lr, lw = check_glove(sent, recv, run, limits, fig)
        failures += f_list
        lat_read.append(lr)
        lat_write.append(lw)
    counts = {k: 0 for k in FAULT_KINDS}
    for f in run.faults:
        counts[f.kind] = counts.get(f.kind, 0) + 1
        if not f.ok:
            failures.append(
                Failure(
                    "fault_error",
                    f.target,
                    1,
                    f"fault {f.kind} on {f.target or 'all'} failed: {f.detail.get('error', '?')}",
                )
            )
        for bad in f.detail.get("accepted", []):
            failures.append(
                Failure(
                    "bad_query_accepted",
                    None,
                    1,
                    f"malformed request {bad} was not refused with an error",
                )
            )
    for kind in limits.required_faults:
        if counts.get(kind, 0) == 0:
            failures.append(Failure("fault_missing", None, 1, f"no {kind} fault was injected"))
    p_fail, p_info = check_process(run, limits)
    failures += p_fail
    lat: dict[str, dict[str, float]] = {}
    for label, parts in (("read_to_subscriber", lat_read), ("write_to_subscriber", lat_write)):
        x = np.concatenate(parts) / 1e6 if parts else np.zeros(0)
        lat[label] = {
            "n": int(x.size),
            "p50": _pct(x, 50),
            "p99": _pct(x, 99),
            "max": float(x.max()) if x.size else math.nan,
        }
    rec = np.array([r for fig in gloves for r in fig.reconnect_s])
    reconnect = {
        "n": int(rec.size),
        "p50": _pct(rec, 50),
        "p99": _pct(rec, 99),
        "max": float(rec.max()) if rec.size else math.nan,
    }
    return Report(
        passed=not failures,
        failures=failures,
        gloves=gloves,
        latency_ms=lat,
        reconnect_s=reconnect,
        process=p_info,
        faults=counts,
        duration_s=(run.t_stop_ns - run.t_begin_ns) / 1e9,
        options=dict(run.options),
        fault_log=[
            {
                "t_s": round((f.t_start_ns - run.t_begin_ns) / 1e9, 3),
                "duration_s": round((f.t_end_ns - f.t_start_ns) / 1e9, 3),
                "kind": f.kind,
                "target": f.target,
                "ok": f.ok,
                **f.detail,
            }
            for f in run.faults
        ],
    )


# --- text -------------------------------------------------------------------------------------
def _f(x: float, fmt: str = ".2f") -> str:
    return "n/a" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def render(report: Report) -> str:
    """The report as text (Markdown tables), pass/fail first."""
    out = [f"# gloved soak: {'PASS' if report.passed else 'FAIL'}", ""]
    o = report.options
    if o:
        out.append("run: " + ", ".join(f"{k}={v}" for k, v in o.items()))
    out.append(f"measured span: {report.duration_s:.1f} s")
    out.append("")
    if report.failures:
        out.append("## Failures")
        for f in report.failures:
            out.append(f"- **{f.code}**{f' [{f.glove}]' if f.glove else ''}: {f.message}")
        out.append("")
    out += [
        "## Frames per glove",
        "",
        "| fake | glove id | protocol | sent | required | excused | corrupt sent | published "
        "| received | not received (no outage) | lost (required) | lost (excused) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for g in report.gloves:
        out.append(
            f"| {g.fake} | {g.glove or '-'} | {g.protocol} | {g.sent} | {g.sent_required} | "
            f"{g.sent_excused} | {g.corrupt_sent} | {g.published} | {g.received} | "
            f"{g.transit_loss} | {g.lost} | {g.lost_excused} |"
        )
    lat = report.latency_ms
    out += ["", "## Latency (ms)", "", "| path | n | p50 | p99 | max |", "|---|---|---|---|---|"]
    for label, v in lat.items():
        out.append(
            f"| {label} | {v['n']} | {_f(v['p50'], '.3f')} | {_f(v['p99'], '.3f')} | "
            f"{_f(v['max'], '.3f')} |"
        )
    r = report.reconnect_s
    out += [
        "",
        f"Reconnect after replug: n={r['n']}, p50 {_f(r['p50'])} s, p99 {_f(r['p99'])} s, "
        f"max {_f(r['max'])} s",
    ]
    p = report.process
    if p:
        growth = p.get("rss_growth_mb_per_h")
        lsq = p.get("rss_growth_lsq_mb_per_h")
        judged = "" if p.get("rss_growth_judged") else " (not judged: span after warm-up too short)"
        judged = (
            f" (Theil-Sen; least squares {_f(lsq if lsq is not None else math.nan, '.3f')}"
            f" MB/h; end - after warm-up {_f(p.get('rss_end_minus_warmup_mb', math.nan))}"
            f" MB){judged}"
        )
        out += [
            "",
            "## Daemon process",
            "",
            f"- RSS: start {_f(p.get('rss_start_mb', math.nan))} MB, after warm-up "
            f"{_f(p.get('rss_after_warmup_mb', math.nan))} MB, "
            f"end {_f(p.get('rss_end_mb', math.nan))} MB, "
            f"max {_f(p.get('rss_max_mb', math.nan))} MB; growth after warm-up "
            f"{_f(growth if growth is not None else math.nan, '.3f')} MB/h{judged}",
            f"- open fds: start {p.get('fds_start')}, after warm-up {p.get('fds_after_warmup')}, "
            f"end {p.get('fds_end')}, max {p.get('fds_max')}",
            f"- threads: start {p.get('threads_start')}, after warm-up "
            f"{p.get('threads_after_warmup')}, end {p.get('threads_end')}, "
            f"max {p.get('threads_max')}",
            f"- exit code on SIGTERM: {p.get('daemon_exit_code')}",
        ]
    out += ["", "## Faults injected", "", "| fault | count |", "|---|---|"]
    out += [f"| {k} | {v} |" for k, v in report.faults.items()]
    if report.fault_log:
        out += [
            "",
            "## Fault log",
            "",
            "| t (s) | fault | target | took (s) | ok | details |",
            "|---|---|---|---|---|---|",
        ]
        for entry in report.fault_log:
            extra = {
                k: v
                for k, v in entry.items()
                if k not in ("t_s", "duration_s", "kind", "target", "ok")
            }
            details = ", ".join(f"{k}={v}" for k, v in extra.items())
            out.append(
                f"| {entry['t_s']:.1f} | {entry['kind']} | {entry['target'] or 'all'} | "
                f"{entry['duration_s']:.2f} | {'yes' if entry['ok'] else 'NO'} | "
                f"{details} |"
            )
    return "\n".join(out) + "\n"


def as_mapping(report: Report) -> Mapping[str, Any]:
    return report.to_json()
