"""Reference Crazyflie bridge: robot/<id>/cmd in, robot/<id>/state out.

    python3 clients/python/crazyflie_bridge.py --id uav1 --uri radio://0/80/2M/E7E7E7E7E7 \\
        --connect tls/localhost:7447 --tls-ca ca.pem \\
        --tls-cert uav1.bridge.pem --tls-key uav1.bridge.key [--fleet lab]
    python3 clients/python/crazyflie_bridge.py --id uav1 --sim ...   (stand-in radio)

The session follows flockmesh_session's rule: mutual TLS with the robot's
bridge certificate (the only one the fleet's access control lets publish
robot/<id>/state), or a loopback endpoint, or --lab for a plain endpoint
off loopback.

Runs next to the Crazyflie's radio. Every RobotCmd from the agent becomes a
hover setpoint (body-frame vx, vy, yaw rate, and a height integrated from
the world-frame vz); the Crazyflie's state estimate (stateEstimate.x/y/z,
vx/vy/vz, yaw) goes out as RobotState at 50 Hz. Safety: with no command
for --stale-s (default 0.5 s), or on a Stop command, the bridge lands (the
height ramps down at 0.3 m/s) and then stops the motors; Hold keeps the
current height with zero velocity. Before the first command the bridge
sends nothing (a Crazyflie on the ground stays there).

`--sim` replaces the radio with a stand-in: a point that follows the hover
setpoints exactly (first-order lag of 0.1 s), for tests and bench checks
without hardware. The cflib path needs `pip install cflib` and a radio.
"""

import argparse
import json
import math
import sys
import threading
import time

import zenoh

import flockmesh_session
import flockmesh_wire as wire

RATE_HZ = 50.0
LAND_SPEED_M_S = 0.3


class SimRadio:
    """A stand-in Crazyflie: integrates hover setpoints with a 0.1 s lag."""

    def __init__(self, q0):
        self.q = list(q0)
        self.v = [0.0, 0.0, 0.0]
        self.yaw = 0.0
        self.motors = True

    def hover(self, vx_body, vy_body, yaw_rate, z, dt):
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        target = [c * vx_body - s * vy_body, s * vx_body + c * vy_body, (z - self.q[2]) / 0.2]
        a = min(1.0, dt / 0.1)
        self.v = [v + a * (t - v) for v, t in zip(self.v, target)]
        self.q = [q + v * dt for q, v in zip(self.q, self.v)]
        self.yaw += yaw_rate * dt

    def stop_motors(self):
        self.motors = False
        self.v = [0.0, 0.0, 0.0]

    def state(self):
        return self.q, self.v, self.yaw


class CflibRadio:
    """The real Crazyflie over cflib (not exercised by the tests)."""

    def __init__(self, uri):
        import cflib.crtp  # noqa: PLC0415  (only when flying for real)
        from cflib.crazyflie import Crazyflie
        from cflib.crazyflie.log import LogConfig
        from cflib.crazyflie.syncCrazyflie import SyncCrazyflie

        cflib.crtp.init_drivers()
        self.scf = SyncCrazyflie(uri, cf=Crazyflie(rw_cache="./cache"))
        self.scf.open_link()
        self.cf = self.scf.cf
        self.lock = threading.Lock()
        self._state = ([0.0] * 3, [0.0] * 3, 0.0)
        log = LogConfig(name="flockmesh", period_in_ms=20)
        for v in ("x", "y", "z", "vx", "vy", "vz", "yaw"):
            log.add_variable(f"stateEstimate.{v}", "float")
        log.data_received_cb.add_callback(self._on_log)
        self.cf.log.add_config(log)
        log.start()

    def _on_log(self, _ts, data, _conf):
        e = lambda k: data[f"stateEstimate.{k}"]  # noqa: E731
        with self.lock:
            self._state = ([e("x"), e("y"), e("z")], [e("vx"), e("vy"), e("vz")], math.radians(e("yaw")))

    def hover(self, vx_body, vy_body, yaw_rate, z, _dt):
        self.cf.commander.send_hover_setpoint(vx_body, vy_body, math.degrees(yaw_rate), z)

    def stop_motors(self):
        self.cf.commander.send_stop_setpoint()

    def state(self):
        with self.lock:
            return self._state


