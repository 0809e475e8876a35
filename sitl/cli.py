"""`lpv-sitl`: the quadrotor plant process speaking MAVLink 2 HIL over UDP (see docs/sitl.md)."""
from __future__ import annotations

import argparse
import math
import signal
import sys

from quadrotor.airframe import BRESCIANI, parse_param_overrides
from sitl.battery import Battery, BatteryConfig
from sitl.environment import Environment, Wind
from sitl.failures import FailureInjector
from sitl.hil_bridge import HilCodec
from sitl.initial import parse_initial_condition
from sitl.model import MODELS
from sitl.plant import Plant
from sitl.sampler import SampleRates, Sampler, parse_outages
from sitl.sensors import NOISE_PRESETS, SensorSuite
from sitl.server import ServerOptions, SitlServer


def _speed(text: str) -> float:
    if text.lower() in ("max", "inf"):
        return math.inf
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"speed must be a positive number or 'max', got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"speed must be a positive number or 'max', got {text!r}")
    return v


def _vector3(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        vals = ()
    if len(vals) != 3:
        raise argparse.ArgumentTypeError(f"expected N,E,D (three numbers), got {text!r}")
    return vals  # type: ignore[return-value]


def _outages(text: str) -> tuple[tuple[float, float], ...]:
    try:
        return parse_outages(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lpv-sitl", description="Quadrotor SITL plant (MAVLink 2 HIL over UDP).")
    p.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    p.add_argument("--host", default="127.0.0.1", help="listen address (loopback only)")
    p.add_argument("--port", type=int, default=14560, help="UDP port to listen on (0: any free port)")
    p.add_argument("--model", choices=sorted(MODELS), default="rigid")
    p.add_argument("--physics-hz", type=float, default=1000.0)
    p.add_argument("--control-hz", type=float, default=250.0, help="lockstep: physics advance per actuator message")
    p.add_argument("--speed", type=_speed, default=math.inf, help="lockstep pacing: 1 = real time, N, or 'max' (default)")
    p.add_argument("--imu-hz", type=float, default=250.0, help="real time: HIL_SENSOR rate")
    p.add_argument("--mag-hz", type=float, default=100.0)
    p.add_argument("--baro-hz", type=float, default=50.0)
    p.add_argument("--gps-hz", type=float, default=10.0)
    p.add_argument("--state-hz", type=float, default=None, help="HIL_STATE_QUATERNION rate (default: every sample)")
    p.add_argument("--init", default="", help="initial state, e.g. alt=10,phi=0.1 (keys: alt n e d vn ve vd phi theta psi p q r omega)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="plant parameter override, e.g. m=1.2 (repeatable)")
    p.add_argument("--noise", choices=sorted(NOISE_PRESETS), default="none")
    p.add_argument("--no-ground-truth", action="store_true",
                   help="send no HIL_STATE_QUATERNION (the autopilot flies on HIL_SENSOR and HIL_GPS)")
    p.add_argument("--gps-outage", type=_outages, default=(), metavar="START,END",
                   help="no HIL_GPS in [START, END) s of sim time (';' separates several)")
    p.add_argument("--seed", type=int, default=0, help="seed of sensor noise and gusts")
    p.add_argument("--wind", type=_vector3, default=(0.0, 0.0, 0.0), metavar="N,E,D", help="steady wind [m/s]")
    p.add_argument("--gust-std", type=float, default=0.0, help="gust standard deviation per axis [m/s]")
    p.add_argument("--drag", type=float, default=None, help="linear drag coefficient [N s/m] (default 0.1 if wind is set, else 0)")
    p.add_argument("--no-ground", action="store_true", help="no ground plane")
    p.add_argument("--peer-timeout", type=float, default=3.0, help="silence [s] after which a HEARTBEAT starts a new session")
    p.add_argument("--reset-on-reconnect", action=argparse.BooleanOptionalAction, default=True,
                   help="a new session restarts the flight from the initial state at t=0 (default on)")
    p.add_argument("--max-wall-s", type=float, default=math.inf, help="exit after this much wall time")
    p.add_argument("--battery-cells", type=int, default=3, help="flight battery: LiPo cells in series")
    p.add_argument("--battery-capacity-mah", type=float, default=2200.0, help="flight battery capacity [mAh]")
    p.add_argument("--battery-soc", type=float, default=1.0, help="flight battery charge at the start (0..1]")
    p.add_argument("--no-battery", action="store_true", help="no battery (no BATTERY_STATUS)")
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--compid", type=int, default=25)
    return p


def build_server(args: argparse.Namespace) -> SitlServer:
    vehicle = BRESCIANI.replace(**parse_param_overrides(args.param))
    windy = args.wind != (0.0, 0.0, 0.0) or args.gust_std > 0
    drag = args.drag if args.drag is not None else (0.1 if windy else 0.0)
    env = Environment(
        ground_down_m=None if args.no_ground else 0.0,
        drag_n_s_m=drag,
        wind=Wind(steady_ned_m_s=args.wind, gust_std_m_s=args.gust_std, seed=args.seed),
    )
    plant = Plant(args.model, vehicle=vehicle, environment=env, initial=parse_initial_condition(args.init), physics_hz=args.physics_hz)
    config = NOISE_PRESETS[args.noise]
    sensors = SensorSuite(config, seed=args.seed)
    codec = HilCodec(config.home, vehicle.omega_max_rad_s, args.sysid, args.compid)
    rates = SampleRates(args.imu_hz, args.mag_hz, args.baro_hz, args.gps_hz, args.state_hz)
    battery = None if args.no_battery else Battery(
        BatteryConfig(cells=args.battery_cells, capacity_mah=args.battery_capacity_mah, start_soc=args.battery_soc),
        vehicle.drag_coeff_n_m_s2)
    failures = FailureInjector(config.imu.gyro_range_rad_s, config.imu.accel_range_m_s2, seed=args.seed)
    sampler = Sampler(plant, sensors, codec, rates, imu_every_sample=args.mode == "lockstep",
                      ground_truth=not args.no_ground_truth, gps_outages=args.gps_outage,
                      failures=failures, battery=battery)
    options = ServerOptions(
        mode=args.mode, host=args.host, port=args.port, control_hz=args.control_hz, speed=args.speed,
        peer_timeout_s=args.peer_timeout, reset_on_reconnect=args.reset_on_reconnect,
    )
    return SitlServer(plant, sensors, codec, sampler, options)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        server = build_server(args)
    except (ValueError, KeyError) as exc:
        parser.error(str(exc))
    except OSError as exc:
        print(f"lpv-sitl: cannot listen on {args.host}:{args.port}: {exc}", file=sys.stderr)
        return 1

    def on_signal(signum, frame):
        server.stop = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    host, port = server.address
    print(
        f"lpv-sitl: listening on {host}:{port} mode={args.mode} model={args.model} "
        f"physics={args.physics_hz:g}Hz control={args.control_hz:g}Hz",
        flush=True,
    )
    try:
        server.run(max_wall_s=args.max_wall_s)
    finally:
        print(server.stats.summary(args.mode, server.plant), flush=True)
        server.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
