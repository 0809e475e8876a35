"""What MAVLink 2 signing costs the vehicle per frame: sending (pack + sign) and receiving
(parse + check) on a `Link` with and without a key, and one write of the signing store.

    .venv/bin/python benchmarks/signing.py [--frames 20000]

Frames: ATTITUDE out (the most frequent stream), COMMAND_LONG in. Prints the median over
`--repeat` batches of µs per frame, and the store write in ms. Figures, not assertions.
"""
from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from autopilot.mavlink.faults import FaultCounter
from autopilot.mavlink.link import Link, LinkMode, Transport
from autopilot.mavlink.signing import SigningControl
from autopilot.mavlink.signing_store import SigningState, SigningStore
from px4.signing import timestamp_from_unix

KEY = bytes(range(1, 33))


class Sink(Transport):
    """Keeps the last frame written; reads from a list."""

    def __init__(self) -> None:
        self.last = b""
        self.inbox: list[bytes] = []

    def write(self, data: bytes) -> None:
        self.last = data

    def read(self) -> bytes | None:
        return self.inbox.pop() if self.inbox else None

    def close(self) -> None:
        pass


def _link(folder: Path, key: bytes | None) -> Link:
    control = SigningControl(SigningStore(folder / ("on.signing" if key else "off.signing")))
    if key is not None:
        control.install_key(key)
    link = Link("gcs", LinkMode.NORMAL, Sink(), 1, 1)
    control.attach([link], FaultCounter())
    return link


def _send_us(link: Link, n: int) -> float:
    msg = mavlink.MAVLink_attitude_message(123, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03)
    t0 = time.perf_counter()
    for _ in range(n):
        link.send(msg)
    return (time.perf_counter() - t0) / n * 1e6


def _receive_us(link: Link, n: int, key: bytes | None) -> float:
    enc = mavlink.MAVLink(None, 255, 190)
    if key is not None:
        enc.signing.secret_key, enc.signing.sign_outgoing = key, True
        enc.signing.timestamp = timestamp_from_unix(time.time()) + 1000
    msg = mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    frames = [msg.pack(enc) for _ in range(n)]
    link.transport.inbox = frames[::-1]
    t0 = time.perf_counter()
    got = 0
    for _ in range(n):
        got += len(link.poll(1))
    assert got == n, got
    return (time.perf_counter() - t0) / n * 1e6


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=20000)
    p.add_argument("--repeat", type=int, default=5)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        figures: dict[tuple[str, str], list[float]] = {}
        for _ in range(args.repeat):  # unsigned and signed interleaved: a loaded machine drifts
            for label, key in (("unsigned", None), ("signed", KEY)):
                figures.setdefault((label, "send"), []).append(_send_us(_link(folder, key), args.frames))
                figures.setdefault((label, "recv"), []).append(_receive_us(_link(folder, key), args.frames, key))
        med = {k: statistics.median(v) for k, v in figures.items()}
        for label in ("unsigned", "signed"):
            print(f"{label:9s} send ATTITUDE {med[label, 'send']:6.2f} µs/frame   "
                  f"receive COMMAND_LONG {med[label, 'recv']:6.2f} µs/frame")
        ratios = {d: statistics.median(s / u for s, u in zip(figures["signed", d], figures["unsigned", d]))
                  for d in ("send", "recv")}
        print(f"signed/unsigned, median of paired batches: send {ratios['send']:.2f}, receive {ratios['recv']:.2f}")
        store = SigningStore(folder / "bench.signing")
        writes = []
        for i in range(20):
            t0 = time.perf_counter()
            store.save(SigningState(KEY, i))
            writes.append((time.perf_counter() - t0) * 1e3)
        print(f"store write (2 fsyncs) median {statistics.median(writes):.2f} ms, max {max(writes):.2f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
