"""The `lpv-sitl` UDP shell: sessions, lockstep and real-time loops around the plant.

Sessions: the plant answers whichever address talks to it. A HEARTBEAT from a new address,
or from the current peer after `peer_timeout_s` of silence, starts a new session: with
`reset_on_reconnect` (default) the plant, the sensors and the clock start again from the
initial condition, then (lockstep) the first sample (t = 0) is sent. Actuator messages from
an address that is not the current peer are ignored and counted. Garbage, unknown message
types and NaN controls are counted, never fatal.

Lockstep: each HIL_ACTUATOR_CONTROLS from the peer advances the physics by one control period
and is answered by one sample (HIL_STATE_QUATERNION, HIL_GPS when due, HIL_SENSOR last), with
`time_usec` = simulated time; `speed` paces simulated time against the wall clock (inf = max).

Real time: the physics follows the wall clock; sensors go out at their rates to the peer, the
last actuator command is held; the achieved real-time factor is reported.

Failure injection: a COMMAND_LONG MAV_CMD_INJECT_FAILURE from the peer (the autopilot relays a
ground station's, docs/safety.md) starts or ends a failure in `sampler.failures` and is answered
by COMMAND_ACK (ACCEPTED, or UNSUPPORTED for a failure the plant does not simulate); a motor
failure scales the rotor command the plant flies.

Every wait is bounded by POLL_S, so SIGINT/SIGTERM (which set `stop`) end the loop within ~0.1 s:
in lockstep a blocking `recvfrom` with a kernel receive timeout (SO_RCVTIMEO; one system call per
datagram, no select), in real time a `select` with a timeout. A datagram that is exactly one valid
HIL_ACTUATOR_CONTROLS frame is decoded by `HilCodec.rotor_command_from_frame` (in lockstep, from the
peer, decoded, held and stepped in one compiled call: `Sampler.advance_frame`); anything else goes
through pymavlink and the dispatch table.
"""
from __future__ import annotations

import gc
import math
import select
import socket
import struct
import sys
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from px4.failure import InvalidFailure, decode_failure
from sitl import fast_lockstep
from sitl.hil_bridge import MSG_COMMAND_LONG, MSG_HEARTBEAT, MSG_HIL_ACTUATOR_CONTROLS, HilCodec
from sitl.plant import Plant, substeps_per_period
from sitl.sampler import Sampler
from sitl.sensors import SensorSuite

ALLOWED_HOSTS = ("127.0.0.1", "localhost")
POLL_S = 0.1
MAX_DATAGRAMS_PER_WAKE = 256
MAX_CATCHUP_S = 0.2  # real time: beyond this lag, simulated time skips instead of bursting


@dataclass(frozen=True)
class ServerOptions:
    mode: str = "lockstep"  # "lockstep" | "realtime"
    host: str = "127.0.0.1"
    port: int = 14560
    control_hz: float = 250.0
    speed: float = math.inf  # lockstep pacing: simulated s per wall s (inf = as fast as possible)
    peer_timeout_s: float = 3.0
    reset_on_reconnect: bool = True
    heartbeat_hz: float = 1.0

    def __post_init__(self) -> None:
        if self.mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be 'lockstep' or 'realtime', got {self.mode!r}")
        if self.host not in ALLOWED_HOSTS:
            raise ValueError(f"lpv-sitl only listens on loopback ({ALLOWED_HOSTS}), got {self.host!r}")
        if not (0 <= self.port <= 65535):
            raise ValueError(f"port out of range: {self.port}")
        if not self.speed > 0:
            raise ValueError(f"speed must be > 0, got {self.speed!r}")


@dataclass
class ServerStats:
    sessions: int = 0
    rx_datagrams: int = 0
    rx_messages: int = 0
    actuator_msgs: int = 0
    bad_data: int = 0
    ignored_types: int = 0
    foreign: int = 0
    clipped_controls: int = 0
    failures_injected: int = 0
    tx_datagrams: int = 0
    steps_total: int = 0
    skipped_s: float = 0.0
    wall_start: float = field(default_factory=time.monotonic)
    sim_start_s: float = 0.0
    max_height_m: float = -math.inf  # the highest the vehicle flew (up, above the NED origin)

    def track(self, plant: Plant) -> None:
        """The flight's extremes, for the summary (the truth, whatever the autopilot believes)."""
        height = -plant.x[2]
        if height > self.max_height_m:
            self.max_height_m = height

    def summary(self, mode: str, plant: Plant) -> str:
        wall = max(time.monotonic() - self.wall_start, 1e-9)
        sim = self.steps_total * plant.dt_s
        return (
            f"lpv-sitl: {mode} model={plant.model.name} sim={sim:.3f}s wall={wall:.2f}s "
            f"rtf={sim / wall:.3f} skipped={self.skipped_s:.3f}s steps={self.steps_total} sessions={self.sessions} "
            f"actuator_msgs={self.actuator_msgs} bad={self.bad_data} ignored={self.ignored_types} "
            f"foreign={self.foreign} clipped={self.clipped_controls} tx={self.tx_datagrams} "
            f"max_height={max(self.max_height_m, -plant.x[2]):.3f}m "
            f"final_ned={plant.x[0]:.3f},{plant.x[1]:.3f},{plant.x[2]:.3f}m"
        )


