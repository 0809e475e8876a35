"""The whole vehicle shell and the real plant in one process, joined by in-memory transports:
lockstep flights on vehicle time, deterministic and fast (no sockets, no wall clock).

The plant side is `lpv-sitl`'s own pieces (`sitl.cli.build_server`: plant, sensors, HIL codec,
sampler) without its socket; the vehicle is `autopilot.vehicle.Vehicle` with `Link`s whose
transports are queues. A ground station encodes messages with pymavlink and reads the vehicle's
output back through a pymavlink parser.
"""
from __future__ import annotations

import collections

from pymavlink.dialects.v20 import common as mavlink

from autopilot.gains import DesignManager
from autopilot.mavlink.link import Link, LinkMode, Transport
from autopilot.params.store import ParamStore
from autopilot.vehicle import Vehicle, VehicleConfig
from quadrotor.airframe import BRESCIANI
from sitl.cli import build_parser, build_server


class MemoryTransport(Transport):
    """Datagrams in (`inbox`) and out (`sent`), no socket."""

    def __init__(self) -> None:
        self.inbox: collections.deque[bytes] = collections.deque()
        self.sent: list[bytes] = []

    def fileno(self) -> int:
        return -1

    def read(self) -> bytes | None:
        return self.inbox.popleft() if self.inbox else None

    def write(self, data: bytes) -> None:
        self.sent.append(bytes(data))

    def close(self) -> None:
        pass

    def describe(self) -> str:
        return "memory"


class InMemoryFlight:
    """Plant + vehicle in lockstep; `step()` is one control period.

    Parameters
    ----------
    sitl_args : `lpv-sitl` options (e.g. ["--noise", "realistic"])
    params : parameter values to set before start
    """

    def __init__(self, sitl_args: list[str] | None = None, params: dict[str, float] | None = None,
                 period_us: int = 4000) -> None:
        server = build_server(build_parser().parse_args(["--port", "0", *(sitl_args or [])]))
        server.sock.close()
        self.server = server
        self.plant, self.sampler, self.codec = server.plant, server.sampler, server.codec
        self.wall_us = 0
        self.period_us = period_us
        self.plant_transport, self.gcs_transport = MemoryTransport(), MemoryTransport()
        self.params = ParamStore(None)
        for name, value in (params or {}).items():
            outcome = self.params.set(name, value)
            assert outcome.ok, (name, value, outcome.reason)
        self.vehicle = Vehicle(VehicleConfig(lockstep=True), self.params,
                               [Link("offboard", LinkMode.ONBOARD, self.gcs_transport, 1, 1)],
                               Link("plant", LinkMode.PLANT, self.plant_transport, 1, 1), DesignManager(BRESCIANI),
                               wall_us=lambda: self.wall_us)
        self.start_error = self.vehicle.start()
        self.gcs = mavlink.MAVLink(None, 255, 190)
        self._parser = mavlink.MAVLink(None, 0, 0)
        self.received: list = []  # every message the vehicle sent to the GCS link
        self.actuators: list = []  # every HIL_ACTUATOR_CONTROLS
        self.sensors_sent = 0
        self._queue_sample()

    def _queue_sample(self) -> None:
        datagrams = self.sampler.messages()
        self.sensors_sent += sum(1 for d in datagrams if self._parser.parse_buffer(d)[0].get_type() == "HIL_SENSOR")
        self.plant_transport.inbox.extend(datagrams)

    def send(self, msg) -> None:
        """A message from the ground station (delivered at the next step)."""
        self.gcs_transport.inbox.append(msg.pack(self.gcs))

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.wall_us += self.period_us
            v = self.vehicle
            v.poll_plant()
            v.poll_gcs()
            v.service()
            for d in self.plant_transport.sent:
                for msg in self._parser.parse_buffer(d) or []:
                    if msg.get_type() == "HIL_ACTUATOR_CONTROLS":
                        self.actuators.append(msg)
                        self.plant.set_command(self.codec.rotor_command(msg).rotor_omega_cmd_rad_s)
                        self.plant.step(self.server.substeps)
                        self._queue_sample()
            self.plant_transport.sent.clear()
            for d in self.gcs_transport.sent:
                self.received.extend(m for m in self._parser.parse_buffer(d) or [] if m.get_type() != "BAD_DATA")
            self.gcs_transport.sent.clear()

    def run_until(self, condition, max_steps: int):
        """Step until `condition(msg)` holds for a received message; that message, or None."""
        seen = len(self.received)
        for _ in range(max_steps):
            self.step()
            for m in self.received[seen:]:
                if condition(m):
                    return m
            seen = len(self.received)
        return None

    def command(self, command: int, *params: float, max_steps: int = 50):
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.gcs.command_long_encode(1, 1, command, 0, *p))
        return self.run_until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, max_steps)

    def arm(self, max_s: float = 10.0):
        """Arm, retrying while the vehicle says TEMPORARILY_REJECTED (the estimator aligning); the
        last COMMAND_ACK."""
        ack = None
        for _ in range(int(max_s / 0.2)):
            ack = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED:
                return ack
            self.step(int(0.2e6 / self.period_us))
        return ack

    def altitude_m(self) -> float:
        return -float(self.plant.truth().pos_ned_m[2])

    def upload_mission(self, items: list, mission_type: int = 0, max_steps: int = 500):
        """Upload MISSION_ITEM_INT messages (seq 0..n-1) as a ground station does, answering each
        MISSION_REQUEST_INT; the final MISSION_ACK (or None)."""
        seen = len(self.received)
        self.send(self.gcs.mission_count_encode(1, 1, len(items), mission_type))
        for _ in range(max_steps):
            self.step()
            for m in self.received[seen:]:
                if m.get_type() == "MISSION_REQUEST_INT" and m.mission_type == mission_type:
                    self.send(items[m.seq])
                elif m.get_type() == "MISSION_ACK":
                    return m
            seen = len(self.received)
        return None

    def wait_ready(self, max_s: float = 30.0) -> bool:
        """Step until the estimator has converged and uses a horizontal position (GPS)."""
        for _ in range(int(max_s * 1e6 / self.period_us / 50)):
            h = self.vehicle.flight.estimator.health()
            if h.converged and h.position_horiz_ok:
                return True
            self.step(50)
        return False

    def estimate_ned_m(self):
        return self.vehicle.state().pos_ned_m.copy()
