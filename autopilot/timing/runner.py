"""How the process runs the vehicle: lockstep (the plant paces every control step) or the real-time
rate loop (`lpv-autopilot --realtime`: a `RateLoop` at LPV_RATE_HZ around `Vehicle.control_step`,
with input, telemetry and GC in the slack between steps).

Lockstep: one `select.select` on every link (µs timeout, no epoll millisecond rounding; after a
control step it polls first while the plant's samples come within the budget, `answer_wait`); the
control step runs inside `Vehicle.poll_plant`, once per HIL_SENSOR, and its answer leaves before
anything else is done; GCS links are read only when they are readable; the service tick after
each control step, GCS input or timed-out wait (it also encodes the flight log: in lockstep the vehicle's logger has no thread of
its own, docs/timing.md, "Lockstep speed").

Real time, per slot: step (control, HIL_ACTUATOR_CONTROLS) -> once, if the slack allows: GCS input, streams
and parameters (`Vehicle.service`), a young-generation GC, the stats refresh -> until the guard
(deadline - spin): plant input as it arrives (select) -> spin -> next step. Each piece of slack
work runs only when the time left before the guard exceeds the largest cost it has shown
(decaying), so background work does not push the release late; GCS input and telemetry are
never starved for more than MAX_SERVICE_GAP_NS (then they run even if they may delay a release).

Inside stats are streamed (NAMED_VALUE_FLOAT LPV_PER50, LPV_JIT99, LPV_JITMAX, LPV_CMP99; see
docs/timing.md) and printed on exit as one stdout line `TIMING {json}`.
"""
from __future__ import annotations

import argparse
import gc
import json
import select
import sys
import time

from autopilot.timing.answer_wait import DEFAULT_BUDGET_NS, AnswerWait
from autopilot.timing.meter import LoopMeter
from autopilot.timing.monotonic import SystemClock
from autopilot.timing.rate_loop import RateLoop
from autopilot.timing.realtime import GcOffHotPath, RealtimeGrant, request_realtime
from autopilot.timing.stats import TimingSummary

STATS_REFRESH_NS = 1_000_000_000
COST_DECAY = 0.999  # per run: a cost estimate forgets a one-off spike within a few seconds
SKIP_DECAY = 0.9  # per slot in which a task did not fit: it is tried again soon
MAX_SERVICE_GAP_NS = 20_000_000  # GCS input and streams run at least every 20 ms, fitting or not
SEND_MARGIN_NS = 50_000  # the send offset: the decaying maximum of the compute time plus this


def add_arguments(parser: argparse.ArgumentParser) -> None:
    lockstep = parser.add_argument_group("lockstep loop (see docs/timing.md)")
    lockstep.add_argument("--answer-poll-us", type=float, default=DEFAULT_BUDGET_NS / 1000,
                          help="after a control step, poll this long for the plant's next sample before "
                               "sleeping, while samples come within it [us] (0: never poll; default: %(default)s)")
    g = parser.add_argument_group("real-time loop (with --realtime; see docs/timing.md)")
    g.add_argument("--rt-priority", type=int, default=0, help="SCHED_FIFO priority 1..99 if granted (0: normal)")
    g.add_argument("--cpu", type=int, default=-1, help="pin the process to this CPU if granted (-1: no)")
    g.add_argument("--spin-us", type=float, default=None,
                   help="busy-wait before each deadline [us] (default: min(500, period/8))")
    g.add_argument("--timing-window", type=int, default=8192, help="steps in the stats window")
    g.add_argument("--send-offset-us", type=float, default=None,
                   help="send HIL_ACTUATOR_CONTROLS this long after each release [us] (default: the decaying "
                        "maximum compute time + 50 us, at most half a period)")


