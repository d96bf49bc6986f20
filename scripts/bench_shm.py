"""Benchmark hil_shm against python-can's udp_multicast, side by side in one run.

For each bus, in rounds interleaved A/B/A/B (the host is shared; the table gives medians over the
rounds, and the worst max):

- ``send`` and ``recv`` cost per frame: one process, two bus objects, each call timed alone
  (recv of a frame already waiting, ``recv(timeout)`` that returns at once);
- one-way latency between two processes: every ``--period-us`` the sender (released on absolute
  deadlines like the real-time target, hil/rt: sleep to r - 100 µs, then spin) builds a probe
  frame carrying its number, reads ``perf_counter_ns()`` (CLOCK_MONOTONIC, one clock for every
  process on Linux) and calls ``send``; the reader waits in ``recv(timeout=1.0)`` and reads its
  clock when recv returns. The Message is built before the clock read: building it is the
  application's cost, not the bus's (``build`` gives it apart). For hil_shm the one-way time is
  also split at the bus's own stamps: the frame's claim (its timestamp), the
  writer's wake-up syscall and the reader's return from its sleep (``Ring.last_wake_ns``,
  ``last_woken_ns``, ``last_built_ns``);
- sustained ``--rate`` frames/s for ``--sustain-s`` between two processes (bursts of 10 frames
  every 10/rate s, like a 1 kHz HIL tick with ten frames): frames lost = sent - received.

``hil_shm`` uses the compiled lock-free ring where it is built (``hil.can._shm_ring``) and its
default ``wait="auto"``; ``hil_shm-pipe`` and ``hil_shm-futex`` force the reader's wake-up (a byte
to its FIFO, or ``FUTEX_WAKE``; both sleep in one C call, ``Ring.wait``), ``hil_shm-futex-py`` is
the futex wait of before that call (the wait loop in Python, ``hil.can.shm_wait.wait_futex``, as
flock segments still do), ``hil_shm-poll`` is ``wait="poll"`` (20 µs sleeps);
``hil_shm-flock`` is the pure-Python fallback (``HIL_SHM_LOCK_FREE=0``: writers take ``flock``).
``pipe-floor`` is the host's wake floor: the same one-way probe through a plain pipe, the reader
blocked in ``os.read`` (latency only; the clock read just before ``os.write``). ``--locks`` adds
what one lock/unlock pair of each candidate primitive costs here (flock, a process-shared POSIX
semaphore through ctypes) beside a bare ctypes call and a whole lock-free send. hil_shm runs in
the host's namespace; udp_multicast only inside a private network namespace
(``hil.testing.netns``). All run as the same worker command
(``--worker``), so all pay the same process start-up; ``--cpu N`` pins every worker and its
children to CPU N; ``--baseline DIR`` runs every hil_shm bus a second time in each round with
``hil`` imported from another checkout DIR (its compiled module built in place; the row is named
after DIR; repeatable), so versions are compared in one run. A baseline of main, say::

    mkdir -p /tmp/main && git archive main hil | tar -x -C /tmp/main && cd /tmp/main
    cc -O3 -shared -fPIC $(python3-config --includes) hil/can/_shm_ring.c
        -o hil/can/_shm_ring$(python3-config --extension-suffix)   # one line

Usage::

    python scripts/bench_shm.py                 # every bus and the floor, 2 rounds, a table
    python scripts/bench_shm.py --rounds 3 --json out.json
    python scripts/bench_shm.py --rounds 3 --only hil_shm-pipe,hil_shm-futex,pipe-floor
    python scripts/bench_shm.py --rounds 3 --only hil_shm,pipe-floor --baseline /tmp/main
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import statistics
import struct
import subprocess
import sys
import time
import uuid
from pathlib import Path
from typing import Any

import can

ROOT = Path(__file__).resolve().parent.parent
#: --baseline: the workers of the second version import hil from the checkout named here
ROOT_ENV = "BENCH_SHM_HIL_ROOT"
sys.path.insert(0, os.environ.get(ROOT_ENV, str(ROOT)))

BURST = 10
#: hil_shm (lock-free ring, wait="auto"), its wait modes forced, hil_shm-flock (the fallback's
#: flock writers), python-can's udp_multicast, and the wake floor of a plain pipe
BUSES = ("hil_shm", "hil_shm-pipe", "hil_shm-futex", "hil_shm-futex-py", "hil_shm-poll", "hil_shm-flock",
         "udp_multicast", "pipe-floor")


def _bus_list(text: str) -> list[str]:
    buses = [b.strip() for b in text.split(",") if b.strip()]
    bad = [b for b in buses if b not in BUSES]
    if bad or not buses:
        raise argparse.ArgumentTypeError(f"unknown bus {bad or text!r}: expected some of {', '.join(BUSES)}")
    return buses


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def _open(interface: str, channel: str) -> can.BusABC:
    if interface in ("hil_shm-poll", "hil_shm-pipe", "hil_shm-futex"):  # a wait mode forced
        return can.Bus(interface="hil_shm", channel=channel, wait=interface.split("-")[1])
    if interface == "hil_shm-futex-py":  # the Python wait loop (a private switch, for this A/B only)
        bus = can.Bus(interface="hil_shm", channel=channel, wait="futex")
        bus._ring_wait = None  # type: ignore[attr-defined]
        return bus
    if interface == "hil_shm-flock":  # the worker set HIL_SHM_LOCK_FREE=0 (inherited by its children)
        return can.Bus(interface="hil_shm", channel=channel)
    return can.Bus(interface=interface, channel=channel)


def measure_locks(n: int) -> dict[str, float]:
    """Median µs of one lock/unlock pair of each candidate primitive, a bare ctypes call, and a
    lock-free hil_shm send, all in this process on a segment-sized file in /dev/shm."""
    import ctypes
    import fcntl
    import mmap

    def med(fn: Any) -> float:
        ts = []
        for _ in range(n):
            t0 = time.perf_counter_ns()
            fn()
            ts.append(time.perf_counter_ns() - t0)
        return statistics.median(ts) / 1e3

    libc = ctypes.CDLL(None, use_errno=True)
    path = f"/dev/shm/hil_shm_bench_locks.{os.getpid()}"
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o600)
    try:
        os.ftruncate(fd, 4096)
        mm = mmap.mmap(fd, 4096)
        view = ctypes.c_char.from_buffer(mm)
        sem = ctypes.c_void_p(ctypes.addressof(view))
        libc.sem_init(sem, 1, 1)  # process-shared, in the mapping
        sem_wait, sem_post, getpid = libc.sem_wait, libc.sem_post, libc.getpid

        def flock_pair() -> None:
            fcntl.flock(fd, fcntl.LOCK_EX)
            fcntl.flock(fd, fcntl.LOCK_UN)

        def sem_pair() -> None:
            sem_wait(sem)
            sem_post(sem)

        out = {"flock_pair_us": med(flock_pair), "posix_sem_ctypes_pair_us": med(sem_pair),
               "ctypes_call_us": med(getpid), "empty_call_us": med(lambda: None)}
        libc.sem_destroy(sem)
        del view  # the ctypes export, so the mapping can close
        mm.close()
    finally:
        os.close(fd)
        os.unlink(path)
    channel = f"bench-{uuid.uuid4().hex[:12]}"
    with can.Bus(interface="hil_shm", channel=channel) as tx:
        msg = can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(8))
        out["lock_free_send_us"] = med(lambda: tx.send(msg))
    return out


#: the sender sleeps until this long before its release, then spins (hil/rt's spin window)
SPIN_WINDOW_NS = 100_000


def _sleep_until_ns(t_ns: int) -> None:
    """Sleep to ``t_ns - SPIN_WINDOW_NS``, then spin to ``t_ns`` without syscalls, as the
    real-time target's loop does (hil/rt/scheduler.py)."""
    clock = time.perf_counter_ns
    left = t_ns - clock()
    if left > SPIN_WINDOW_NS:
        time.sleep((left - SPIN_WINDOW_NS) / 1e9)
    while clock() < t_ns:
        pass


