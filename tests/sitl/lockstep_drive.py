"""Drive an `lpv-sitl` server in memory (no socket) through a seeded lockstep flight.

The server is `sitl.cli.build_server`'s, its `_send` replaced by a list: a HEARTBEAT starts the
session, then every step sends one HIL_ACTUATOR_CONTROLS frame (hover-ish controls, now and then
NaN, infinities or out-of-range values) through `SitlServer._handle`, the way the lockstep loop
hands it a datagram. On the way, seeded events: failure injections and repairs (COMMAND_LONG
MAV_CMD_INJECT_FAILURE, every unit and type the plant carries out, motors included), garbage
datagrams and a second HEARTBEAT. `drive` returns every datagram the plant sent and a text digest
of the state behind them (plant state, sensor biases and generators, battery, failures), so two
runs can be compared byte for byte.
"""
from __future__ import annotations

import hashlib
import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from quadrotor.airframe import BRESCIANI
from sitl.cli import build_parser, build_server

PEER = ("127.0.0.1", 45678)
FOREIGN = ("127.0.0.1", 45679)
# (unit, type) pairs the plant carries out (px4.failure.PLANT_FAILURES), OK (0) repairs
FAILURES = [(u, t) for u in (0, 1, 2, 3, 4) for t in (1, 2, 3, 4)] + [(101, 1), (101, 4), (100, 1)]


def make_server(argv: list[str], fast: bool = True):
    """`build_server`'s server without its socket, sending into a list; `fast=False`: the sampler's
    reference path (`Sampler.fast` off)."""
    server = build_server(build_parser().parse_args(["--port", "0", *argv]))
    server.sock.close()
    if not fast:
        server.sampler.fast = False
    sent: list[bytes] = []

    def send(datagrams):
        for d in datagrams:
            sent.append(bytes(d))
            server.stats.tx_datagrams += 1

    server._send = send
    return server, sent


def _controls(rng: np.random.Generator, hover: float) -> list[float]:
    c = (hover + rng.normal(0.0, 0.05, 4)).tolist()
    if rng.random() < 0.03:
        c[int(rng.integers(4))] = [math.nan, math.inf, -math.inf, -0.3, 1.7][int(rng.integers(5))]
    return c + [0.0] * 12


def drive(argv: list[str], steps: int, seed: int = 0, events: bool = True, fast: bool = True,
          digest_every: int = 0, drops: bool = False) -> tuple[list[bytes], str]:
    """(datagrams sent, digest of the final state) of a seeded flight of `steps` lockstep steps;
    `digest_every` > 0: the digest of every so many steps too (doubles that the wire rounds);
    `drops`: level flight, climbing and falling by turns of 150 steps (ground impacts)."""
    server, sent = make_server(argv, fast)
    checkpoints: list[str] = []
    rng = np.random.default_rng(seed)
    mav = mavlink.MAVLink(None, 1, 1)
    hover = 1.02 * BRESCIANI.hover_omega_rad_s / BRESCIANI.omega_max_rad_s
    server._handle(mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav), PEER)
    active: list[tuple[int, int]] = []
    for k in range(steps):
        if events and rng.random() < 0.01:
            if active and rng.random() < 0.5:
                unit, _ = active.pop(int(rng.integers(len(active))))
                cmd = (unit, 0, 0, math.nan)
            else:
                unit, kind = FAILURES[int(rng.integers(len(FAILURES)))]
                active.append((unit, kind))
                cmd = (unit, kind, int(rng.integers(0, 5)) if unit == 101 else 0, float(rng.uniform(0.2, 0.9)))
            server._handle(mav.command_long_encode(1, 25, mavlink.MAV_CMD_INJECT_FAILURE, 0, *cmd, 0, 0, 0).pack(mav),
                           PEER)
        if events and rng.random() < 0.005:
            server._handle(bytes(rng.integers(0, 256, int(rng.integers(1, 60))).astype(np.uint8)), PEER)
        if events and k == steps // 2:
            server._handle(mav.heartbeat_encode(2, 12, 0, 0, 4).pack(mav), PEER)  # same peer: no new session
        if drops:  # level: the same control on every rotor, climbing or falling
            controls = [hover * (1.15 if (k // 150) % 2 == 0 else 0.1)] * 4 + [0.0] * 12
        else:
            controls = _controls(rng, hover)
        frame = mav.hil_actuator_controls_encode(k * 4000, controls, 0, 1).pack(mav)
        if events and rng.random() < 0.005:
            server._handle(frame, FOREIGN)  # not the peer: counted, ignored
        server._handle(frame, PEER)
        if digest_every and k % digest_every == 0:
            checkpoints.append(digest(server))
    return sent, "\n".join(checkpoints + [digest(server)])


def digest(server) -> str:
    """The state that later samples depend on, as text (floats by repr: exact)."""
    s, p = server.sampler, server.plant
    sens = server.sensors
    parts = [repr(p.x), repr(p.steps), repr(p.command), repr(float(p._impact[0])),
             repr((sens._accel_bias, sens._gyro_bias, sens._baro_bias, sens._mag_bias, sens._gps_wander,
                   sens._imu_t_us, sorted(sens._last_us.items()))),
             repr(sens._rng.bit_generator.state), repr(s.counts), repr(list(s._gps_pending)),
             repr(server.codec.mav.seq), repr((server.codec._last_mag, server.codec._last_baro)),
             repr(server.stats.actuator_msgs), repr(server.stats.clipped_controls), repr(server.stats.bad_data),
             repr((server.stats.foreign, server.stats.rx_messages, server.stats.rx_datagrams, server.stats.ignored_types,
                   server.stats.steps_total, server.stats.max_height_m))]
    if s.battery is not None:
        b = s.battery
        # float(): the reference path's battery holds numpy scalars (it is fed the truth's numpy slice)
        parts.append(repr(tuple(float(v) for v in (b._charge_c, b._consumed_c, b._current_a, b._voltage_v)))
                     + repr(s._battery_t_us))
    f = s.failures
    if f is not None:
        parts.append(repr((sorted(f._active.items()), f._thrust_fraction, f._last_accel, f._last_gyro,
                           f._last_mag, f._last_baro, f._last_gps, f._rng.bit_generator.state)))
    return "\n".join(parts)


def stream_hash(datagrams: list[bytes], state: str) -> str:
    h = hashlib.sha256()
    for d in datagrams:
        h.update(len(d).to_bytes(4, "little"))
        h.update(d)
    h.update(state.encode())
    return h.hexdigest()