class SitlServer:
    """One UDP socket, one plant, one peer at a time."""

    def __init__(self, plant: Plant, sensors: SensorSuite, codec: HilCodec, sampler: Sampler, options: ServerOptions) -> None:
        self.plant, self.sensors, self.codec, self.sampler, self.options = plant, sensors, codec, sampler, options
        self.substeps = substeps_per_period(plant.physics_hz, options.control_hz)
        self._lockstep = options.mode == "lockstep"
        if self._lockstep and sampler.fast and plant.frame_lane:
            fast_lockstep.warm_up()  # compile (or load) the period's kernel now, not in the first step
        self._paced = not math.isinf(options.speed)
        self.stats = ServerStats()
        self.report_s = 10.0  # real time: period of the real-time-factor report on stderr
        self.stop = False
        self.peer: tuple[str, int] | None = None
        self._last_rx = 0.0
        self._pace_anchor = 0.0  # wall time at which simulated time 0 would have been
        self._next_heartbeat = 0.0
        self._reanchor = False  # real time: the clock must be re-anchored after a reset
        self._handlers = {
            MSG_HEARTBEAT: self._on_heartbeat,
            MSG_HIL_ACTUATOR_CONTROLS: self._on_actuator_controls,
            MSG_COMMAND_LONG: self._on_command_long,
        }
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(("127.0.0.1", options.port))
        self.sock.setblocking(False)

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def close(self) -> None:
        self.sock.close()

    # -- I/O helpers ------------------------------------------------------------------------
    def _send(self, datagrams: list[bytes]) -> None:
        if self.peer is None:
            return
        for d in datagrams:
            try:
                self.sock.sendto(d, self.peer)
                self.stats.tx_datagrams += 1
            except OSError:  # peer gone (ICMP unreachable) or buffer full: it will reconnect
                pass

    def _heartbeat_if_due(self, now: float) -> None:
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + 1.0 / self.options.heartbeat_hz
            self._send([self.codec.heartbeat()])

    def _drain(self) -> None:
        """Read and handle every datagram waiting (bounded)."""
        for _ in range(MAX_DATAGRAMS_PER_WAKE):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ICMP port unreachable reported on Linux
                continue
            self._handle(data, addr)

    def _handle(self, data: bytes, addr) -> None:
        """One datagram: in lockstep, the peer's actuator frame as one period (`Sampler.advance_frame`);
        else the actuator fast path, else pymavlink and the dispatch table."""
        self.stats.rx_datagrams += 1
        if self._lockstep and addr == self.peer:
            try:
                done = self.sampler.advance_frame(data, self.substeps)
            except (ValueError, FloatingPointError):  # counted as the reference counts it, then fatal
                self.stats.rx_messages += 1
                self.stats.actuator_msgs += 1
                raise
            if done is not None:
                stats = self.stats
                stats.rx_messages += 1
                self._last_rx = time.monotonic()
                stats.actuator_msgs += 1
                stats.clipped_controls += done[0]
                stats.steps_total += self.substeps
                stats.track(self.plant)
                if self._paced:
                    self._pace()
                self._send(done[1])
                return
        cmd = self.codec.rotor_command_from_frame(data)
        if cmd is not None:
            self.stats.rx_messages += 1
            self._on_rotor_command(cmd, addr)
            return
        for msg in self.codec.parse(data):
            self._dispatch(msg, addr)

    def _dispatch(self, msg, addr) -> None:
        msg_id = msg.get_msgId()
        if msg_id < 0:
            self.stats.bad_data += 1
            return
        self.stats.rx_messages += 1
        handler = self._handlers.get(msg_id)
        if handler is None:
            self.stats.ignored_types += 1
            return
        handler(msg, addr)

    # -- sessions ---------------------------------------------------------------------------
    def _on_heartbeat(self, msg, addr) -> None:
        now = time.monotonic()
        silent = now - self._last_rx > self.options.peer_timeout_s
        if addr != self.peer or silent:
            self._start_session(addr, now)
        self._last_rx = now

    def _start_session(self, addr, now: float) -> None:
        self.peer = addr
        self.stats.sessions += 1
        if self.options.reset_on_reconnect:
            self.plant.reset()
            self.sensors.reset()
            self.sampler.reset()
            self._reanchor = True
        self._pace_anchor = now - self.plant.time_s / self.options.speed
        self._next_heartbeat = 0.0
        self._heartbeat_if_due(now)
        self._send(self.sampler.messages())  # the first sample (t = 0 after a reset)

    def _on_actuator_controls(self, msg, addr) -> None:
        self._on_rotor_command(self.codec.rotor_command(msg), addr)

    def _on_rotor_command(self, cmd, addr) -> None:
        if addr != self.peer:
            self.stats.foreign += 1
            return
        self._last_rx = time.monotonic()
        self.stats.actuator_msgs += 1
        self.stats.clipped_controls += cmd.n_clipped
        failures = self.sampler.failures
        self.plant.set_command(cmd.rotor_omega_cmd_rad_s if failures is None
                               else failures.rotor_command(cmd.rotor_omega_cmd_rad_s))
        if self.options.mode == "lockstep":
            datagrams = self.sampler.advance(self.substeps)  # the steps, then the sample they end on
            self.stats.steps_total += self.substeps
            self.stats.track(self.plant)
            self._pace()
            self._send(datagrams)

    def _on_command_long(self, msg, addr) -> None:
        if addr != self.peer:
            self.stats.foreign += 1
            return
        if int(msg.command) != mavlink.MAV_CMD_INJECT_FAILURE:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        elif self.sampler.failures is None:
            result = mavlink.MAV_RESULT_DENIED
        else:
            try:
                self.sampler.failures.apply(decode_failure(msg.param1, msg.param2, msg.param3, msg.param4))
                result = mavlink.MAV_RESULT_ACCEPTED
                self.stats.failures_injected += 1
            except InvalidFailure:
                result = mavlink.MAV_RESULT_UNSUPPORTED
        self._send([self.codec.command_ack(int(msg.command), result, msg.get_srcSystem(), msg.get_srcComponent())])

    def _pace(self) -> None:
        if math.isinf(self.options.speed):
            return
        target = self._pace_anchor + self.plant.time_s / self.options.speed
        for _ in range(100):  # bounded: at most 100 short sleeps, each <= POLL_S
            delay = target - time.monotonic()
            if delay <= 0 or self.stop:
                return
            time.sleep(min(delay, POLL_S))

    # -- loops ------------------------------------------------------------------------------
    def run(self, max_wall_s: float = math.inf) -> ServerStats:
        """Serve until `stop` is set (signal) or `max_wall_s` of wall time has passed."""
        self.stats.wall_start = time.monotonic()
        end = self.stats.wall_start + max_wall_s
        gc.collect()
        gc.freeze()  # start-up objects leave the collector's view: its collections stay short
        try:
            if self.options.mode == "lockstep":
                self._run_lockstep(end)
            else:
                self._run_realtime(end)
        finally:
            gc.unfreeze()
        return self.stats

    def _run_lockstep(self, end: float) -> None:
        """Blocking receive with a kernel timeout: the actuator message wakes the process inside
        its one `recvfrom`; a timeout or a signal ends the call within POLL_S (heartbeat, stop)."""
        sock = self.sock
        sock.setblocking(True)
        timeout_us = int(POLL_S * 1e6)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("@ll", timeout_us // 1_000_000,
                                                                            timeout_us % 1_000_000))
        recvfrom, handle = sock.recvfrom, self._handle
        try:
            while not self.stop:
                now = time.monotonic()
                if now >= end:
                    return
                self._heartbeat_if_due(now)
                try:
                    data, addr = recvfrom(65535)
                except (BlockingIOError, InterruptedError):  # the receive timeout
                    continue
                except OSError:  # e.g. ICMP port unreachable reported on Linux
                    continue
                handle(data, addr)
        finally:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("@ll", 0, 0))
            sock.setblocking(False)

    def _run_realtime(self, end: float) -> None:
        plant = self.plant
        dt = plant.dt_s
        anchor = time.monotonic() - plant.time_s  # wall time of simulated t = 0
        report_at = time.monotonic() + self.report_s
        while not self.stop:
            now = time.monotonic()
            if now >= end:
                break
            self._heartbeat_if_due(now)
            if now >= report_at:
                report_at = now + self.report_s
                print(self.stats.summary("realtime", plant), file=sys.stderr, flush=True)
            target_steps = int((now - anchor) / dt)
            lag_steps = target_steps - plant.steps
            if lag_steps * dt > MAX_CATCHUP_S:  # cannot keep up: skip simulated time forward
                skip = lag_steps - int(MAX_CATCHUP_S / dt)
                anchor += skip * dt
                self.stats.skipped_s += skip * dt
                target_steps -= skip
            while plant.steps < target_steps and not self.stop:
                plant.step(1)
                self.stats.steps_total += 1
                if self.peer is not None:
                    self._send(self.sampler.messages())
            self.stats.track(plant)
            next_step_wall = anchor + (plant.steps + 1) * dt
            timeout = max(0.0, min(POLL_S, next_step_wall - time.monotonic()))
            readable, _, _ = select.select([self.sock], [], [], timeout)
            if readable:
                self._drain()
                if self._reanchor:  # a reset on reconnect put simulated time back to 0
                    self._reanchor = False
                    anchor = time.monotonic() - plant.time_s
