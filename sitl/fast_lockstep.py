"""The plant's lockstep period compiled: one HIL_ACTUATOR_CONTROLS frame in, the truth of the sample out.

`Plant.step_truth_frame` calls `period` once per lockstep datagram instead of decoding the frame
(`HilCodec.rotor_command_from_frame`: header, CRC, struct unpack, the clip of the controls),
scaling it by the failures' thrust fractions (`FailureInjector.rotor_command`), holding it
(`Plant.set_command`) and stepping (`Plant.step_truth`) in Python: one dispatch instead of a dozen
calls, which matters most when the plant wakes with cold caches after the autopilot's step
(docs/sitl.md, "Tests and benchmark"). The same arithmetic in the same order as those readable
references:

- the frame: exactly one unsigned MAVLink 2 frame of HIL_ACTUATOR_CONTROLS (`px4.hil_frames`:
  0xFD, incompat flags 0, length = datagram - 12, at most the payload size, message id, CRC-16/MCRF4XX
  over the bytes after 0xFD plus `crc_extra`), payload zero-padded; anything else returns NOT_A_FRAME
  before touching any state (the caller then takes the generic pymavlink path);
- controls[0..3] (float32, payload bytes 16..31): NaN -> 0, < 0 -> 0, > 1 -> 1 (each counted), times
  the codec's `omega_max`; times sqrt(k) where a motor keeps a thrust fraction k != 1; saturated to
  [0, OMEGA_MAX] of the plant (NOT_FINITE, nothing changed, if a value is not finite: the caller
  raises as `set_command` does);
- `fast_physics._steps` and the model's truth kernel.

`tests/sitl/test_lockstep_fast.py` holds it equal to the references on random frames (NaN, infinities,
out-of-range controls, truncated payloads, corrupt bytes) and through whole flights.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from px4 import hil_frames
from sitl import fast_physics
from sitl.fast_physics import STEP_OK, _steps, rigid_truth, thesis_truth

NOT_A_FRAME = -1  # `period`'s results below 0 (>= 0: the number of controls clipped)
NOT_FINITE = -2
DEGENERATE = -3  # DEGENERATE - k: step k of the period degenerated
_LAYOUT = hil_frames.HIL_ACTUATOR_CONTROLS
MSG_ID = _LAYOUT.msg_id
CRC_EXTRA = _LAYOUT.crc_extra
PAYLOAD_SIZE = _LAYOUT.size
CONTROLS_OFFSET = 16  # wire order '<QQ16fB': time_usec, flags, then controls[16]
assert _LAYOUT.payload.format == "<QQ16fB", _LAYOUT.payload.format


@njit(cache=True)
def crc_accumulate(crc, byte):
    """One byte into a CRC-16/MCRF4XX (MAVLink's `crc_accumulate`)."""
    tmp = (byte ^ (crc & 0xFF)) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    return ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF


@njit(cache=True)
def frame_controls(frame, out):
    """out[0:4] <- controls[0..3] (as float64) of `frame` if it is exactly one valid unsigned
    HIL_ACTUATOR_CONTROLS frame; returns True, else False (out untouched)."""
    n = len(frame)
    if n < 13 or frame[0] != 0xFD or frame[2] != 0:
        return False
    plen = frame[1]
    if n != 12 + plen or plen > PAYLOAD_SIZE:
        return False
    if (frame[7] | (frame[8] << 8) | (frame[9] << 16)) != MSG_ID:
        return False
    crc = 0xFFFF
    for i in range(1, n - 2):
        crc = crc_accumulate(crc, frame[i])
    crc = crc_accumulate(crc, CRC_EXTRA)
    if crc != (frame[n - 2] | (frame[n - 1] << 8)):
        return False
    bits = np.zeros(4, np.uint32)
    for k in range(4):
        w = 0
        for j in range(4):
            off = CONTROLS_OFFSET + 4 * k + j
            if off < plen:  # a truncated payload reads as zeros
                w |= np.uint32(frame[10 + off]) << np.uint32(8 * j)
        bits[k] = w
    vals = bits.view(np.float32)
    for k in range(4):
        out[k] = np.float64(vals[k])
    return True


@njit(cache=True)
def period(rigid, frame, omega_per_control, thrust, omax, x, u, c, windy, steady, gusts, steps0, dt, n, lag, ground,
           impact, t_end, g, truth_out):
    """One lockstep period from a datagram. Returns the number of controls clipped (>= 0) after
    `n` steps and the truth at `t_end` into `truth_out`; NOT_A_FRAME / NOT_FINITE with nothing
    changed; or DEGENERATE - k when step k degenerated (x: the last good state, `u` already held)."""
    ctl = np.empty(4)
    if not frame_controls(frame, ctl):
        return NOT_A_FRAME
    cmd = np.empty(4)
    clipped = 0
    for k in range(4):
        v = ctl[k]
        if v != v:
            v = 0.0
            clipped += 1
        elif v < 0.0:
            v = 0.0
            clipped += 1
        elif v > 1.0:
            v = 1.0
            clipped += 1
        w = v * omega_per_control
        if thrust[k] != 1.0:
            w = w * math.sqrt(thrust[k])
        if not math.isfinite(w):
            return NOT_FINITE
        cmd[k] = w
    for k in range(4):
        w = cmd[k]
        u[k] = 0.0 if w < 0.0 else omax if w > omax else w
    status = _steps(rigid, x, u, c, windy, steady, gusts, steps0, dt, n, lag, omax, ground, impact)
    if status != STEP_OK:
        return DEGENERATE - status
    if rigid:
        rigid_truth(x, u, t_end, c, windy, steady, gusts, lag, g, truth_out)
    else:
        thesis_truth(x, u, t_end, c, windy, steady, gusts, lag, g, truth_out)
    return clipped


def warm_up() -> None:
    """Compile (or load from the cache) `period` once."""
    cfl = np.zeros(16)
    cfl[14] = math.inf
    steady, gusts = np.zeros(3), np.zeros((1, 4))
    for rigid, m in ((True, 17), (False, 16)):
        x = np.zeros(m)
        if rigid:
            x[6] = 1.0
        period(rigid, b"\x00" * 13, 1.0, np.ones(4), 1.0, x, np.zeros(4), cfl, False, steady, gusts, 0, 0.001, 1,
               False, math.inf, np.zeros(1), 0.001, 9.8, np.empty(fast_physics.N_TRUTH))