def _precise_timers() -> None:
    from hil.can.shm_wait import precise_sleeps

    precise_sleeps()  # 1 ns timer slack for this thread on both buses, so both sleep alike


def measure_costs(interface: str, channel: str, n: int) -> dict[str, float]:
    """Median and p99 of one send() and one recv() call in µs (one process, two bus objects)."""
    tx, rx = _open(interface, channel), _open(interface, channel)
    try:
        msg = can.Message(arbitration_id=0x123, is_extended_id=False, data=bytes(8))
        for _ in range(200):  # warm-up
            tx.send(msg)
        while rx.recv(0.2) is not None:
            pass
        send_us, recv_us = [], []
        for _ in range(n):
            t0 = time.perf_counter_ns()
            tx.send(msg)
            send_us.append((time.perf_counter_ns() - t0) / 1e3)
        time.sleep(0.05)  # let udp's datagrams land in the socket buffer
        for _ in range(n):
            t0 = time.perf_counter_ns()
            got = rx.recv(0.5)
            if got is None:
                break
            recv_us.append((time.perf_counter_ns() - t0) / 1e3)
    finally:
        tx.shutdown()
        rx.shutdown()
    return {"send_med_us": statistics.median(send_us), "send_p99_us": _pct(send_us, 0.99),
            "recv_med_us": statistics.median(recv_us), "recv_p99_us": _pct(recv_us, 0.99),
            "recv_frames": len(recv_us), "cost_frames": n}


