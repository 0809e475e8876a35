"""A process that logs like the vehicle does (250 Hz on the wall clock) for the process tests:

    python -m tests.ulog.log_child ROOT SECONDS [MAX_FILE_BYTES]

prints `T <time_us>` after every 25th step, `NOTICE <severity> <text>` for the logger's notices
and `DONE <steps>` at the end. MAX_FILE_BYTES limits the file size (RLIMIT_FSIZE): writes past it
fail as on a full disk."""
import resource
import signal
import sys
import time

from autopilot.ulog.logger import Logger
from autopilot.ulog.registry import TopicId


def main() -> int:
    root, seconds = sys.argv[1], float(sys.argv[2])
    if len(sys.argv) > 3:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a too-large write fails with EFBIG instead
        limit = int(sys.argv[3])
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    logger = Logger(root, on_notice=lambda s, t: print("NOTICE", int(s), t, flush=True))
    logger.start(0, utc_us=1_700_000_000_000_000, profile=1, reason="armed")
    t0 = time.monotonic()
    k = 0
    while time.monotonic() - t0 < seconds:
        t_us = k * 4000
        logger.write(TopicId.VEHICLE_ATTITUDE, t_us, (1.0, 0.0, 0.0, float(k)))
        logger.write(TopicId.LPV_LOOP, t_us, (50.0, 4000.0, 0.0, k))
        k += 1
        if k % 25 == 0:
            print("T", t_us, flush=True)
            logger.service()
        time.sleep(max(0.0, t0 + k * 0.004 - time.monotonic()))
    logger.close()
    logger.service()
    print("DONE", k, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
