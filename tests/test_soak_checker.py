"""The soak checker on synthetic streams: each way a daemon can go wrong is caught, by name."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from gloved.soak import checker as sc
from gloved.soak.fake import SENT_DTYPE, SENT_KINDS

MS = 1_000_000
T0 = 10_000 * MS


def sent_log(
    n: int = 2000,
    *,
    device_seq: bool = True,
    name: str = "glove0",
    period_ns: int = MS,
    corrupt_of: dict[int, str] | None = None,
) -> sc.SentLog:
    i = np.arange(n)
    # a slow motion with long holds, so raw values repeat (like a hand holding a grasp)
    raw = np.column_stack([np.round(500 + 400 * np.sin(i / 300.0 + k)) for k in range(5)])
    raw[500:700] = raw[500]  # a static hold: 200 identical frames
    co = np.zeros(n, np.uint8)
    for k, kind in (corrupt_of or {}).items():
        co[k] = SENT_KINDS.index(kind)
    return sc.SentLog(
        name=name,
        protocol="dg5-vhand" if device_seq else "lucidgloves",
        t_ns=T0 + i * period_ns,
        raw=raw.astype(float),
        device_seq=i.astype(np.int64) if device_seq else np.full(n, -1, np.int64),
        corrupt_of=co,
        n_corrupt=len(corrupt_of or {}),
    )


def received(
    sent: sc.SentLog,
    frames: list[int],
    *,
    seqs: list[int] | None = None,
    runs: list[int] | None = None,
    glove: str = "dg5-vhand-1-left",
    raw_override: dict[int, list[float]] | None = None,
) -> sc.Received:
    idx = np.asarray(frames, np.int64)
    raw = sent.raw[idx].copy()
    for pos, values in (raw_override or {}).items():
        raw[pos] = values
    t_read = sent.t_ns[idx] + 200_000
    return sc.Received(
        glove=glove,
        run=np.asarray(runs if runs is not None else [0] * len(frames), np.int64),
        seq=np.asarray(seqs if seqs is not None else range(len(frames)), np.int64),
        t_mono_ns=t_read,
        recv_mono_ns=t_read + 500_000,
        device_seq=sent.device_seq[idx],
        raw=raw,
    )


def soak_run(
    sent: sc.SentLog, recv: sc.Received, faults: list[sc.Fault] | None = None, **kw
) -> sc.SoakRun:
    return sc.SoakRun(
        sent={sent.name: sent},
        received={recv.glove: recv},
        faults=faults or [],
        proc=[],
        t_begin_ns=T0,
        t_stop_ns=int(sent.t_ns[-1]) + MS,
        **kw,
    )


def codes(report: sc.Report) -> set[str]:
    return {f.code for f in report.failures}


def test_the_checker_knows_every_corruption_the_fakes_make():
    from gloved.drivers.fake import CORRUPT_KINDS, FAULT_KINDS

    assert sc.CORRUPTIONS == CORRUPT_KINDS  # one vocabulary: the fakes' kinds, in their order
    assert set(sc.VALUE_CORRUPTIONS) <= set(CORRUPT_KINDS) <= set(FAULT_KINDS)
    assert set(CORRUPT_KINDS) <= set(SENT_KINDS)  # each has a code in the sent log


@pytest.mark.parametrize("device_seq", [True, False])
def test_a_perfect_stream_passes_with_every_count_equal(device_seq):
    sent = sent_log(device_seq=device_seq)
    rep = sc.check(soak_run(sent, received(sent, list(range(sent.n)))), sc.Limits(settle_s=0))
    assert rep.passed, rep.failures
    g = rep.gloves[0]
    assert g.sent == g.sent_required == g.published == g.received == sent.n
    assert g.lost == 0
    assert rep.latency_ms["read_to_subscriber"]["p50"] == pytest.approx(0.5)
    assert rep.latency_ms["write_to_subscriber"]["p50"] == pytest.approx(0.7)


@pytest.mark.parametrize("device_seq", [True, False])
def test_a_frame_published_twice_is_a_duplicate(device_seq):
    sent = sent_log(device_seq=device_seq)
    frames = list(range(sent.n))
    frames.insert(601, 600)  # inside the static hold, where raw values alone look alike
    rep = sc.check(soak_run(sent, received(sent, frames)))
    assert not rep.passed
    assert codes(rep) & {"duplicate", "extra", "unmatched"}
    if device_seq:
        assert "duplicate" in codes(rep)


def test_a_dropped_frame_is_lost_when_nothing_excuses_it():
    sent = sent_log()
    frames = [i for i in range(sent.n) if i != 1234]
    rep = sc.check(soak_run(sent, received(sent, frames)))
    assert codes(rep) == {"lost"}
    assert rep.gloves[0].lost == 1


def test_a_seq_gap_without_outage_is_transit_loss_and_with_a_subscriber_restart_is_not():
    sent = sent_log()
    frames = [i for i in range(sent.n) if not 1000 <= i < 1010]
    seqs = [i for i in range(sent.n) if not 1000 <= i < 1010]  # published, not received
    strict = sc.Limits(max_transit_loss=0.0)
    rep = sc.check(soak_run(sent, received(sent, frames, seqs=seqs)), strict)
    assert codes(rep) == {"transit_loss"}
    assert rep.gloves[0].transit_loss == 10
    # within the budget (Zenoh's congestion control DROP) it is a figure, not a failure
    rep = sc.check(
        soak_run(sent, received(sent, frames, seqs=seqs)), sc.Limits(max_transit_loss=0.01)
    )
    assert rep.passed and rep.gloves[0].transit_loss == 10
    runs = [0 if i < 1000 else 1 for i in frames]
    rep = sc.check(soak_run(sent, received(sent, frames, seqs=seqs, runs=runs)), strict)
    assert rep.passed, rep.failures
    assert rep.gloves[0].published == sent.n and rep.gloves[0].received == sent.n - 10


def test_a_router_outage_excuses_poses_published_but_not_received():
    sent = sent_log()
    frames = [i for i in range(sent.n) if not 1000 <= i < 1300]
    seqs = frames
    outage = sc.Fault("router_restart", None, int(sent.t_ns[1000]), int(sent.t_ns[1300]))
    rep = sc.check(soak_run(sent, received(sent, frames, seqs=seqs), [outage]))
    assert rep.passed, rep.failures


def test_frames_lost_in_an_unplug_window_are_excused_but_not_outside_it():
    sent = sent_log()
    unplug = sc.Fault("unplug", "glove0", int(sent.t_ns[1000]), int(sent.t_ns[1200]))
    frames = [i for i in range(sent.n) if not 990 <= i < 1250]  # lost up to the first after
    seqs = list(range(len(frames)))  # the daemon never saw them: no seq gap
    rep = sc.check(soak_run(sent, received(sent, frames, seqs=seqs), [unplug]))
    assert rep.passed, rep.failures
    assert rep.gloves[0].lost_excused == 260
    assert rep.reconnect_s["n"] == 1
    assert rep.reconnect_s["max"] == pytest.approx(50.2e-3)
    # the same loss with no fault to explain it
    rep = sc.check(soak_run(sent, received(sent, frames, seqs=seqs)))
    assert codes(rep) == {"lost"}
    assert rep.gloves[0].lost == 260
    # and a fault on the other glove does not excuse it
    other = sc.Fault("unplug", "glove1", unplug.t_start_ns, unplug.t_end_ns)
    rep = sc.check(soak_run(sent, received(sent, frames, seqs=seqs), [other]))
    assert "lost" in codes(rep)


def test_a_frame_a_reconnect_discarded_inside_a_held_grasp_is_excused_a_later_loss_is_not():
    # matched by value alone (LucidGloves), 100 Hz: a stall during the static hold (frames
    # 500-699 identical), and the reconnect discards frame 600 too; matching each pose to the
    # earliest identical frame then misses 41 frames at the end of the hold, past the stall's
    # window (which ends 0.25 s after the first frame received after it)
    sent = sent_log(device_seq=False, period_ns=10 * MS)
    stall = sc.Fault("stall_long", "glove0", int(sent.t_ns[560]), int(sent.t_ns[600]))
    frames = [i for i in range(sent.n) if not 560 <= i <= 600]
    rep = sc.check(soak_run(sent, received(sent, frames, seqs=list(range(len(frames)))), [stall]))
    assert rep.passed, rep.failures
    assert rep.gloves[0].lost == 0 and rep.gloves[0].lost_excused == 41
    # the same hold with a frame missing and no fault to put it in: a loss
    frames = [i for i in range(sent.n) if i != 650]
    rep = sc.check(soak_run(sent, received(sent, frames, seqs=list(range(len(frames))))))
    assert codes(rep) == {"lost"} and rep.gloves[0].lost == 1
    # a loss in another hold, which no window touches, stays a loss beside the excused stall
    sent = sent_log(device_seq=False, period_ns=10 * MS)
    sent.raw[1600:1700] = sent.raw[1600]  # before the log's identity index is first built
    frames = [i for i in range(sent.n) if not 560 <= i <= 600 and i != 1650]
    rep = sc.check(soak_run(sent, received(sent, frames, seqs=list(range(len(frames)))), [stall]))
    assert codes(rep) == {"lost"} and rep.gloves[0].lost == 1


def test_a_slow_reconnect_fails_with_its_time():
    sent = sent_log()
    unplug = sc.Fault("unplug", "glove0", int(sent.t_ns[100]), int(sent.t_ns[200]))
    frames = [i for i in range(sent.n) if not 100 <= i < 1500]
    rep = sc.check(
        soak_run(sent, received(sent, frames, seqs=list(range(len(frames)))), [unplug]),
        sc.Limits(max_reconnect_s=1.0),
    )
    assert codes(rep) == {"reconnect_slow"}
    assert "1.30 s" in rep.failures[0].message


def test_a_published_bad_checksum_copy_is_caught_as_corrupt():
    sent = sent_log(corrupt_of={800: "bad_checksum"})
    frames = list(range(sent.n))
    frames.insert(800, 800)  # the corrupt copy went out as a pose just before its valid twin
    rep = sc.check(soak_run(sent, received(sent, frames)))
    assert "corrupt_published" in codes(rep)


def test_a_pose_with_values_the_glove_never_sent_is_unmatched():
    sent = sent_log()
    rep = sc.check(
        soak_run(sent, received(sent, list(range(sent.n)), raw_override={300: [1, 2, 3, 4, 5]}))
    )
    assert "unmatched" in codes(rep)
    assert "raw [1.0, 2.0, 3.0, 4.0, 5.0]" in next(
        f.message for f in rep.failures if f.code == "unmatched"
    )


def test_reordered_poses_and_repeated_seq_are_caught():
    sent = sent_log()
    frames = list(range(sent.n))
    frames[100], frames[101] = frames[101], frames[100]
    rep = sc.check(soak_run(sent, received(sent, frames)))
    assert codes(rep) & {"out_of_order", "duplicate"}
    seqs = list(range(sent.n))
    seqs[50] = 49
    rep = sc.check(soak_run(sent, received(sent, list(range(sent.n)), seqs=seqs)))
    assert "duplicate" in codes(rep)


def test_frames_lost_at_the_tail_before_the_stop_mark_are_lost():
    sent = sent_log()
    rep = sc.check(soak_run(sent, received(sent, list(range(sent.n - 100)))))
    assert codes(rep) == {"lost"}
    assert rep.gloves[0].lost == 100


def test_a_glove_seen_under_two_ids_or_none_fails():
    sent = sent_log()
    a = received(sent, list(range(1000)), glove="id-a")
    b = received(sent, list(range(1000, sent.n)), glove="id-b")
    run = sc.SoakRun(
        sent={"glove0": sent},
        received={"id-a": a, "id-b": b},
        faults=[],
        proc=[],
        t_begin_ns=T0,
        t_stop_ns=int(sent.t_ns[-1]),
    )
    assert "glove_ids" in codes(sc.check(run))
    run.received = {}
    assert {"glove_ids", "no_frames"} <= codes(sc.check(run))


def test_decode_errors_daemon_exit_missing_and_failed_faults_are_reported():
    sent = sent_log()
    run = soak_run(
        sent,
        received(sent, list(range(sent.n))),
        [
            sc.Fault("sighup", None, T0, T0, ok=False, detail={"error": "no pid"}),
            sc.Fault("bad_query", None, T0, T0, detail={"accepted": ["calibrate: 5"]}),
        ],
        decode_errors=[{"reason": "pose payload: field 'seq' missing"}],
        daemon_exit_early=(1, T0 + 5_000 * MS),
    )
    rep = sc.check(run, sc.Limits(required_faults=("unplug",)))
    assert codes(rep) == {
        "decode_error",
        "daemon_exit",
        "fault_error",
        "fault_missing",
        "bad_query_accepted",
    }
    text = sc.render(rep)
    assert text.startswith("# gloved soak: FAIL")
    assert "daemon exited with code 1" in text
    json.dumps(rep.to_json())  # serialisable as is


def test_process_growth_is_judged_only_after_warmup_over_a_long_enough_span():
    sent = sent_log()
    hour = 3600 * 10**9

    def samples(rss_slope_kb_h: float, fd_end: int, span_h: float) -> list[sc.ProcSample]:
        ts = np.linspace(0, span_h * hour, 50).astype(np.int64)
        return [
            sc.ProcSample(
                int(T0 + t), int(40_000 + rss_slope_kb_h * t / hour), 12, 20 if k < 45 else fd_end
            )
            for k, t in enumerate(ts)
        ]

    run = soak_run(sent, received(sent, list(range(sent.n))))
    run.proc = samples(200, 20, 0.5)
    rep = sc.check(run)
    assert rep.passed, rep.failures
    assert rep.process["rss_growth_mb_per_h"] == pytest.approx(200 / 1024, rel=0.05)
    run.proc = samples(3000, 23, 0.5)
    rep = sc.check(run)
    assert codes(rep) == {"rss_growth", "fd_growth"}
    run.proc = samples(3000, 20, 0.05)  # 3 minutes: growth printed, not judged
    rep = sc.check(run)
    assert rep.passed and rep.process["rss_growth_judged"] is False


def test_warm_up_lasts_until_the_router_restarts_of_the_warm_up_round_are_done():
    sent = sent_log()
    minute = 60 * 10**9
    run = soak_run(sent, received(sent, list(range(sent.n))))
    hup = T0 + 30 * minute
    run.faults = [
        sc.Fault("router_restart", None, T0 + k * minute, T0 + k * minute + MS) for k in range(1, 6)
    ] + [sc.Fault("sighup", None, hup, hup)]
    ts = np.linspace(0, 40 * minute, 200).astype(np.int64)
    run.proc = [sc.ProcSample(int(T0 + t), 40_000, 12, 20) for t in ts]
    once = sc.check(run, sc.Limits(warmup_s=0.0)).process["warmup_end_s"]
    three = sc.check(run, sc.Limits(warmup_s=0.0, warmup_counts={"router_restart": 3}))
    more = sc.check(run, sc.Limits(warmup_s=0.0, warmup_counts={"router_restart": 99}))
    assert once == pytest.approx(30 * 60 + 5, abs=1)  # every kind once: the sighup at 30 min
    assert three.process["warmup_end_s"] == pytest.approx(once)  # the sighup comes later still
    run.faults = run.faults[:5]
    assert sc.check(run, sc.Limits(warmup_s=0.0, warmup_counts={"router_restart": 3})).process[
        "warmup_end_s"
    ] == pytest.approx(3 * 60 + 5, abs=1)
    assert more.process["warmup_end_s"] == pytest.approx(once)  # as often as the run has it


def test_sent_records_mark_the_frame_a_corrupted_copy_was_made_of():
    rec = np.zeros(6, SENT_DTYPE)
    kinds = ["frame", "garbage", "bad_checksum", "frame", "truncated", "frame"]
    rec["kind"] = [SENT_KINDS.index(k) for k in kinds]
    rec["counter"] = [0, -1, -1, 1, -1, 2]
    rec["t_ns"] = np.arange(6) * MS
    rec["raw"][:] = np.nan
    for i in (0, 3, 5):
        rec["raw"][i] = [i] * 5
    log = sc.SentLog.from_records("glove0", "dg5-vhand", rec, device_seq_modulo=2**32)
    assert log.n == 3
    assert [SENT_KINDS[k] if k else "" for k in log.corrupt_of] == ["", "bad_checksum", "truncated"]
    assert log.n_corrupt == 2 and log.n_garbage == 1
    assert log.device_seq.tolist() == [0, 1, 2]


def test_growth_is_the_robust_slope_a_one_off_step_does_not_count_a_staircase_does():
    hours = np.linspace(0, 0.5, 200)
    step = np.where(hours > 0.1, 1024.0, 0.0)  # +1 MB once, early (allocator high-water mark)
    assert sc.theil_sen(hours, 40_000 + step) == pytest.approx(0.0, abs=1e-9)
    assert np.polyfit(hours, 40_000 + step, 1)[0] > 1024  # a least-squares line is tilted by it
    stairs = 256.0 * np.floor(hours / 0.05)  # +256 kB every 3 minutes: a leak
    assert sc.theil_sen(hours, 40_000 + stairs) == pytest.approx(256 / 0.05, rel=0.15)
    ramp = 40_000 + 2048.0 * hours
    assert sc.theil_sen(hours, ramp) == pytest.approx(2048.0)


# --- the corruption classes: what the checker requires of each ---------------------------------
def test_a_corrupted_line_on_lucidgloves_may_be_published_once_per_copy():
    # no checksum: a line with a lost byte or a changed digit cannot be told from the glove's
    sent = sent_log(device_seq=False, corrupt_of={1000: "digit_sub", 1500: "impostor"})
    frames = list(range(sent.n))
    # one pose from each corrupted line, published just before its twin (seq counts it)
    frames.insert(1500, 1500)
    frames.insert(1000, 1000)
    recv = received(
        sent,
        frames,
        raw_override={1000: [1.0, 2.0, 3.0, 4.0, 5.0], 1501: [4000.0, 9.0, 9.0, 9.0, 9.0]},
    )
    rep = sc.check(soak_run(sent, recv), sc.Limits(settle_s=0))
    assert rep.passed, rep.failures
    assert rep.gloves[0].corrupt_tolerated == 2 and rep.gloves[0].lost == 0


def test_more_poses_than_corrupted_lines_on_lucidgloves_fail_as_unmatched():
    sent = sent_log(device_seq=False, corrupt_of={1000: "byte_loss"})
    frames = list(range(sent.n))
    frames.insert(1000, 1000)
    frames.insert(1000, 1000)  # two poses for one copy
    recv = received(sent, frames, raw_override={1000: [1.0] * 5, 1001: [2.0] * 5})
    rep = sc.check(soak_run(sent, recv), sc.Limits(settle_s=0))
    assert "unmatched" in codes(rep)
    assert rep.gloves[0].corrupt_tolerated == 1
    # and with no copy at all, a pose of values never sent is a failure
    sent = sent_log(device_seq=False)
    recv = received(sent, list(range(sent.n)), raw_override={700: [1.0] * 5})
    assert "unmatched" in codes(sc.check(soak_run(sent, recv)))


def test_an_impostor_published_on_a_checksummed_protocol_fails():
    sent = sent_log(corrupt_of={1200: "impostor"})
    frames = list(range(sent.n))
    frames.insert(1200, 1200)
    recv = received(sent, frames, raw_override={1200: [7.0] * 5})
    recv.device_seq[1200] = 99_999  # another glove's frame counter
    rep = sc.check(soak_run(sent, recv))
    assert "unmatched" in codes(rep) and rep.gloves[0].corrupt_tolerated == 0


def test_frames_beside_garbage_may_be_lost_on_the_8_bit_5dt_protocol_only():
    base = sent_log(device_seq=False, corrupt_of={1300: "bad_checksum"})
    near = np.zeros(base.n, bool)
    near[[1299, 1300]] = True  # the frames on either side of the copy
    frames = [i for i in range(base.n) if i not in (1299, 1300)]
    weak = dataclasses.replace(base, protocol="5dt-serial", near_fault=near)
    rep = sc.check(soak_run(weak, received(weak, frames)), sc.Limits(settle_s=0))
    assert rep.passed, rep.failures
    assert rep.gloves[0].lost_excused == 2
    strong = dataclasses.replace(base, protocol="5dt-ultra-serial", near_fault=near)
    assert "lost" in codes(sc.check(soak_run(strong, received(strong, frames))))
    # a frame lost away from any fault is lost on the 8-bit protocol too
    frames = [i for i in range(base.n) if i != 1700]
    assert "lost" in codes(sc.check(soak_run(weak, received(weak, frames))))


def test_sent_records_of_the_new_corruptions_mark_their_frame_and_its_neighbours():
    kinds = ["frame", "frame", "byte_loss", "frame", "garbage", "frame", "impostor", "frame"]
    rec = np.zeros(len(kinds), SENT_DTYPE)
    rec["kind"] = [SENT_KINDS.index(k) for k in kinds]
    counter = 0
    for i, k in enumerate(kinds):
        rec["counter"][i] = counter if k == "frame" else -1
        counter += k == "frame"
    rec["t_ns"] = np.arange(len(kinds)) * MS
    log = sc.SentLog.from_records("g", "5dt-serial", rec, None)
    assert log.n == 5 and log.n_corrupt == 2 and log.n_garbage == 1
    assert [SENT_KINDS[k] if k else "" for k in log.corrupt_of] == [
        "",
        "",
        "byte_loss",
        "",
        "impostor",
    ]
    assert log.near_fault is not None
    assert log.near_fault.tolist() == [False, True, True, True, True]
    kinds = ["frame"] * 4 + ["garbage"] + ["frame"] * 6
    rec = np.zeros(len(kinds), SENT_DTYPE)
    rec["kind"] = [SENT_KINDS.index(k) for k in kinds]
    log = sc.SentLog.from_records("g", "5dt-serial", rec, None)
    # the frame before the burst and the three after it
    assert np.flatnonzero(log.near_fault).tolist() == [3, 4, 5, 6]
    assert set(sc.CORRUPTIONS) <= set(sc.FAULT_REQUIREMENTS) <= set(sc.FAULT_KINDS)


def lucid_log(corrupt_of: dict[int, str], n: int = 3000) -> sc.SentLog:
    """A LucidGloves stream like the soak's recorded grasp: four fingers at full scale and the
    thumb wandering over a few values, so each pose's values recur within a second, and a
    200-frame static hold."""
    i = np.arange(n)
    raw = np.full((n, 5), 1023.0)
    raw[:, 0] = 925 + np.round(5 * np.sin(i / 3.7))
    raw[500:700, 0] = 900.0
    co = np.zeros(n, np.uint8)
    for k, kind in corrupt_of.items():
        co[k] = SENT_KINDS.index(kind)
    return sc.SentLog(
        name="glove1",
        protocol="lucidgloves",
        t_ns=T0 + i * 2 * MS,
        raw=raw,
        device_seq=np.full(n, -1, np.int64),
        corrupt_of=co,
        n_corrupt=len(corrupt_of),
    )


@pytest.mark.parametrize(
    "case",
    [
        "copy_keeps_the_curls",  # a byte lost from the joystick: the copy reads as its frame
        "copy_reads_as_a_later_frame",  # a digit changed into a value sent a few frames later
        "copies_back_to_back",  # three copies in a row, each read with its frame's curls
        "copy_in_a_hold_keeps_the_curls",
        "copy_in_a_hold_rejected",  # the driver dropped the copy's line: no pose from it
        "copy_pose_not_received",  # the copy's pose published, lost on the way
    ],
)
def test_a_lucidgloves_copy_with_a_sent_frames_curls_keeps_the_matching_in_step(case):
    # the short soak's failure: a byte_loss copy whose five curls equal its frame's was
    # matched to a later identical frame, putting every later pose ahead of its own (725
    # duplicates, 723 lost, 600 extra in one run)
    at = {"copy_in_a_hold_keeps_the_curls": 600, "copy_in_a_hold_rejected": 600}.get(case, 1000)
    copies = [at, at + 1, at + 2] if case == "copies_back_to_back" else [at]
    sent = lucid_log(dict.fromkeys(copies, "byte_loss"))
    frames = list(range(sent.n))
    override: dict[int, list[float]] = {}
    seqs = None
    if case != "copy_in_a_hold_rejected":
        for k in reversed(copies):
            frames.insert(k, k)  # the copy's pose, right before its frame's
    if case == "copy_reads_as_a_later_frame":
        later = next(k for k in range(at + 1, at + 20) if sent.raw[k, 0] != sent.raw[at, 0])
        override[at] = sent.raw[later].tolist()
    if case == "copy_pose_not_received":
        seqs = [k for k in range(len(frames)) if k != at]
        del frames[at]
    recv = received(sent, frames, seqs=seqs, raw_override=override, glove="lucidgloves-x")
    rep = sc.check(soak_run(sent, recv), sc.Limits(settle_s=0))
    assert rep.passed, rep.failures
    g = rep.gloves[0]
    assert g.lost == 0 and g.lost_excused == 0
    received_copies = 0 if case in ("copy_in_a_hold_rejected", "copy_pose_not_received") else 1
    assert g.corrupt_tolerated == received_copies * len(copies)
    m, _why = sc.match(sent, recv, sc.Limits())
    assert sorted(m[m >= 0].tolist()) == list(range(sent.n))  # every frame matched once


def test_a_lucidgloves_copy_may_not_hide_a_duplicate_or_a_lost_frame():
    sent = lucid_log({1000: "byte_loss"})
    frames = list(range(sent.n))
    frames[1000:1000] = [1000, 1000]  # two poses with the copy's curls: one too many
    recv = received(sent, frames, glove="lucidgloves-x")
    rep = sc.check(soak_run(sent, recv), sc.Limits(settle_s=0))
    assert not rep.passed and rep.gloves[0].corrupt_tolerated == 1
    frames = list(range(sent.n))
    frames.insert(1000, 1000)
    del frames[1005]  # a frame right after the copy never published
    recv = received(sent, frames, glove="lucidgloves-x")
    rep = sc.check(soak_run(sent, recv), sc.Limits(settle_s=0))
    assert "lost" in codes(rep)


def test_a_lucidgloves_copy_keeping_the_curls_then_one_changing_them_keeps_step():
    # the 30-minute soak's failure: two digit_sub copies back to back inside a run of three
    # identical frames; the first copy read as its frame, the second with a curl changed to a
    # value never sent. Counting the first copy's run of identical poses stopped at the second
    # copy's pose, so the first was taken for its frame, every later pose one frame ahead, and
    # each then jumped to a later frame with its values (678 duplicates, 677 lost, 677 extra)
    probe = lucid_log({})
    k = next(
        j for j in range(1000, probe.n - 2)
        if probe.raw[j - 1, 0] == probe.raw[j, 0] == probe.raw[j + 1, 0]
    )  # fmt: skip
    sent = lucid_log({k: "digit_sub", k + 1: "digit_sub"})
    frames = list(range(sent.n))
    frames.insert(k + 1, k + 1)  # the second copy's pose, right before frame k + 1's
    frames.insert(k, k)  # the first copy's pose (its frame's curls), right before frame k's
    changed = sent.raw[k + 1].tolist()
    changed[1] = 1013.0  # a digit changed: a value the glove never sent
    recv = received(sent, frames, raw_override={k + 2: changed}, glove="lucidgloves-x")
    rep = sc.check(soak_run(sent, recv), sc.Limits(settle_s=0))
    assert rep.passed, rep.failures
    assert rep.gloves[0].lost == 0 and rep.gloves[0].corrupt_tolerated == 2
    m, _why = sc.match(sent, recv, sc.Limits())
    assert sorted(m[m >= 0].tolist()) == list(range(sent.n))