def _latency_reader(interface: str, channel: str, n: int, ready: Any, out: Any) -> None:
    _precise_timers()
    bus = _open(interface, channel)
    ring = getattr(bus, "_ring", None)  # hil_shm's compiled ring: its wake-up stamps
    clock = time.perf_counter_ns
    rows: list[tuple[int, int, int, int, int]] = []  # frame, recv returned, claim, woken, built
    try:
        ready.set()
        while len(rows) < n:
            msg = bus.recv(timeout=1.0)
            now = clock()
            if msg is None:
                break
            rows.append((struct.unpack("<Q", msg.data)[0], now, round(msg.timestamp * 1e9),
                         getattr(ring, "last_woken_ns", 0), getattr(ring, "last_built_ns", 0)))
    finally:
        bus.shutdown()
    out.put(rows)


def _probe(i: int) -> can.Message:
    return can.Message(arbitration_id=0x10, is_extended_id=False, data=struct.pack("<Q", i))


def measure_latency(interface: str, channel: str, n: int, period_us: int) -> dict[str, float]:
    """One-way latency sender process -> reader process waiting in recv(timeout), in µs, and (for
    hil_shm) its stages at the bus's own stamps."""
    ctx = multiprocessing.get_context("spawn")
    ready, out = ctx.Event(), ctx.Queue()
    proc = ctx.Process(target=_latency_reader, args=(interface, channel, n, ready, out))
    tx = _open(interface, channel)
    ring = getattr(tx, "_ring", None)
    clock = time.perf_counter_ns
    try:
        proc.start()
        if not ready.wait(60):
            raise RuntimeError("latency reader did not start within 60 s")
        _precise_timers()
        time.sleep(0.1)
        t_next = clock()
        build_ns, t_send, t_ret, t_wake = [], [], [], []
        for i in range(n):
            t_next += period_us * 1000
            _sleep_until_ns(t_next)
            t_b = clock()
            msg = _probe(i)
            t0 = clock()
            tx.send(msg)
            t1 = clock()
            build_ns.append(t0 - t_b)
            t_send.append(t0)
            t_ret.append(t1)  # each send finds the reader asleep: the wake-up's cost to the writer
            t_wake.append(getattr(ring, "last_wake_ns", 0))
        rows = out.get(timeout=60)
        proc.join(30)
    finally:
        tx.shutdown()
        if proc.is_alive():
            proc.kill()
    lat = [(now - t_send[i]) / 1e3 for i, now, *_ in rows]
    res = {"lat_med_us": statistics.median(lat), "lat_p99_us": _pct(lat, 0.99),
           "lat_max_us": max(lat), "lat_frames": len(lat), "lat_sent": n,
           "build_med_us": statistics.median(build_ns) / 1e3,
           "wake_send_med_us": statistics.median(b - a for a, b in zip(t_send, t_ret, strict=True)) / 1e3}
    if not interface.startswith("hil_shm"):  # udp_multicast stamps at receipt: no claim time
        return res
    stages: dict[str, list[int]] = {"to_claim": [], "claim_to_wake": [], "wake_to_woken": [],
                                    "woken_to_built": [], "built_to_return": [], "claim_to_return": []}
    for i, now, claim, woken, built in rows:
        stages["to_claim"].append(claim - t_send[i])
        stages["claim_to_return"].append(now - claim)
        if woken and built and t_wake[i] and woken > t_wake[i] and built >= woken:  # woken by it
            stages["claim_to_wake"].append(t_wake[i] - claim)
            stages["wake_to_woken"].append(woken - t_wake[i])
            stages["woken_to_built"].append(built - woken)
            stages["built_to_return"].append(now - built)
    for key, vals in stages.items():
        if vals:
            res[f"{key}_med_us"] = statistics.median(vals) / 1e3
            res[f"{key}_p99_us"] = _pct(vals, 0.99) / 1e3
    res["staged_frames"] = len(stages["wake_to_woken"])
    return res


