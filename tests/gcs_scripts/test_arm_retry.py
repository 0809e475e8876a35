"""`VehicleConnection.arm` between two attempts keeps reading: a lockstep vehicle streams at many
times real time, and a socket left unread overflows and drops what follows (gcs_scripts/common.py).
A fake vehicle over real UDP refuses the first arm, floods STATUSTEXTs while the script waits, then
accepts; every flooded text must have been read."""
import socket
import threading
import time

from pymavlink.dialects.v20 import common as mavlink

from gcs_scripts.common import VehicleConnection

FLOOD = 1500  # STATUSTEXTs during the wait: about three times what the 256 kB receive buffer holds


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _fake_vehicle(sock: socket.socket, gcs: tuple, stop: threading.Event) -> None:
    mav = mavlink.MAVLink(None, 1, 1)
    parser = mavlink.MAVLink(None, 0, 0)
    parser.robust_parsing = True
    armed, arms = False, 0
    sock.settimeout(0.01)
    deadline = time.monotonic() + 20.0
    while not stop.is_set() and time.monotonic() < deadline:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        sock.sendto(mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, 0,
                                         mavlink.MAV_STATE_STANDBY).pack(mav), gcs)
        try:
            data = sock.recv(2048)
        except socket.timeout:
            continue
        for msg in parser.parse_buffer(data) or []:
            if msg.get_type() != "COMMAND_LONG" or msg.command != mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                continue
            arms += 1
            if arms == 1:  # refused, then the flood while the script waits to retry
                sock.sendto(mav.command_ack_encode(msg.command, mavlink.MAV_RESULT_TEMPORARILY_REJECTED).pack(mav),
                            gcs)
                sock.sendto(mav.statustext_encode(4, b"Arming denied: test").pack(mav), gcs)
                time.sleep(0.05)
                for k in range(FLOOD):
                    sock.sendto(mav.statustext_encode(6, f"flood {k}".encode()).pack(mav), gcs)
                    time.sleep(0.0002)  # ~0.35 s in all, inside the script's 0.5 s wait
            else:
                armed = True
                sock.sendto(mav.command_ack_encode(msg.command, mavlink.MAV_RESULT_ACCEPTED).pack(mav), gcs)


def test_arm_reads_while_it_waits_to_retry_so_nothing_the_vehicle_sends_is_dropped():
    port = _free_port()
    vehicle = VehicleConnection(f"udpin:127.0.0.1:{port}")
    vehicle.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 256 * 1024)  # ~570 datagrams (doubled)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    stop = threading.Event()
    fake = threading.Thread(target=_fake_vehicle, args=(sock, ("127.0.0.1", port), stop), daemon=True)
    fake.start()
    try:
        vehicle.wait_heartbeat(timeout_s=5.0)
        vehicle.arm(timeout_s=10.0)
        assert vehicle.armed
        flooded = [t for t in vehicle.statustexts if t.startswith("flood ")]
        assert len(flooded) == FLOOD, f"{FLOOD - len(flooded)} of {FLOOD} STATUSTEXTs dropped"
    finally:
        stop.set()
        fake.join(timeout=5)
        sock.close()
        vehicle.close()
