"""MAVLink links: a transport (UDP socket or serial port) plus a MAVLink 2 codec and counters.

Reading is non-blocking and bounded: `poll(max_frames)` returns at most that many decoded
messages, so a flood on one link cannot stall the control step. UDP datagrams are parsed one at a
time with the parser reset in between: a truncated or corrupt frame can only spoil its own
datagram. A serial port is a byte stream and keeps the parser state across reads.
"""
from __future__ import annotations

import enum
import errno
import socket
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink



class LinkMode(enum.Enum):
    """PX4 MAVLink instance modes: which default streams a link gets."""

    NORMAL = "normal"  # GCS
    ONBOARD = "onboard"  # offboard API / companion
    PLANT = "plant"  # the simulator: HIL only


@dataclass
class LinkCounters:
    frames_in: int = 0
    frames_out: int = 0
    bytes_in: int = 0
    bad_frames: int = 0  # CRC errors, bad prefixes, truncated frames, unknown ids
    unauthenticated: int = 0  # good frames the parser's signing check refused (autopilot.mavlink.signing)
    send_errors: int = 0


class Transport:
    """Byte transport. `read()` returns one chunk (a UDP datagram) or None when nothing is pending."""

    stream = False

    def adopt_sender(self) -> None:
        """A valid frame arrived from the last sender (UDP: may become the partner)."""

    def fileno(self) -> int:  # pragma: no cover - interface
        raise NotImplementedError

    def read(self) -> bytes | None:  # pragma: no cover - interface
        raise NotImplementedError

    def write(self, data: bytes) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def close(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def describe(self) -> str:  # pragma: no cover - interface
        raise NotImplementedError


class UdpTransport(Transport):
    """A UDP socket bound to `local` that sends to `remote`.

    Like PX4's UDP links, the link adopts the first sender of a valid MAVLink frame as its partner
    (`follow_sender`), so a ground station on any port is answered; later senders do not take
    the link over.
    """

    def __init__(self, local: tuple[str, int], remote: tuple[str, int] | None, follow_sender: bool = True,
                 only_from_remote: bool = False) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(local)
        self.sock.setblocking(False)
        self.remote = remote
        self.follow_sender = follow_sender
        self.only_from_remote = only_from_remote  # the plant link: datagrams from others are dropped
        self.last_sender: tuple[str, int] | None = None
        self.foreign_datagrams = 0

    @property
    def local_port(self) -> int:
        return self.sock.getsockname()[1]

    def fileno(self) -> int:
        return self.sock.fileno()

    def read(self) -> bytes | None:
        try:
            data, addr = self.sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            return None
        except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
            return b""
        if self.only_from_remote and addr != self.remote:
            self.foreign_datagrams += 1
            return b""
        self.last_sender = addr
        return data

    def adopt_sender(self) -> None:
        """Called by the link after a valid frame: the first such sender becomes the partner."""
        if self.follow_sender and self.last_sender is not None:
            self.remote = self.last_sender
            self.follow_sender = False

    def write(self, data: bytes) -> None:
        if self.remote is None:
            return
        try:
            self.sock.sendto(data, self.remote)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            pass
        except OSError as exc:
            if exc.errno not in (errno.ENOBUFS, errno.EAGAIN, errno.ECONNREFUSED, errno.EHOSTUNREACH, errno.ENETUNREACH):
                raise

    def close(self) -> None:
        self.sock.close()

    def describe(self) -> str:
        remote = f"{self.remote[0]}:{self.remote[1]}" if self.remote else "(waiting)"
        return f"udp {self.sock.getsockname()[0]}:{self.local_port} -> {remote}"


class SerialTransport(Transport):
    """A serial port through pyserial (`serial:/dev/ttyUSB0:57600`), non-blocking."""

    stream = True

    def __init__(self, device: str, baud: int) -> None:
        import serial  # pyserial; imported here so UDP-only runs do not need a port

        self.port = serial.Serial(device, baudrate=baud, timeout=0, write_timeout=0)
        self.device = device
        self.baud = baud

    def fileno(self) -> int:
        return self.port.fileno()

    def read(self) -> bytes | None:
        n = self.port.in_waiting
        if not n:
            return None
        return self.port.read(min(n, 4096))

    def write(self, data: bytes) -> None:
        import serial

        try:
            self.port.write(data)
        except serial.SerialTimeoutException:
            pass  # output buffer full: drop, never block the loop

    def close(self) -> None:
        self.port.close()

    def describe(self) -> str:
        return f"serial {self.device}:{self.baud}"


def parse_serial_url(url: str) -> tuple[str, int]:
    """`serial:/dev/ttyUSB0:57600` -> ("/dev/ttyUSB0", 57600)."""
    if not url.startswith("serial:"):
        raise ValueError(f"serial link must look like serial:/dev/ttyX:57600, got {url!r}")
    rest = url[len("serial:"):]
    device, sep, baud = rest.rpartition(":")
    if not sep or not device or not baud.isdigit():
        raise ValueError(f"serial link must look like serial:/dev/ttyX:57600, got {url!r}")
    return device, int(baud)


def parse_hostport(text: str, default_host: str = "127.0.0.1") -> tuple[str, int]:
    """`"14550"` or `"127.0.0.1:14550"` -> (host, port)."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = default_host, text
    port_i = int(port)
    if not 0 <= port_i <= 65535:
        raise ValueError(f"bad port in {text!r}")
    return host or default_host, port_i


@dataclass(eq=False)
class Link:
    """One MAVLink endpoint: transport, codec (MAVLink 2, our sysid/compid) and counters."""

    name: str
    mode: LinkMode
    transport: Transport
    sysid: int
    compid: int
    counters: LinkCounters = field(default_factory=LinkCounters)

    def __post_init__(self) -> None:
        self.encoder = mavlink.MAVLink(None, self.sysid, self.compid)
        self.set_parser(mavlink.MAVLink(None, 0, 0))

    def set_parser(self, parser: mavlink.MAVLink) -> None:
        """Decode with `parser` (a pymavlink `MAVLink`, e.g. one that checks signatures). The
        encoder shares its signing state: what the link sends and what it accepts use one key and
        one timestamp, as MAVLink 2 signing wants per link."""
        parser.robust_parsing = True
        self.parser = parser
        self.encoder.signing = parser.signing

    def fileno(self) -> int:
        return self.transport.fileno()

    def send(self, msg: mavlink.MAVLink_message) -> None:
        try:
            data = msg.pack(self.encoder)
        except Exception:  # a message we built badly must not stop the loop
            self.counters.send_errors += 1
            return
        self.encoder.seq = (self.encoder.seq + 1) % 256
        try:
            self.transport.write(data)
            self.counters.frames_out += 1
        except OSError:
            self.counters.send_errors += 1

    def poll(self, max_chunks: int = 32) -> list[mavlink.MAVLink_message]:
        """Read up to `max_chunks` datagrams/chunks; return the good messages, count the bad."""
        out: list[mavlink.MAVLink_message] = []
        for _ in range(max_chunks):
            try:
                data = self.transport.read()
            except OSError:
                self.counters.bad_frames += 1
                break
            if data is None:
                break
            if not data:
                continue
            self.counters.bytes_in += len(data)
            if not self.transport.stream:
                self._reset_parser()
            refused_before = self.parser.signing.reject_count
            try:
                msgs = self.parser.parse_buffer(data) or []
            except Exception:  # pymavlink raises on some malformed payloads even when robust
                self.counters.bad_frames += 1
                self._reset_parser()
                continue
            refused = self.parser.signing.reject_count - refused_before  # each one came out as BAD_DATA
            self.counters.unauthenticated += refused
            for m in msgs:
                if m.get_type() == "BAD_DATA":
                    if refused > 0:
                        refused -= 1
                    else:
                        self.counters.bad_frames += 1
                else:
                    self.counters.frames_in += 1
                    out.append(m)
                    # with a signing key, only a validly signed frame may pick the UDP partner
                    if not m.get_type().startswith("UNKNOWN_") and (self.parser.signing.secret_key is None
                                                                    or m.get_signed()):
                        self.transport.adopt_sender()
            if not self.transport.stream and self.parser.buf_len() > 0:
                self.counters.bad_frames += 1  # truncated frame at the end of the datagram
        return out

    def _reset_parser(self) -> None:
        p = self.parser
        p.buf = bytearray()
        p.buf_index = 0
        p.expected_length = mavlink.HEADER_LEN_V1 + 2
        p.have_prefix_error = False

    def close(self) -> None:
        self.transport.close()
