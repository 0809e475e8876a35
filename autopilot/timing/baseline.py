"""The machine's floor for a fixed-rate loop: the same scheduler as the autopilot's real-time loop
(`RateLoop`, absolute deadlines, blocking wait then spin, GC off the hot path, the same real-time
requests) around a step that does nothing but send one UDP datagram.

    python -m autopilot.timing.baseline --rate 250 --duration 20 --to 127.0.0.1:PORT
                                        [--rt-priority 50] [--cpu -1]

Its wire jitter (measured by the receiver from kernel timestamps, as for the autopilot) and its
overruns are what the OS allows at this rate; `gcs_scripts/rate_loop_timing.py --baseline` runs it
first and reports the autopilot's figures beside it (docs/timing.md). Prints one `TIMING {json}`
line on exit.
"""
from __future__ import annotations

import argparse
import json
import socket
import sys
import time

from autopilot.mavlink.link import parse_hostport
from autopilot.timing.monotonic import SystemClock
from autopilot.timing.rate_loop import RateLoop
from autopilot.timing.realtime import GcOffHotPath, request_realtime
from autopilot.timing.runner import default_spin_ns

DATAGRAM = b"\xfd" + bytes(59)  # the size of a HIL_ACTUATOR_CONTROLS frame; the content is not read


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m autopilot.timing.baseline", description=__doc__.split("\n\n")[0])
    p.add_argument("--rate", type=float, default=250.0, help="loop rate [Hz]")
    p.add_argument("--duration", type=float, default=20.0, help="run time [s]")
    p.add_argument("--to", required=True, help="HOST:PORT the datagrams go to")
    p.add_argument("--rt-priority", type=int, default=0, help="SCHED_FIFO priority if granted (0: normal)")
    p.add_argument("--cpu", type=int, default=-1, help="pin to this CPU if granted (-1: no)")
    args = p.parse_args(argv)
    if not (1.0 <= args.rate <= 10_000.0 and 0.0 < args.duration <= 3600.0):
        print("rate must be 1..10000 Hz and duration 0..3600 s", file=sys.stderr)
        return 2
    dest = parse_hostport(args.to)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    period_ns = int(round(1e9 / args.rate))
    clock = SystemClock()
    loop = RateLoop(period_ns, clock, default_spin_ns(period_ns), int(args.rate * args.duration) + 16)
    grant = request_realtime(args.cpu, args.rt_priority, lock_memory=args.rt_priority > 0)
    send = sock.sendto

    def step() -> None:
        try:
            send(DATAGRAM, dest)
        except OSError:
            pass

    gc_policy = GcOffHotPath()
    with gc_policy:
        end_ns = time.monotonic_ns() + int(args.duration * 1e9)  # the run starts now (after the GC set-up)
        summary = loop.run(step, lambda guard_ns: gc_policy.collect_if_due(), end_ns=end_ns)
    sock.close()
    print("TIMING " + json.dumps({**summary.as_dict(), "mode": "baseline", "realtime": grant.as_dict()}), flush=True)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