def _pipe_reader(fd_r: int, n: int, ready: Any, out: Any) -> None:
    _precise_timers()
    rows: list[tuple[int, int]] = []  # frame, read returned
    clock = time.perf_counter_ns
    ready.set()
    while len(rows) < n:
        data = os.read(fd_r, 8)
        now = clock()
        if len(data) < 8:
            break
        rows.append((struct.unpack("<Q", data)[0], now))
    out.put(rows)


def measure_wake_floor(n: int, period_us: int) -> dict[str, float]:
    """One-way latency of the plainest kernel wake-up between two Python processes: a reader
    blocked in ``os.read`` on a pipe, the writer writing its clock every ``period_us``. What hil_shm
    cannot beat with a sleeping reader on this host at this hour."""
    ctx = multiprocessing.get_context("fork")  # the pipe's descriptors go to the child
    fd_r, fd_w = os.pipe()
    ready, out = ctx.Event(), ctx.Queue()
    proc = ctx.Process(target=_pipe_reader, args=(fd_r, n, ready, out))
    try:
        proc.start()
        if not ready.wait(60):
            raise RuntimeError("pipe reader did not start within 60 s")
        _precise_timers()
        time.sleep(0.1)
        clock = time.perf_counter_ns
        t_next = clock()
        t_send = []
        for i in range(n):
            t_next += period_us * 1000
            _sleep_until_ns(t_next)
            probe = struct.pack("<Q", i)
            t0 = clock()
            os.write(fd_w, probe)
            t_send.append(t0)
        lat_us = [(now - t_send[i]) / 1e3 for i, now in out.get(timeout=60)]
        proc.join(30)
    finally:
        os.close(fd_w)
        os.close(fd_r)
        if proc.is_alive():
            proc.kill()
    return {"pipe_lat_med_us": statistics.median(lat_us), "pipe_lat_p99_us": _pct(lat_us, 0.99),
            "pipe_lat_max_us": max(lat_us)}


def _sustain_reader(interface: str, channel: str, ready: Any, out: Any) -> None:
    _precise_timers()
    bus = _open(interface, channel)
    n_rx, last = 0, -1
    gaps = 0
    try:
        ready.set()
        while True:
            msg = bus.recv(timeout=1.0)
            if msg is None:
                break
            if msg.arbitration_id == 0x7FF:  # end marker
                break
            i = struct.unpack("<I", msg.data[:4])[0]
            gaps += i != last + 1
            last = i
            n_rx += 1
        lost_overrun = getattr(getattr(bus, "stats", None), "frames_lost_overrun", None)
    finally:
        bus.shutdown()
    out.put({"received": n_rx, "gaps": gaps, "overrun": lost_overrun})