def default_spin_ns(period_ns: int) -> int:
    """The spin absorbs the OS wake-up latency after the blocking wait. On this machine (a 2-vCPU
    microVM, PREEMPT_NONE kernel, shared) wake-ups are mostly < 300 µs late even at SCHED_FIFO;
    the spin costs CPU (spin / period of a core), so it is capped at 1/8 of the period."""
    return min(500_000, period_ns // 8)


class _Cost:
    """Decaying maximum of a slack task's wall cost [ns]."""

    __slots__ = ("ns",)

    def __init__(self, initial_ns: int) -> None:
        self.ns = float(initial_ns)

    def fits(self, now_ns: int, guard_ns: int) -> bool:
        return guard_ns - now_ns > self.ns

    def update(self, spent_ns: int) -> None:
        self.ns = max(self.ns * COST_DECAY, float(spent_ns))


LOCKSTEP_WAIT_S = 0.002  # lockstep: the longest wait for input (then the service tick runs anyway)


MAX_POLLS = 100_000  # a bound on the polls of one wait for the plant's answer (the budget ends it first)


def _await_sample(fds: list, answer: AnswerWait) -> list:
    """The wait after a control step: poll (`select` with a zero timeout) for up to
    `answer.poll_ns()`, then block up to LOCKSTEP_WAIT_S; the wait's length goes to `answer`.
    Returns the readable fds."""
    clock_ns, wait = time.perf_counter_ns, select.select
    t0 = clock_ns()
    poll_end = t0 + answer.poll_ns()
    readable, _, _ = wait(fds, [], [], 0.0)
    for _ in range(MAX_POLLS):
        if readable or clock_ns() >= poll_end:
            break
        readable, _, _ = wait(fds, [], [], 0.0)
    if not readable:
        readable, _, _ = wait(fds, [], [], LOCKSTEP_WAIT_S)
    answer.record(clock_ns() - t0)
    return readable


def run_lockstep(vehicle, meter: LoopMeter, max_wall_s: float, stop: list[bool],
                 answer: AnswerWait | None = None) -> TimingSummary:
    """Serve the vehicle until `stop[0]` or `max_wall_s`; print the `TIMING` line on exit (the
    meter's lockstep window: period in vehicle time, compute in wall time). After a control step
    the wait for the plant's next sample polls first, as `answer` says (default: `AnswerWait()`)."""
    plant_fd = vehicle.plant.fileno() if vehicle.plant is not None else None
    fds = [link.fileno() for link in vehicle.gcs.links] + ([plant_fd] if plant_fd is not None else [])
    no_fds: list = []
    wait = select.select
    poll_plant, poll_gcs, service = vehicle.poll_plant, vehicle.poll_gcs, vehicle.service
    answer = answer if answer is not None else AnswerWait()
    end = time.monotonic() + max_wall_s
    stepped = 0
    # start-up objects (numba, scipy, the design) leave the collector's view: its automatic
    # collections then scan only what the flight made, not the whole heap
    gc.collect()
    gc.freeze()
    try:
        while not stop[0] and time.monotonic() < end:
            if stepped:  # the plant's next sample is on its way
                readable = _await_sample(fds, answer)
            else:
                readable, _, _ = wait(fds, no_fds, no_fds, LOCKSTEP_WAIT_S)
            stepped = poll_plant()
            other = len(readable) != 1 or readable[0] != plant_fd  # GCS input, or the wait timed out
            if other:
                poll_gcs()
            if stepped or other:  # not for a sample that did not close a step (HIL_GPS before HIL_SENSOR)
                service()
    finally:
        gc.unfreeze()
        summary = meter.window.summary() if meter.window is not None else None
        if summary is not None:
            print("TIMING " + json.dumps({**summary.as_dict(), "mode": "lockstep"}), flush=True)
    return summary


def run_realtime(vehicle, meter: LoopMeter, args: argparse.Namespace, max_wall_s: float,
                 stop: list[bool]) -> TimingSummary:
    # select.select, not selectors: epoll's timeout is rounded up to whole milliseconds, which
    # would put up to 1 ms of lateness on every release; select's timeval has µs resolution.
    # Only the plant link wakes the wait: GCS input is read once per slot in the post-step work,
    # and input that slack declined to read (it would not fit) must not wake the wait either,
    # or a readable socket would turn the wait into a busy loop (at SCHED_FIFO: RT throttling).
    fds = [vehicle.plant.fileno()] if vehicle.plant is not None else []
    no_fds: list = []
    declined = [False]

    def wait(timeout_ns: int) -> None:
        if declined[0] or not fds:
            time.sleep(timeout_ns * 1e-9)
        else:
            select.select(fds, no_fds, no_fds, timeout_ns * 1e-9)

    clock = SystemClock(wait=wait)
    now = clock.now_ns
    period_ns = int(round(1e9 / vehicle.params["LPV_RATE_HZ"]))
    spin_us = getattr(args, "spin_us", None)
    spin_ns = int(spin_us * 1000) if spin_us is not None else default_spin_ns(period_ns)
    loop = RateLoop(period_ns, clock, spin_ns, getattr(args, "timing_window", 8192))
    grant: RealtimeGrant = request_realtime(getattr(args, "cpu", -1), getattr(args, "rt_priority", 0),
                                            lock_memory=getattr(args, "rt_priority", 0) > 0)
    gc_policy = GcOffHotPath()
    service_cost, gc_cost, stats_cost, plant_cost = _Cost(300_000), _Cost(200_000), _Cost(1_000_000), _Cost(50_000)
    pending = [True]  # post-step work of this slot not done yet
    last_service = [now()]
    next_stats = [now() + STATS_REFRESH_NS]
    params = vehicle.params
    poll_plant, poll_gcs, service = vehicle.poll_plant, vehicle.poll_gcs, vehicle.service

    def slack(guard_ns: int) -> None:
        t = now()
        if plant_cost.fits(t, guard_ns):
            declined[0] = False
            poll_plant()
            t1 = now()
            plant_cost.update(t1 - t)
            t = t1
        else:
            declined[0] = True
        if not pending[0]:
            return
        if not service_cost.fits(t, guard_ns) and t - last_service[0] < MAX_SERVICE_GAP_NS:
            service_cost.ns *= SKIP_DECAY  # try again in the next slot's slack
            pending[0] = False
            return
        pending[0] = False
        last_service[0] = t
        poll_gcs()
        service()
        t1 = now()
        service_cost.update(t1 - t)
        t = t1
        meter.publish(loop.plan.overruns, loop.plan.missed_slots)
        rate = params["LPV_RATE_HZ"]
        loop.set_period(int(round(1e9 / rate)))
        if gc_cost.fits(t, guard_ns) and gc_policy.collect_if_due():
            t1 = now()
            gc_cost.update(t1 - t)
            t = t1
        if t >= next_stats[0] and stats_cost.fits(t, guard_ns):
            meter.publish(loop.plan.overruns, loop.plan.missed_slots, loop.summary())
            t1 = now()
            stats_cost.update(t1 - t)
            next_stats[0] = t1 + STATS_REFRESH_NS

    compute_step, send_step, after_step = vehicle.compute_step, vehicle.send_step, vehicle.after_step
    spin_until = clock.spin_until
    fixed_offset_us = getattr(args, "send_offset_us", None)
    compute_cost = _Cost(200_000)
    max_offset_ns = period_ns // 2

    def step() -> int:
        """Compute, then send at a fixed offset after the release: the wire sees the release
        cadence, not the compute time's variation (docs/timing.md). Returns when the compute ended."""
        pending[0] = True
        release = loop.plan.next_deadline_ns  # this slot's release (advanced after the step)
        compute_step()
        t = now()
        compute_cost.update(t - release)
        if fixed_offset_us is not None:
            offset = int(fixed_offset_us * 1000)
        else:
            offset = min(int(compute_cost.ns) + SEND_MARGIN_NS, max_offset_ns)
        if t < release + offset:
            spin_until(release + offset)
        send_step()
        after_step()
        return t

    end_ns = now() + int(max_wall_s * 1e9) if max_wall_s != float("inf") else None
    with gc_policy:
        summary = loop.run(step, slack, lambda: stop[0], end_ns=end_ns)
    report = {**summary.as_dict(), "mode": "realtime", "realtime": grant.as_dict(), "gc_collections": gc_policy.collections}
    print("TIMING " + json.dumps(report), flush=True)
    print(f"lpv-autopilot: loop {summary.rate_hz:.1f} Hz, |jitter| p50/p99/max "
          f"{summary.jitter_p50_us:.0f}/{summary.jitter_p99_us:.0f}/{summary.jitter_max_us:.0f} us (window), "
          f"run p99/max {summary.run_jitter_p99_us:.0f}/{summary.run_jitter_max_us:.0f} us, compute p99 "
          f"{summary.compute_p99_us:.0f} us, overruns {summary.overruns} ({summary.missed_slots} slots), "
          f"{grant.policy}", file=sys.stderr, flush=True)
    return summary