class Bridge:
    """The decisions, separate from the IO so they can be read in one place."""

    def __init__(self, stale_s, own_id=None, max_speed=None):
        self.stale_s = stale_s
        self.own_id = own_id
        self.max_speed = max_speed
        self.refused = {}
        self.last_cmd = None
        self.last_cmd_at = None
        self.z_ref = None
        self.landing = False
        self.landed = False
        self.events = []

    def on_cmd(self, cmd, now):
        """Takes a decoded command unless it is not from this robot's agent
        (another sender in its header) or out of the agent's sequence while
        that sequence is live (a replay; a restarted agent's new sequence is
        taken once the old one has gone stale). Returns the reason it was
        refused, or None; refusals are counted in `self.refused`."""
        reason = None
        if self.own_id is not None and cmd["header"]["sender"] != self.own_id:
            reason = "not from this robot's agent"
        elif (self.last_cmd is not None and self.last_cmd_at is not None
              and now - self.last_cmd_at <= self.stale_s
              and cmd["header"]["seq"] <= self.last_cmd["header"]["seq"]):
            reason = "out of sequence"
        if reason is not None:
            self.refused[reason] = self.refused.get(reason, 0) + 1
            return reason
        self.last_cmd, self.last_cmd_at = cmd, now
        return None

    def limited(self, vx, vy, vz):
        """The velocity scaled down to --max-speed (the robot's own limit):
        a command never makes the Crazyflie fly faster than it may."""
        if self.max_speed is None:
            return vx, vy, vz
        norm = math.sqrt(vx * vx + vy * vy + vz * vz)
        if norm <= self.max_speed:
            return vx, vy, vz
        k = self.max_speed / norm
        return vx * k, vy * k, vz * k

    def setpoint(self, z_now, now, dt):
        """(vx_body, vy_body, yaw_rate, z) to send, None to stop the motors,
        or "idle" before the first command (send nothing)."""
        if self.z_ref is None:
            self.z_ref = z_now
        if self.last_cmd_at is None:
            return "idle"  # nothing commanded yet: send nothing
        stale = now - self.last_cmd_at > self.stale_s
        cmd = self.last_cmd
        stop = stale or (cmd is not None and cmd["mode"] == "Stop")
        if stop and not self.landing:
            self.landing = True
            self.events.append({"event": "landing", "reason": "stale commands" if stale else "Stop command"})
        if self.landing:
            if self.landed:
                return None
            self.z_ref = max(0.0, self.z_ref - LAND_SPEED_M_S * dt)
            if self.z_ref <= 0.0 and z_now < 0.05:
                self.landed = True
                self.events.append({"event": "landed"})
                return None
            return (0.0, 0.0, 0.0, self.z_ref)
        sp = cmd["setpoint"]
        if cmd["mode"] == "Hold" or sp["kind"] != "Velocity":
            return (0.0, 0.0, 0.0, self.z_ref)
        vx, vy, vz = self.limited(sp["body"][0], sp["body"][1], sp["world"][2])
        self.z_ref = max(0.0, self.z_ref + vz * dt)
        return (vx, vy, sp["yaw_rate_rad_s"], self.z_ref)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--id", required=True)
    ap.add_argument("--fleet", default="default")
    ap.add_argument("--connect", required=True,
                    help="Zenoh endpoint of the agent or router, e.g. tls/localhost:7447")
    ap.add_argument("--uri", help="Crazyflie radio URI (cflib)")
    ap.add_argument("--sim", action="store_true", help="stand-in radio instead of a Crazyflie")
    ap.add_argument("--start", default="0,0,1", help="--sim: start position x,y,z")
    ap.add_argument("--stale-s", type=float, default=0.5)
    ap.add_argument("--max-speed", type=float, default=1.0,
                    help="the robot's own speed limit (m/s): faster commands are scaled down "
                         "to it (default 1.0, deploy/agents/uav.toml's)")
    ap.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0: never)")
    ap.add_argument("--until-landed", action="store_true",
                    help="stop once the robot has landed (bounded by --seconds)")
    flockmesh_session.add_arguments(ap)
    args = ap.parse_args()
    if not wire.ID.fullmatch(args.id):
        print(f"--id {args.id!r}: not a Flockmesh id", file=sys.stderr)
        return 2
    try:
        conf, _kind = flockmesh_session.client_config(args.connect, args)
    except flockmesh_session.Refused as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.sim:
        radio = SimRadio([float(x) for x in args.start.split(",")])
    elif args.uri:
        radio = CflibRadio(args.uri)
    else:
        print("give --uri (a Crazyflie) or --sim (the stand-in)", file=sys.stderr)
        return 2

    prefix = f"flockmesh/{wire.WIRE_VERSION}/{args.fleet}/robot/{args.id}"
    if not (args.max_speed > 0.0 and math.isfinite(args.max_speed)):
        print(f"--max-speed {args.max_speed}: must be finite and > 0", file=sys.stderr)
        return 2
    bridge = Bridge(args.stale_s, own_id=args.id, max_speed=args.max_speed)
    lock = threading.Lock()
    rejected = [0]

    def on_cmd(sample):
        try:
            cmd = wire.decode_robot_cmd(sample.payload.to_bytes())
        except ValueError:
            rejected[0] += 1
            return
        with lock:
            bridge.on_cmd(cmd, time.monotonic())

    session = zenoh.open(zenoh.Config.from_json5(json.dumps(conf)))
    sub = session.declare_subscriber(f"{prefix}/cmd", on_cmd)
    pub = session.declare_publisher(f"{prefix}/state")
    period = 1.0 / RATE_HZ
    start = time.monotonic()
    seq = 0
    stopped = False
    try:
        while args.seconds <= 0 or time.monotonic() - start < args.seconds:
            now = time.monotonic()
            q, v, yaw = radio.state()
            with lock:
                sp = bridge.setpoint(q[2], now, period)
            if sp is None:
                if not stopped:
                    radio.stop_motors()
                    stopped = True
            elif sp != "idle":
                radio.hover(*sp, period)
            q, v, yaw = radio.state()
            seq += 1
            pub.put(wire.encode_robot_state(args.id, seq, time.time_ns(), "Uav", q, v, yaw, 0.0))
            with lock:
                if args.until_landed and bridge.landed:
                    break
            time.sleep(max(0.0, period - (time.monotonic() - now)))
    except KeyboardInterrupt:
        pass
    finally:
        radio.stop_motors()
        sub.undeclare()
        pub.undeclare()
        session.close()
    q, _, _ = radio.state()
    print(json.dumps({"final_q": q, "events": bridge.events, "rejected": rejected[0]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