def measure_sustained(interface: str, channel: str, rate_hz: int, seconds: float) -> dict[str, Any]:
    """Send ``rate_hz`` frames/s for ``seconds`` in bursts of BURST; count what the reader got."""
    ctx = multiprocessing.get_context("spawn")
    ready, out = ctx.Event(), ctx.Queue()
    proc = ctx.Process(target=_sustain_reader, args=(interface, channel, ready, out))
    tx = _open(interface, channel)
    sent = 0
    try:
        proc.start()
        if not ready.wait(60):
            raise RuntimeError("sustained-rate reader did not start within 60 s")
        _precise_timers()
        time.sleep(0.1)
        tick_ns = int(BURST * 1e9 / rate_hz)
        n_ticks = int(seconds * rate_hz / BURST)
        t0 = t_next = time.perf_counter_ns()
        for _ in range(n_ticks):
            t_next += tick_ns
            _sleep_until_ns(t_next)
            for _ in range(BURST):
                tx.send(can.Message(arbitration_id=0x20, is_extended_id=False,
                                    data=struct.pack("<I", sent) + bytes(4)))
                sent += 1
        wall_s = (time.perf_counter_ns() - t0) / 1e9
        time.sleep(0.2)
        tx.send(can.Message(arbitration_id=0x7FF, is_extended_id=False))
        res: dict[str, Any] = out.get(timeout=60)
        proc.join(30)
    finally:
        tx.shutdown()
        if proc.is_alive():
            proc.kill()
    return {"sent": sent, "rate_hz_achieved": sent / wall_s, "lost": sent - res["received"],
            "gaps": res["gaps"], "overrun": res["overrun"]}


def worker(interface: str, channel: str, args: argparse.Namespace) -> dict[str, Any]:
    """Every measurement on one bus; the dict printed as JSON by ``--worker``."""
    res: dict[str, Any] = {"interface": interface}
    if interface == "pipe-floor":
        floor = measure_wake_floor(args.latency_frames, args.period_us)
        res.update({k.removeprefix("pipe_"): v for k, v in floor.items()})
        return res
    if interface == "hil_shm" and args.locks:
        res.update(measure_locks(args.cost_frames))
    res.update(measure_costs(interface, channel, args.cost_frames))
    res.update(measure_latency(interface, channel, args.latency_frames, args.period_us))
    res.update({f"sustain_{k}": v for k, v in
                measure_sustained(interface, channel, args.rate, args.sustain_s).items()})
    return res


def _worker_cmd(interface: str, args: argparse.Namespace) -> list[str]:
    return [sys.executable, str(Path(__file__).resolve()), "--worker", interface,
            "--cost-frames", str(args.cost_frames), "--latency-frames", str(args.latency_frames),
            "--period-us", str(args.period_us), "--rate", str(args.rate),
            "--sustain-s", str(args.sustain_s)] + (["--locks"] if args.locks else []) + (
                [] if args.cpu is None else ["--cpu", str(args.cpu)])


def run_round(interface: str, args: argparse.Namespace,
              hil_root: Path | None = None) -> dict[str, Any] | None:
    """One worker run; udp_multicast inside a private network namespace, never outside one;
    ``hil_root``: import hil from that checkout (``--baseline``)."""
    if interface == "udp_multicast":
        from hil.testing.netns import run_in_netns

        proc = run_in_netns(" ".join(_worker_cmd(interface, args)), cwd=ROOT, timeout_s=600)
    else:
        env = None if hil_root is None else {**os.environ, ROOT_ENV: str(hil_root)}
        proc = subprocess.run(_worker_cmd(interface, args), cwd=ROOT, capture_output=True, text=True,
                              timeout=600, check=False, env=env)
    if proc.returncode != 0:
        print(f"{interface} worker failed (rc {proc.returncode}): {proc.stderr[-800:]}")
        return None
    result: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    if hil_root is not None:
        result["interface"] += f" ({hil_root.name})"
    return result


