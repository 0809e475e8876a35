"""A lockstep flight for process tests: the real plant (`lpv-sitl`) and autopilot (`lpv-autopilot`)
processes, an offboard client on the offboard link that paces its commands and setpoints on
vehicle time (`VehicleTimeStreamer`), and the predicates the tests wait on."""
import json
import math
import re

from pymavlink.dialects.v20 import common as mavlink

from tests.autopilot.conftest import Autopilot, Gcs, Sitl, VehicleTimeStreamer, free_udp_port

SPEED = "max"  # lockstep pacing: as fast as the CPU allows; offboard timeouts run on vehicle time
LOOP_HZ = 250.0
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
ALTCTL, OFFBOARD = 2 << 16, 6 << 16
TAKEOFF, LOITER, RTL, LAND = 4 << 16 | 2 << 24, 4 << 16 | 3 << 24, 4 << 16 | 5 << 24, 4 << 16 | 6 << 24
LEVEL = [1.0, 0.0, 0.0, 0.0]
ROLL_015 = [math.cos(0.075), math.sin(0.075), 0.0, 0.0]  # roll 0.15 rad


def is_heartbeat(cond):
    return lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and cond(m)


def in_mode(mode):
    return is_heartbeat(lambda m: m.custom_mode == mode)


def disarmed(m):
    return m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1 and not m.base_mode & ARMED


class Flight:
    """One lockstep flight: plant + autopilot processes, the offboard client (commands and
    setpoints on the offboard link, paced on vehicle time)."""

    def __init__(self, tmp_path, extra=(), sitl_extra=(), params=None):
        self.log_path = tmp_path / "flight.jsonl"
        self.sitl = Sitl(["--speed", SPEED, *sitl_extra])
        off_port = free_udp_port()
        try:
            self.ap = Autopilot(tmp_path, free_udp_port(), offboard_port=off_port, plant_port=self.sitl.port,
                                extra=["--flight-log", str(self.log_path), *extra], params=params)
        except Exception:
            self.sitl.stop()
            raise
        self.off = Gcs(off_port, sysid=1, compid=191)  # MAVSDK's component id
        self.vt = VehicleTimeStreamer(self.off)
        self.statustexts: list[str] = []

    def close(self):
        self.off.close()
        self.ap.stop()
        self.sitl.stop()

    def plant_summary(self) -> dict:
        """The plant's own account of the flight (its summary line, printed at exit; the truth,
        whatever the autopilot believed): max_height_m and final_ned_m."""
        m = re.search(r"max_height=(-?[\d.]+)m final_ned=(-?[\d.]+),(-?[\d.]+),(-?[\d.]+)m", self.sitl.output_tail)
        assert m is not None, f"no plant summary in: {self.sitl.output_tail[-500:]!r}"
        return {"max_height_m": float(m[1]), "final_ned_m": tuple(float(v) for v in m.group(2, 3, 4))}

    def with_heartbeat(self, send=None):
        """`send`, plus a ground station's HEARTBEAT (type GCS) every time it is called."""
        def both(now_ms):
            self.off.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if send is not None:
                send(now_ms)
        return both

    def inject(self, unit, kind, instance=0, fraction=math.nan):
        """MAV_CMD_INJECT_FAILURE; the ACK's result."""
        return self.command(mavlink.MAV_CMD_INJECT_FAILURE, unit, kind, instance, fraction)

    def rows(self):
        return [json.loads(line) for line in self.log_path.read_text().splitlines()]

    def _until(self, cond):
        def check(m):
            if m.get_type() == "STATUSTEXT":
                self.statustexts.append(m.text)
            return cond(m)
        return check

    def wait(self, cond, vehicle_s, send=None):
        """First message matching `cond` within `vehicle_s` of vehicle time (None if none)."""
        return self.vt.run(vehicle_s, send, self._until(cond))

    def fly(self, vehicle_s, send=None):
        self.vt.run(vehicle_s, send, self._until(lambda m: False))

    def command(self, command, *params, send=None):
        """COMMAND_LONG on the offboard link; the ACK's result (streaming `send` meanwhile)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.off.mav.command_long_send(1, 1, command, 0, *p)
        ack = self.wait(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, 2.0, send)
        assert ack is not None, f"no COMMAND_ACK for {command}"
        return ack.result

    def set_param(self, name, value, send=None):
        self.off.mav.param_set_send(1, 1, name.encode(), float(value), mavlink.MAV_PARAM_TYPE_REAL32)
        return self.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name, 2.0, send)

    def altitude_m(self):
        return -self.vt.last["LOCAL_POSITION_NED"].z

    def setpoints(self, q, alt_m):
        def send(_now_ms):
            self.off.mav.set_attitude_target_send(0, 1, 1, 7, q, 0, 0, 0, 0.5)
            self.off.mav.set_position_target_local_ned_send(0, 1, 1, 1, 1531, 0, 0, -alt_m, 0, 0, 0, 0, 0, 0, 0, 0)
        return send

    def arm_and_take_off(self):
        self.arm()
        assert self.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([math.nan] * 7)) == mavlink.MAV_RESULT_ACCEPTED
        assert self.wait(in_mode(LOITER), 10.0) is not None, "takeoff did not complete"

    def arm(self):
        """Arm (retrying while the estimator aligns)."""
        assert self.ap.info["flight_ready"], self.ap.info["error"]
        assert self.wait(is_heartbeat(lambda m: True), 5.0) is not None
        for _ in range(50):
            if self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED:
                return
            self.fly(0.2)
        raise AssertionError(f"arming refused: {self.statustexts[-3:]}")