def summarise(rounds: list[dict[str, Any]]) -> dict[str, Any]:
    """Median over rounds of each figure; max of the max; sums of frames lost."""
    out: dict[str, Any] = {"rounds": len(rounds)}
    for key in rounds[0]:
        vals = [r[key] for r in rounds if key in r]
        if key == "interface":
            out[key] = vals[0]
        elif key.endswith("max_us"):
            out[key] = max(vals)
        elif key.startswith("sustain_") and key != "sustain_rate_hz_achieved":
            out[key] = None if None in vals else sum(vals)
        else:
            out[key] = statistics.median(vals)
    return out


def print_table(rows: list[dict[str, Any]], args: argparse.Namespace) -> None:
    """The comparison table (µs; frames)."""
    head = (f"{'bus':<21}{'send med':>9}{'p99':>7}{'recv med':>10}{'p99':>7}"
            f"{'1-way med':>11}{'p99':>8}{'max':>8}{'to claim':>9}{'wake send':>10}{'sent':>9}{'lost':>6}"
            f"{'overrun':>8}")
    print(f"\nper-frame cost (µs, {args.cost_frames} frames), one-way latency (µs, "
          f"{args.latency_frames} frames every {args.period_us} µs, from send() called to recv() "
          f"returned; to claim: median from send() called to the frame's stamp, its claim in the "
          f"ring; wake send: the median send of those, each finding the reader asleep), "
          f"{args.rate} frames/s for "
          f"{args.sustain_s} s (frames); medians of {rows[0]['rounds']} interleaved rounds")
    print(head)
    print("-" * len(head))
    def cell(r: dict[str, Any], key: str, width: int, fmt: str) -> str:
        v = r.get(key)
        return f"{'-' if v is None else format(v, fmt):>{width}}"

    for r in rows:
        print(f"{r['interface']:<21}{cell(r, 'send_med_us', 9, '.1f')}{cell(r, 'send_p99_us', 7, '.1f')}"
              f"{cell(r, 'recv_med_us', 10, '.1f')}{cell(r, 'recv_p99_us', 7, '.1f')}"
              f"{cell(r, 'lat_med_us', 11, '.1f')}{cell(r, 'lat_p99_us', 8, '.1f')}"
              f"{cell(r, 'lat_max_us', 8, '.0f')}{cell(r, 'to_claim_med_us', 9, '.1f')}"
              f"{cell(r, 'wake_send_med_us', 10, '.1f')}"
              f"{cell(r, 'sustain_sent', 9, 'd')}"
              f"{cell(r, 'sustain_lost', 6, 'd')}{cell(r, 'sustain_overrun', 8, 'd')}")
    staged = [r for r in rows if "to_claim_med_us" in r or "build_med_us" in r]
    if not staged:
        return
    stages = (("build_med_us", "build"), ("to_claim_med_us", "to claim"),
              ("claim_to_wake_med_us", "claim>wake"), ("wake_to_woken_med_us", "wake>woken"),
              ("woken_to_built_med_us", "woken>built"), ("built_to_return_med_us", "built>ret"),
              ("claim_to_return_med_us", "claim>ret"), ("lat_med_us", "1-way"))
    print("\none-way latency by stage (µs, medians over rounds of each stage's median): build = "
          "can.Message(...) before the clock read (not in the one-way time); to claim = send() "
          "called to the frame's stamp; claim>wake = to the writer's wake-up syscall; wake>woken = "
          "to the reader's sleep syscall returning (kernel, hypervisor); woken>built = the GIL back "
          "and the frame built in C; built>ret = out of C and recv() to the caller; claim>ret = "
          "the last four together (every frame)")
    print(f"{'bus':<21}" + "".join(f"{name:>12}" for _, name in stages))
    for r in staged:
        print(f"{r['interface']:<21}" + "".join(cell(r, key, 12, ".1f") for key, _ in stages))


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark (or, with ``--worker``, one bus's measurements as JSON)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worker", choices=BUSES, help=argparse.SUPPRESS)
    p.add_argument("--rounds", type=int, default=2, help="A/B rounds (default 2)")
    p.add_argument("--cost-frames", type=int, default=2000)
    p.add_argument("--latency-frames", type=int, default=2000)
    p.add_argument("--period-us", type=int, default=1000, help="latency probe period")
    p.add_argument("--rate", type=int, default=10_000, help="sustained frames/s")
    p.add_argument("--sustain-s", type=float, default=3.0)
    p.add_argument("--only", type=_bus_list, help=f"comma-separated buses of {', '.join(BUSES)}")
    p.add_argument("--cpu", type=int, help="pin every worker (and its children) to this CPU")
    p.add_argument("--json", type=Path, help="write the summary and every round here")
    p.add_argument("--baseline", type=Path, metavar="DIR", action="append", default=[],
                   help="also run every hil_shm bus with hil imported from this checkout (its "
                        "compiled module built in place), interleaved in the same rounds; "
                        "repeatable")
    p.add_argument("--locks", action="store_true",
                   help="also time one lock/unlock pair of flock and a POSIX semaphore (ctypes), "
                        "and the wake floor (one-way latency through a pipe)")
    args = p.parse_args(argv)
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})  # inherited by the worker and its reader processes
    if args.worker:
        if args.worker == "hil_shm-flock":
            from hil.can.shm_segment import HELPER_ENV

            os.environ[HELPER_ENV] = "0"
        if args.worker.startswith("hil_shm"):
            channel = f"bench-{uuid.uuid4().hex[:12]}"
        else:
            from hil.testing.netns import GROUP

            channel = GROUP
        print(json.dumps(worker(args.worker, channel, args)))
        return 0
    from hil.testing.netns import netns_unavailable_reason

    buses = list(BUSES) if args.only is None else args.only  # the floor too: every figure beside it
    if args.locks and "pipe-floor" not in buses:
        buses.append("pipe-floor")
    if "udp_multicast" in buses and (why := netns_unavailable_reason()) is not None:
        print(f"udp_multicast skipped: {why}")
        buses.remove("udp_multicast")
    load_start = os.getloadavg()[0]
    runs: list[tuple[str, Path | None]] = []
    for bus in buses:
        runs.append((bus, None))
        if bus.startswith("hil_shm"):
            runs += [(bus, base.resolve()) for base in args.baseline]
    per_bus: dict[tuple[str, Path | None], list[dict[str, Any]]] = {run: [] for run in runs}
    for k in range(args.rounds):
        for bus, root in runs:
            print(f"round {k + 1}/{args.rounds}: {bus}{'' if root is None else f' ({root})'} ...",
                  flush=True)
            res = run_round(bus, args, root)
            if res is not None:
                per_bus[(bus, root)].append(res)
    rows = [summarise(r) for r in per_bus.values() if r]
    if not rows:
        return 1
    print_table(rows, args)
    locks = [r for r in rows if "flock_pair_us" in r]
    if locks:
        r = locks[0]
        print(f"\none lock/unlock pair (µs, median): flock {r['flock_pair_us']:.2f}, POSIX semaphore "
              f"via ctypes {r['posix_sem_ctypes_pair_us']:.2f}; one ctypes call {r['ctypes_call_us']:.2f}, "
              f"an empty Python call {r['empty_call_us']:.2f}; a whole lock-free hil_shm send "
              f"{r['lock_free_send_us']:.2f}")
    print(f"\nhost: {os.cpu_count()} CPUs, load average {load_start:.1f} at the start, "
          f"{os.getloadavg()[0]:.1f} at the end (shared by other engineers), "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}"
          + ("" if args.cpu is None else f", every process pinned to CPU {args.cpu}"))
    if args.json:
        args.json.write_text(json.dumps({"summary": rows, "rounds": {
            f"{bus}{'' if root is None else f' ({root})'}": r for (bus, root), r in per_bus.items()}},
            indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
